#include "pipewall/filters/point_resolution.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numeric>
#include <random>

#include "core/format.h"
#include "filters/detail/filter_support.h"
#include "filters/detail/kd_tree.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {
constexpr const char* kWhere = "point_resolution";
// Small clouds are sampled more densely so the mean is not a handful of values.
constexpr std::size_t kMinSampleSize = 1000;
}  // namespace

void PointResolutionParams::Validate() const {
    if (!(sample_fraction > 0.0 && sample_fraction <= 1.0)) {
        throw ConfigError(std::string(kWhere) + ": sample_fraction must be in (0, 1], got " +
                          detail::FormatNumber(sample_fraction));
    }
}

namespace detail {

ResolutionSample SampleResolution(const PointTree& tree, const PointResolutionParams& params) {
    const auto& points = tree.points();
    const std::size_t n = points.size();
    const std::size_t wanted = std::max<std::size_t>(
        static_cast<std::size_t>(std::ceil(params.sample_fraction * double(n))),
        std::min(n, kMinSampleSize));
    ResolutionSample sample;
    sample.indices.reserve(wanted);
    std::mt19937 rng(params.seed);
    std::vector<std::uint32_t> all(n);
    std::iota(all.begin(), all.end(), 0u);
    std::sample(all.begin(), all.end(), std::back_inserter(sample.indices), wanted, rng);

    std::vector<double> spacing(sample.indices.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, spacing.size()), [&](const auto& range) {
        std::uint32_t index[2];
        float squared[2];
        for (std::size_t s = range.begin(); s != range.end(); ++s) {
            const std::uint32_t query = sample.indices[s];
            tree.Nearest(points[query], 2, index, squared);
            // The query itself is one of the two, unless a duplicate (also at distance 0) won.
            const int other = index[0] == query ? 1 : 0;
            spacing[s] = params.axis_only_x
                             ? std::abs(double(points[index[other]].x()) - double(points[query].x()))
                             : std::sqrt(double(squared[other]));
        }
    });
    sample.resolution = std::accumulate(spacing.begin(), spacing.end(), 0.0) / double(spacing.size());
    return sample;
}

}  // namespace detail

double EstimatePointResolution(const PointCloud& cloud, const PointResolutionParams& params) {
    params.Validate();
    detail::CheckFilterInput(cloud, kWhere);
    if (cloud.size() < 2) {
        throw InputError(std::string(kWhere) + ": need at least 2 points, got " +
                         std::to_string(cloud.size()));
    }
    const detail::PointTree tree(cloud);
    return detail::SampleResolution(tree, params).resolution;
}

}  // namespace pipewall
