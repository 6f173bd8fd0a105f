#include "pipewall/filters/voxel_grid.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <array>
#include <cmath>
#include <cstdint>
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

namespace {

using Cell = std::array<std::int64_t, 3>;
// A point index with its voxel's linear key.
using KeyedPoint = std::pair<std::uint64_t, std::uint32_t>;

// Stands for a cell coordinate beyond kMaxVoxelCoordinate.
constexpr std::int64_t kOutOfRange = std::numeric_limits<std::int64_t>::min();

// pcl::VoxelGrid multiplies by the float inverse leaf and floors in float; doing the same puts
// every point in the same voxel as PCL does, including points on voxel faces.
std::vector<Cell> VoxelOfEachPoint(const PointCloud& cloud, float inverse_leaf) {
    const std::size_t n = cloud.size();
    std::vector<Cell> cell(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            for (int a = 0; a < 3; ++a) {
                const float c = std::floor(cloud.points[i][a] * inverse_leaf);
                cell[i][a] =
                    std::abs(c) < kMaxVoxelCoordinate ? static_cast<std::int64_t>(c) : kOutOfRange;
            }
        }
    });
    return cell;
}

// The smallest box of voxels holding every point's: its lowest corner and its size in voxels
// along x, y and z.
struct VoxelBox {
    Cell lo;
    std::array<std::uint64_t, 3> dims;
};

// Throws InputError when a point is out of range or the box holds over 2^63 voxels.
VoxelBox BoxAround(const std::vector<Cell>& cell, double leaf_size) {
    Cell lo = cell[0], hi = cell[0];
    for (const auto& c : cell) {
        for (int a = 0; a < 3; ++a) {
            if (c[a] == kOutOfRange) {
                throw InputError(std::string(kWhere) + ": a coordinate is over 4e18 voxels from " +
                                 "the origin, got leaf_size " + detail::FormatNumber(leaf_size));
            }
            lo[a] = std::min(lo[a], c[a]);
            hi[a] = std::max(hi[a], c[a]);
        }
    }
    const std::array<std::uint64_t, 3> dims{std::uint64_t(hi[0] - lo[0]) + 1,
                                            std::uint64_t(hi[1] - lo[1]) + 1,
                                            std::uint64_t(hi[2] - lo[2]) + 1};
    const long double cells = static_cast<long double>(dims[0]) * dims[1] * dims[2];
    if (cells > static_cast<long double>(std::numeric_limits<std::int64_t>::max())) {
        std::ostringstream msg;
        msg << kWhere << ": leaf_size too small for the cloud extent (grid of " << dims[0] << " x "
            << dims[1] << " x " << dims[2] << " voxels exceeds 2^63), got leaf_size " << leaf_size;
        throw InputError(msg.str());
    }
    return {lo, dims};
}

// 64-bit linear keys, x fastest then y then z, as PCL's (32-bit) ones: sorting by key gives
// PCL's output order. The box may hold up to 2^63 cells.
std::vector<KeyedPoint> KeyEachPoint(const std::vector<Cell>& cell, const VoxelBox& box) {
    const Cell& lo = box.lo;
    const std::array<std::uint64_t, 3>& dims = box.dims;
    std::vector<KeyedPoint> keyed(cell.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cell.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const auto& c = cell[i];
            const std::uint64_t key =
                (std::uint64_t(c[2] - lo[2]) * dims[1] + std::uint64_t(c[1] - lo[1])) * dims[0] +
                std::uint64_t(c[0] - lo[0]);
            keyed[i] = {key, static_cast<std::uint32_t>(i)};
        }
    });
    return keyed;
}

// Where each voxel's run starts in the sorted `keyed`, plus an end sentinel.
std::vector<std::size_t> VoxelRuns(const std::vector<KeyedPoint>& keyed) {
    std::vector<std::size_t> first;
    for (std::size_t i = 0; i < keyed.size(); ++i) {
        if (i == 0 || keyed[i].first != keyed[i - 1].first) first.push_back(i);
    }
    first.push_back(keyed.size());
    return first;
}

// One point per voxel run: the centroid, summed in double in `keyed` order, and the
// renormalised mean normal when the cloud has normals.
PointCloud Centroids(const PointCloud& cloud, const std::vector<KeyedPoint>& keyed,
                     const std::vector<std::size_t>& first) {
    const std::size_t voxels = first.size() - 1;
    PointCloud out;
    out.points.resize(voxels);
    const bool normals = cloud.has_normals();
    if (normals) out.normals.resize(voxels);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, voxels), [&](const auto& range) {
        for (std::size_t v = range.begin(); v != range.end(); ++v) {
            Eigen::Vector3d sum = Eigen::Vector3d::Zero();
            Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
            for (std::size_t k = first[v]; k < first[v + 1]; ++k) {
                sum += cloud.points[keyed[k].second].cast<double>();
                if (normals) normal_sum += cloud.normals[keyed[k].second].cast<double>();
            }
            out.points[v] = (sum / double(first[v + 1] - first[v])).cast<float>();
            if (normals) {
                const double length = normal_sum.norm();
                out.normals[v] = length > 0.0 ? Eigen::Vector3f((normal_sum / length).cast<float>())
                                              : Eigen::Vector3f::Zero();
            }
        }
    });
    return out;
}

}  // namespace

FilterResult VoxelDownsample(const PointCloud& cloud, const VoxelGridParams& params) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    detail::CheckFilterInput(cloud, kWhere);

    std::vector<Cell> cell = VoxelOfEachPoint(cloud, 1.0f / static_cast<float>(params.leaf_size));
    std::vector<KeyedPoint> keyed = KeyEachPoint(cell, BoxAround(cell, params.leaf_size));
    cell = {};
    // Ties broken by point index keep the in-voxel summation order, hence the output,
    // deterministic.
    tbb::parallel_sort(keyed.begin(), keyed.end());
    const std::vector<std::size_t> first = VoxelRuns(keyed);

    FilterResult result;
    result.cloud = Centroids(cloud, keyed, first);
    result.points_in = cloud.size();
    result.points_out = first.size() - 1;
    result.detail = "leaf_size=" + detail::FormatNumber(params.leaf_size) + " mm";
    result.seconds = detail::SecondsSince(start);
    return result;
}

}  // namespace pipewall
