#include "pipewall/filters/outlier_removal.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/format.h"
#include "core/point_grid.h"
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

// Whether each point has at least k points (itself included) within `radius`: PCL's dense-cloud
// test that the k nearest all lie within it, the same float d² (nanoflann's and FLANN's sum of
// squares in x, y, z order) against the double r², so the same points pass. Counted in a grid of
// cells at least `radius` wide, the point's own cell first, stopping at k: most points are kept
// and reach k in their own cell, where a k-NN search visited several tree leaves.
std::vector<std::uint8_t> HaveNeighboursWithin(const PointCloud& cloud, double radius,
                                               std::size_t k) {
    const Aabb bounds = BoundsOf(cloud.points);
    if (!bounds.valid()) return {};
    const double diagonal = double((bounds.max - bounds.min).norm());
    // Within the grid's 2^20 cells of its origin whatever the radius; a radius beyond the
    // diagonal reaches no point the diagonal does not.
    const double reach = std::min(radius, diagonal);
    // Points all at one place (diagonal 0) share any cell; a cell must not be 0 wide.
    const double cell = diagonal > 0.0 ? std::max(reach, std::ldexp(diagonal, -19)) : 1.0;
    const detail::PointGrid grid(cloud.points, cell, bounds.min.cast<double>());
    std::vector<Eigen::Vector3f> ordered(cloud.size());
    for (std::size_t q = 0; q < ordered.size(); ++q) ordered[q] = cloud.points[grid.order()[q]];
    const double squared_radius = radius * radius;
    std::vector<std::uint8_t> keep(cloud.size(), 0);
    // In cell order, the points of a cell ask about the same cells one after the other.
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, ordered.size(), 1024), [&](const auto& range) {
            detail::PointGrid::BoxCache own_cache, box_cache;
            for (std::size_t q = range.begin(); q != range.end(); ++q) {
                const Eigen::Vector3f& p = ordered[q];
                std::size_t within = 0;
                const auto count = [&](std::uint32_t begin, std::uint32_t end) {
                    for (std::uint32_t j = begin; j < end && within < k; ++j) {
                        const float dx = p.x() - ordered[j].x(), dy = p.y() - ordered[j].y(),
                                    dz = p.z() - ordered[j].z();
                        within += !(squared_radius < double(dx * dx + dy * dy + dz * dz));
                    }
                };
                const Eigen::Vector3d at = p.cast<double>();
                std::uint32_t own = 0;
                grid.ForEachCellInBox(at, at, own_cache,
                                      [&](std::uint32_t begin, std::uint32_t end) {
                                          own = begin;
                                          count(begin, end);
                                      });
                if (within < k)
                    grid.ForEachCellInBox(at.array() - reach, at.array() + reach, box_cache,
                                          [&](std::uint32_t begin, std::uint32_t end) {
                                              if (begin != own) count(begin, end);
                                          });
                keep[grid.order()[q]] = within >= k;
            }
        });
    return keep;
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
    std::ostringstream summary;
    double radius = params.radius;
    if (radius == 0.0) {
        if (cloud.size() < 2) {
            throw InputError(std::string(kRorWhere) + ": auto radius needs at least 2 points, got " +
                             std::to_string(cloud.size()));
        }
        const detail::PointTree tree(cloud);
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

    const std::vector<std::uint8_t> keep =
        HaveNeighboursWithin(cloud, radius, static_cast<std::size_t>(params.min_neighbors) + 1);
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
