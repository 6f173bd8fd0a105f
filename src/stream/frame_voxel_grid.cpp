#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pipewall/filters/voxel_grid.h"
#include "stream/detail/frame_selection.h"
#include "stream/detail/organized_runs.h"

namespace pipewall::detail {

// VoxelDownsample on the finite points of a frame, single-threaded (VoxelDownsample runs its
// passes on TBB): the same float voxel coordinates, 64-bit keys (x fastest, then y, z) and
// per-voxel double sums in point order, with the (key, point) sort done as a stable LSD radix
// sort on the key bits of key << kIndexBits | point. Frames with 2^kIndexBits points or more, or
// keys too wide for the packing, go to VoxelDownsample itself.
void RunFrameVoxelGrid(const Frame& frame, const VoxelGridParams& params,
                       FrameFilterResult& result) {
    constexpr int kIndexBits = 19, kDigitBits = 11;
    constexpr double kMaxCoordinate = 1.0e9;  // far inside int64 and the key packing
    const float inverse_leaf = 1.0f / static_cast<float>(params.leaf_size);
    thread_local std::vector<std::array<std::int64_t, 3>> cells;
    thread_local std::vector<std::uint32_t> pixels;
    thread_local std::vector<std::uint64_t> keys, sorted;
    cells.clear();
    pixels.clear();
    bool packable = result.points_in < (std::size_t(1) << kIndexBits);
    std::array<std::int64_t, 3> lo{}, hi{};
    for (std::size_t i = 0; i < frame.points.size() && packable; ++i) {
        const Eigen::Vector3f& p = frame.points[i];
        if (!IsFinite(p)) continue;
        std::array<std::int64_t, 3> cell;
        for (int a = 0; a < 3; ++a) {
            const float c = std::floor(p[a] * inverse_leaf);
            packable = packable && std::abs(c) < kMaxCoordinate;
            cell[a] = packable ? static_cast<std::int64_t>(c) : 0;
            lo[a] = cells.empty() ? cell[a] : std::min(lo[a], cell[a]);
            hi[a] = cells.empty() ? cell[a] : std::max(hi[a], cell[a]);
        }
        cells.push_back(cell);
        pixels.push_back(static_cast<std::uint32_t>(i));
    }
    const std::array<std::uint64_t, 3> dims{std::uint64_t(hi[0] - lo[0]) + 1,
                                            std::uint64_t(hi[1] - lo[1]) + 1,
                                            std::uint64_t(hi[2] - lo[2]) + 1};
    const long double voxels = static_cast<long double>(dims[0]) * dims[1] * dims[2];
    if (!packable || voxels > static_cast<long double>(std::uint64_t(1) << (64 - kIndexBits))) {
        SetUnorganized(result, VoxelDownsample(ToPointCloud(frame), params).cloud.points);
        return;
    }
    const std::size_t n = cells.size();
    keys.resize(n);
    sorted.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const auto& c = cells[i];
        const std::uint64_t key =
            (std::uint64_t(c[2] - lo[2]) * dims[1] + std::uint64_t(c[1] - lo[1])) * dims[0] +
            std::uint64_t(c[0] - lo[0]);
        keys[i] = key << kIndexBits | i;
    }
    int key_bits = 0;
    while (key_bits < 64 - kIndexBits && (std::uint64_t(1) << key_bits) < std::uint64_t(voxels)) {
        ++key_bits;
    }
    // Stable passes over the key digits only: equal keys keep their point order.
    std::vector<std::size_t> bucket(std::size_t(1) << kDigitBits);
    for (int shift = kIndexBits; shift < kIndexBits + key_bits; shift += kDigitBits) {
        std::fill(bucket.begin(), bucket.end(), 0);
        const std::uint64_t mask = (std::uint64_t(1) << kDigitBits) - 1;
        for (const std::uint64_t key : keys) ++bucket[(key >> shift) & mask];
        std::size_t start = 0;
        for (auto& b : bucket) start += std::exchange(b, start);
        for (const std::uint64_t key : keys) sorted[bucket[(key >> shift) & mask]++] = key;
        keys.swap(sorted);
    }
    std::vector<Eigen::Vector3f> centroids;
    const std::uint64_t index_mask = (std::uint64_t(1) << kIndexBits) - 1;
    for (std::size_t first = 0; first < n;) {
        const std::uint64_t key = keys[first] >> kIndexBits;
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        std::size_t last = first;
        for (; last < n && (keys[last] >> kIndexBits) == key; ++last) {
            sum += frame.points[pixels[keys[last] & index_mask]].cast<double>();
        }
        centroids.push_back((sum / double(last - first)).cast<float>());
        first = last;
    }
    SetUnorganized(result, std::move(centroids));
}

}  // namespace pipewall::detail
