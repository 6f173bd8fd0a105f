#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/kd_tree.h"

namespace pipewall::detail {

/// The k nearest neighbours of every point of a set, the point itself included.
struct KNearest {
    /// Neighbours per point (the requested k, or the point count if smaller).
    int k = 0;
    /// Row-major n × k input indices, nearest first.
    std::vector<std::uint32_t> indices;
    /// Row-major n × k squared distances, mm², ascending.
    std::vector<float> sq_dists;

    const std::uint32_t* Row(std::size_t i) const { return indices.data() + i * k; }
};

/// Leaf size of the reconstruction's trees, which answer all-points k-NN batches.
inline constexpr std::size_t kKnnLeafSize = 16;

/// Finds the k nearest neighbours (self included) of every point with a nanoflann kd-tree, in
/// parallel; results do not depend on the thread count.
inline KNearest FindKNearest(const std::vector<Eigen::Vector3f>& points, int k) {
    KNearest out;
    out.k = static_cast<int>(std::min<std::size_t>(k, points.size()));
    if (out.k == 0) return out;
    const PointTree tree(points, kKnnLeafSize);
    out.indices.resize(points.size() * out.k);
    out.sq_dists.resize(points.size() * out.k);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 1024),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                          for (std::size_t i = range.begin(); i != range.end(); ++i)
                              tree.Nearest(points[i], out.k, &out.indices[i * out.k],
                                         &out.sq_dists[i * out.k]);
                      });
    return out;
}

}  // namespace pipewall::detail
