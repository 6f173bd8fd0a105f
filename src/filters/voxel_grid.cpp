#include "pipewall/filters/voxel_grid.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <utility>

#include "core/format.h"
#include "core/radix_sort.h"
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

// pcl::VoxelGrid multiplies by the float inverse leaf and floors in float; doing the same puts
// every point in the same voxel as PCL does, including points on voxel faces.
Eigen::Array3f VoxelOf(const Eigen::Vector3f& p, float inverse_leaf) {
    return Eigen::Array3f(std::floor(p.x() * inverse_leaf), std::floor(p.y() * inverse_leaf),
                          std::floor(p.z() * inverse_leaf));
}

// The smallest box of voxels holding every point's: its lowest corner and its size in voxels
// along x, y and z.
struct VoxelBox {
    Cell lo;
    std::array<std::uint64_t, 3> dims;
};

// The points' voxels are found twice, here and in KeyEachPoint, rather than stored: three int64
// per point (48 MB for 2 M points) cost more to write and read back than the floors.
// Throws InputError when a point is out of range or the box holds over 2^63 voxels.
VoxelBox BoxAround(const PointCloud& cloud, float inverse_leaf, double leaf_size) {
    struct Bounds {
        Eigen::Array3f lo = Eigen::Array3f::Constant(std::numeric_limits<float>::infinity());
        Eigen::Array3f hi = -lo;
    };
    const Bounds bounds = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, cloud.size()), Bounds{},
        [&](const auto& range, Bounds b) {
            for (std::size_t i = range.begin(); i != range.end(); ++i) {
                const Eigen::Array3f c = VoxelOf(cloud.points[i], inverse_leaf);
                b.lo = b.lo.min(c);
                b.hi = b.hi.max(c);
            }
            return b;
        },
        [](Bounds a, const Bounds& b) {
            a.lo = a.lo.min(b.lo);
            a.hi = a.hi.max(b.hi);
            return a;
        });
    // Every voxel coordinate lies between the extremes, which are voxel coordinates themselves.
    const double extreme = std::max(bounds.lo.abs().maxCoeff(), bounds.hi.abs().maxCoeff());
    if (!(extreme < kMaxVoxelCoordinate)) {
        throw InputError(std::string(kWhere) + ": a coordinate is over 4e18 voxels from " +
                         "the origin, got leaf_size " + detail::FormatNumber(leaf_size));
    }
    Cell lo, hi;
    for (int a = 0; a < 3; ++a) {
        lo[a] = static_cast<std::int64_t>(bounds.lo[a]);
        hi[a] = static_cast<std::int64_t>(bounds.hi[a]);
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

// How a point's voxel key and index are held for the sort. Packed: key and index in one 64-bit
// word, the index in the low bits (8 bytes a point, so half the memory to fill and sort; fresh
// pages cost ~6 us each on the 2-core machine of issue 12); when they do not fit together (over
// 2^63 / 2^index_bits cells), a 64-bit key beside a 32-bit index.
struct PackedKeys {
    using Item = std::uint64_t;
    int index_bits;
    Item Make(std::uint64_t key, std::uint32_t index) const { return key << index_bits | index; }
    std::uint64_t Key(Item item) const { return item >> index_bits; }
    std::uint32_t Index(Item item) const {
        return static_cast<std::uint32_t>(item & ((Item{1} << index_bits) - 1));
    }
};

struct WideKeys {
    struct Item {
        std::uint64_t key;
        std::uint32_t index;
    };
    Item Make(std::uint64_t key, std::uint32_t index) const { return {key, index}; }
    std::uint64_t Key(const Item& item) const { return item.key; }
    std::uint32_t Index(const Item& item) const { return item.index; }
};

template <class Keys>
using KeyedPoints = detail::UninitializedVector<typename Keys::Item>;

// 64-bit linear keys, x fastest then y then z, as PCL's (32-bit) ones: sorting by key gives
// PCL's output order. The box may hold up to 2^63 cells.
template <class Keys>
KeyedPoints<Keys> KeyEachPoint(const PointCloud& cloud, float inverse_leaf, const VoxelBox& box,
                               const Keys& keys) {
    const Cell& lo = box.lo;
    const std::array<std::uint64_t, 3>& dims = box.dims;
    KeyedPoints<Keys> keyed(cloud.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cloud.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const Eigen::Array3f c = VoxelOf(cloud.points[i], inverse_leaf);
            const auto offset = [&](int a) {
                return std::uint64_t(static_cast<std::int64_t>(c[a]) - lo[a]);
            };
            const std::uint64_t key = (offset(2) * dims[1] + offset(1)) * dims[0] + offset(0);
            keyed[i] = keys.Make(key, static_cast<std::uint32_t>(i));
        }
    });
    return keyed;
}

// Where each voxel's run starts in the sorted `keyed`, plus an end sentinel.
template <class Keys>
std::vector<std::size_t> VoxelRuns(const KeyedPoints<Keys>& keyed, const Keys& keys) {
    std::vector<std::size_t> first;
    for (std::size_t i = 0; i < keyed.size(); ++i) {
        if (i == 0 || keys.Key(keyed[i]) != keys.Key(keyed[i - 1])) first.push_back(i);
    }
    first.push_back(keyed.size());
    return first;
}

// One point per voxel run: the centroid, summed in double in `keyed` order, and the
// renormalised mean normal when the cloud has normals.
template <class Keys>
PointCloud Centroids(const PointCloud& cloud, const KeyedPoints<Keys>& keyed, const Keys& keys,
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
                const std::uint32_t index = keys.Index(keyed[k]);
                sum += cloud.points[index].cast<double>();
                if (normals) normal_sum += cloud.normals[index].cast<double>();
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

// The centroids of the cloud's voxels in key order.
template <class Keys>
PointCloud DownsampleByKey(const PointCloud& cloud, float inverse_leaf, const VoxelBox& box,
                           std::uint64_t max_key, const Keys& keys) {
    KeyedPoints<Keys> keyed = KeyEachPoint(cloud, inverse_leaf, box, keys);
    // Stable: within a voxel the points stay in index order, which keeps the summation order,
    // hence the output, deterministic.
    detail::RadixSortByKey(keyed, max_key, [&](const auto& item) { return keys.Key(item); });
    return Centroids(cloud, keyed, keys, VoxelRuns(keyed, keys));
}

}  // namespace

FilterResult VoxelDownsample(const PointCloud& cloud, const VoxelGridParams& params) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    detail::CheckFilterInput(cloud, kWhere);

    const float inverse_leaf = 1.0f / static_cast<float>(params.leaf_size);
    const VoxelBox box = BoxAround(cloud, inverse_leaf, params.leaf_size);
    const std::uint64_t max_key = box.dims[0] * box.dims[1] * box.dims[2] - 1;
    const int index_bits = detail::BitWidth(cloud.size() - 1);

    FilterResult result;
    result.cloud = detail::BitWidth(max_key) + index_bits <= 64
                       ? DownsampleByKey(cloud, inverse_leaf, box, max_key, PackedKeys{index_bits})
                       : DownsampleByKey(cloud, inverse_leaf, box, max_key, WideKeys{});
    result.points_in = cloud.size();
    result.points_out = result.cloud.size();
    result.detail = "leaf_size=" + detail::FormatNumber(params.leaf_size) + " mm";
    result.seconds = detail::SecondsSince(start);
    return result;
}

}  // namespace pipewall
