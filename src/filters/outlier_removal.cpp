#include "pipewall/filters/outlier_removal.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/format.h"
#include "core/sor_threshold.h"
#include "filters/detail/filter_support.h"
#include "filters/detail/kd_tree.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {

constexpr const char* kRorWhere = "filters.ror";
constexpr const char* kSorWhere = "filters.sor";
constexpr int kMinAutoMeanK = 4;
constexpr int kMaxAutoMeanK = 64;

std::vector<std::uint32_t> KeptIndices(const std::vector<std::uint8_t>& keep) {
    std::vector<std::uint32_t> kept;
    for (std::size_t i = 0; i < keep.size(); ++i) {
        if (keep[i]) kept.push_back(static_cast<std::uint32_t>(i));
    }
    return kept;
}

// Median over the sample of the number of other points within radius_factor x resolution.
int AutoMeanK(const detail::PointTree& tree, const detail::ResolutionSample& sample,
              double radius_factor) {
    const double radius = radius_factor * sample.resolution;
    const float squared_radius = static_cast<float>(radius * radius);
    std::vector<std::size_t> counts(sample.indices.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, counts.size()), [&](const auto& range) {
        for (std::size_t s = range.begin(); s != range.end(); ++s) {
            counts[s] = tree.CountWithin(tree.points()[sample.indices[s]], squared_radius) - 1;
        }
    });
    auto middle = counts.begin() + counts.size() / 2;
    std::nth_element(counts.begin(), middle, counts.end());
    return static_cast<int>(std::clamp<std::size_t>(*middle, kMinAutoMeanK, kMaxAutoMeanK));
}

}  // namespace

void RadiusOutlierParams::Validate() const {
    if (!(radius >= 0.0) || !std::isfinite(radius)) {
        throw ConfigError(std::string(kRorWhere) + ": radius must be >= 0 (0 = auto), got " +
                          detail::FormatNumber(radius));
    }
    if (!(radius_factor > 0.0) || !std::isfinite(radius_factor)) {
        throw ConfigError(std::string(kRorWhere) + ": radius_factor must be > 0, got " +
                          detail::FormatNumber(radius_factor));
    }
    if (min_neighbors < 1) {
        throw ConfigError(std::string(kRorWhere) + ": min_neighbors must be >= 1, got " +
                          std::to_string(min_neighbors));
    }
    resolution.Validate();
}

FilterResult RemoveRadiusOutliers(const PointCloud& cloud, const RadiusOutlierParams& params) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    detail::CheckFilterInput(cloud, kRorWhere);
    const detail::PointTree tree(cloud);
    std::ostringstream summary;
    double radius = params.radius;
    if (radius == 0.0) {
        if (cloud.size() < 2) {
            throw InputError(std::string(kRorWhere) + ": auto radius needs at least 2 points, got " +
                             std::to_string(cloud.size()));
        }
        const double resolution = detail::SampleResolution(tree, params.resolution).resolution;
        radius = params.radius_factor * resolution;
        if (!(radius > 0.0)) {
            throw InputError(std::string(kRorWhere) +
                             ": auto radius is 0 (the sampled points all have exact duplicates); "
                             "set radius explicitly, got resolution 0");
        }
        summary << "radius=" << detail::FormatNumber(radius) << " mm (auto: "
               << detail::FormatNumber(params.radius_factor) << " x resolution "
               << detail::FormatNumber(resolution) << " mm)";
    } else {
        summary << "radius=" << detail::FormatNumber(radius) << " mm";
    }
    summary << ", min_neighbors=" << params.min_neighbors;

    // PCL's dense-cloud path: the k = min_neighbors + 1 nearest points (the query included) all
    // lie within the radius, tested as float d² against the double r².
    const std::size_t k = static_cast<std::size_t>(params.min_neighbors) + 1;
    const double squared_radius = radius * radius;
    std::vector<std::uint8_t> keep(cloud.size(), 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cloud.size()), [&](const auto& range) {
        std::vector<std::uint32_t> index(k);
        std::vector<float> squared(k);
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const std::size_t found = tree.Nearest(cloud.points[i], k, index.data(), squared.data());
            keep[i] = found == k && !(squared_radius < double(squared[k - 1]));
        }
    });
    std::vector<std::uint32_t> kept = KeptIndices(keep);
    if (kept.empty()) {
        throw InputError(std::string(kRorWhere) + ": every point was removed; use a larger " +
                         "radius or a smaller min_neighbors, got " + summary.str());
    }
    FilterResult result = detail::MakeSelectionResult(cloud, std::move(kept), start);
    result.detail = summary.str();
    return result;
}

void StatisticalOutlierParams::Validate() const {
    if (mean_k < 0) {
        throw ConfigError(std::string(kSorWhere) + ": mean_k must be >= 0 (0 = auto), got " +
                          std::to_string(mean_k));
    }
    if (!(radius_factor > 0.0) || !std::isfinite(radius_factor)) {
        throw ConfigError(std::string(kSorWhere) + ": radius_factor must be > 0, got " +
                          detail::FormatNumber(radius_factor));
    }
    if (!std::isfinite(multiplier)) {
        throw ConfigError(std::string(kSorWhere) + ": multiplier must be finite, got " +
                          detail::FormatNumber(multiplier));
    }
    resolution.Validate();
}

FilterResult RemoveStatisticalOutliers(const PointCloud& cloud,
                                       const StatisticalOutlierParams& params) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    detail::CheckFilterInput(cloud, kSorWhere);
    const std::size_t n = cloud.size();
    const detail::PointTree tree(cloud);
    std::ostringstream summary;
    int mean_k = params.mean_k;
    if (mean_k == 0) {
        if (n < 2) {
            throw InputError(std::string(kSorWhere) + ": auto mean_k needs at least 2 points, got " +
                             std::to_string(n));
        }
        const detail::ResolutionSample sample = detail::SampleResolution(tree, params.resolution);
        mean_k = AutoMeanK(tree, sample, params.radius_factor);
        summary << "mean_k=" << mean_k << " (auto: median neighbours within "
               << detail::FormatNumber(params.radius_factor) << " x resolution "
               << detail::FormatNumber(sample.resolution) << " mm)";
    } else {
        summary << "mean_k=" << mean_k;
    }
    const std::size_t k = static_cast<std::size_t>(mean_k) + 1;
    if (n < k) {
        throw InputError(std::string(kSorWhere) + ": need more than mean_k = " +
                         std::to_string(mean_k) + " points, got " + std::to_string(n));
    }

    // The arithmetic below mirrors pcl::StatisticalOutlierRemoval::applyFilterIndices step by
    // step (double sqrt of the float d², float per-point mean, float squares summed in double,
    // sample variance) so that the kept indices equal PCL's.
    std::vector<float> mean_distance(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const auto& range) {
        std::vector<std::uint32_t> index(k);
        std::vector<float> squared(k);
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            tree.Nearest(cloud.points[i], k, index.data(), squared.data());
            double sum = 0.0;
            for (std::size_t j = 1; j < k; ++j) sum += std::sqrt(double(squared[j]));
            mean_distance[i] = static_cast<float>(sum / mean_k);
        }
    });
    detail::SorThreshold statistics;
    for (float d : mean_distance) statistics.Add(d);
    const double threshold = statistics.Threshold(params.multiplier);
    summary << ", multiplier=" << detail::FormatNumber(params.multiplier)
           << ", threshold=" << detail::FormatNumber(threshold) << " mm";

    std::vector<std::uint32_t> kept;
    for (std::size_t i = 0; i < n; ++i) {
        if (!(mean_distance[i] > threshold)) kept.push_back(static_cast<std::uint32_t>(i));
    }
    if (kept.empty()) {
        throw InputError(std::string(kSorWhere) + ": every point was removed; use a larger " +
                         "multiplier, got " + summary.str());
    }
    FilterResult result = detail::MakeSelectionResult(cloud, std::move(kept), start);
    result.detail = summary.str();
    return result;
}

}  // namespace pipewall
