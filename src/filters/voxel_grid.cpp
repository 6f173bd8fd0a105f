#include "pipewall/filters/voxel_grid.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "core/format.h"
#include "core/timing.h"
#include "filters/detail/filter_support.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {

constexpr const char* kWhere = "filters.voxelgrid";

// Voxel coordinates beyond this cannot be offset and multiplied without int64 overflow checks.
constexpr double kMaxVoxelCoordinate = 4.0e18;

}  // namespace

void VoxelGridParams::Validate() const {
    if (!(leaf_size > 0.0) || !std::isfinite(leaf_size)) {
        throw ConfigError(std::string(kWhere) + ": leaf_size must be > 0, got " +
                          detail::FormatNumber(leaf_size));
    }
    const float leaf = static_cast<float>(leaf_size);
    if (!(leaf > 0.0f) || !std::isfinite(1.0f / leaf)) {
        throw ConfigError(std::string(kWhere) + ": leaf_size must be representable in float, got " +
                          detail::FormatNumber(leaf_size));
    }
}

FilterResult VoxelDownsample(const PointCloud& cloud, const VoxelGridParams& params) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    detail::CheckFilterInput(cloud, kWhere);
    const std::size_t n = cloud.size();

    // pcl::VoxelGrid multiplies by the float inverse leaf and floors in float; doing the same puts
    // every point in the same voxel as PCL does, including points on voxel faces.
    const float inverse_leaf = 1.0f / static_cast<float>(params.leaf_size);
    std::vector<std::array<std::int64_t, 3>> cell(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            for (int a = 0; a < 3; ++a) {
                const float c = std::floor(cloud.points[i][a] * inverse_leaf);
                cell[i][a] = std::abs(c) < kMaxVoxelCoordinate ? static_cast<std::int64_t>(c)
                                                               : std::numeric_limits<std::int64_t>::min();
            }
        }
    });
    std::array<std::int64_t, 3> lo = cell[0], hi = cell[0];
    for (const auto& c : cell) {
        for (int a = 0; a < 3; ++a) {
            if (c[a] == std::numeric_limits<std::int64_t>::min()) {
                throw InputError(std::string(kWhere) + ": a coordinate is over 4e18 voxels from " +
                                 "the origin, got leaf_size " + detail::FormatNumber(params.leaf_size));
            }
            lo[a] = std::min(lo[a], c[a]);
            hi[a] = std::max(hi[a], c[a]);
        }
    }
    // 64-bit linear keys, x fastest then y then z, as PCL's (32-bit) ones: sorting by key gives
    // PCL's output order. The grid may hold up to 2^63 cells.
    const std::array<std::uint64_t, 3> dims{std::uint64_t(hi[0] - lo[0]) + 1,
                                            std::uint64_t(hi[1] - lo[1]) + 1,
                                            std::uint64_t(hi[2] - lo[2]) + 1};
    const long double cells = static_cast<long double>(dims[0]) * dims[1] * dims[2];
    if (cells > static_cast<long double>(std::numeric_limits<std::int64_t>::max())) {
        std::ostringstream msg;
        msg << kWhere << ": leaf_size too small for the cloud extent (grid of " << dims[0] << " x "
            << dims[1] << " x " << dims[2] << " voxels exceeds 2^63), got leaf_size "
            << params.leaf_size;
        throw InputError(msg.str());
    }

    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const auto& c = cell[i];
            const std::uint64_t key =
                (std::uint64_t(c[2] - lo[2]) * dims[1] + std::uint64_t(c[1] - lo[1])) * dims[0] +
                std::uint64_t(c[0] - lo[0]);
            keyed[i] = {key, static_cast<std::uint32_t>(i)};
        }
    });
    cell = {};
    // Ties broken by point index keep the in-voxel summation order, hence the output, deterministic.
    tbb::parallel_sort(keyed.begin(), keyed.end());

    std::vector<std::size_t> first;  // start of each voxel's run in `keyed`, plus an end sentinel
    for (std::size_t i = 0; i < n; ++i) {
        if (i == 0 || keyed[i].first != keyed[i - 1].first) first.push_back(i);
    }
    first.push_back(n);
    const std::size_t voxels = first.size() - 1;

    FilterResult result;
    result.cloud.points.resize(voxels);
    const bool normals = cloud.has_normals();
    if (normals) result.cloud.normals.resize(voxels);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, voxels), [&](const auto& range) {
        for (std::size_t v = range.begin(); v != range.end(); ++v) {
            Eigen::Vector3d sum = Eigen::Vector3d::Zero();
            Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
            for (std::size_t k = first[v]; k < first[v + 1]; ++k) {
                sum += cloud.points[keyed[k].second].cast<double>();
                if (normals) normal_sum += cloud.normals[keyed[k].second].cast<double>();
            }
            result.cloud.points[v] = (sum / double(first[v + 1] - first[v])).cast<float>();
            if (normals) {
                const double length = normal_sum.norm();
                result.cloud.normals[v] = length > 0.0 ? Eigen::Vector3f((normal_sum / length).cast<float>())
                                                       : Eigen::Vector3f::Zero();
            }
        }
    });
    result.points_in = n;
    result.points_out = voxels;
    result.detail = "leaf_size=" + detail::FormatNumber(params.leaf_size) + " mm";
    result.seconds = detail::SecondsSince(start);
    return result;
}

}  // namespace pipewall
