#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <limits>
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

/// `knn` of a point set, restricted to the points a removal kept (`kept`: ascending indices into
/// that set; `kept_points` their coordinates): what FindKNearest(kept_points, knn.k) finds, with
/// a search only for the rows that lost a neighbour to the removal. The rest are renumbered.
inline KNearest KeptNearest(const KNearest& knn, const std::vector<std::uint32_t>& kept,
                            const std::vector<Eigen::Vector3f>& kept_points) {
    if (kept_points.size() < static_cast<std::size_t>(knn.k))
        return FindKNearest(kept_points, knn.k);
    constexpr std::uint32_t kRemoved = std::numeric_limits<std::uint32_t>::max();
    const std::size_t before = knn.k > 0 ? knn.indices.size() / knn.k : 0;
    std::vector<std::uint32_t> renumbered(before, kRemoved);
    for (std::size_t i = 0; i < kept.size(); ++i)
        renumbered[kept[i]] = static_cast<std::uint32_t>(i);
    KNearest out;
    out.k = knn.k;
    out.indices.resize(kept.size() * out.k);
    out.sq_dists.resize(kept.size() * out.k);
    std::vector<char> lost(kept.size(), 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, kept.size(), 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                          for (std::size_t i = range.begin(); i != range.end(); ++i) {
                              const std::uint32_t* row = knn.Row(kept[i]);
                              const std::size_t at = i * out.k;
                              for (int j = 0; j < out.k; ++j) {
                                  lost[i] |= renumbered[row[j]] == kRemoved;
                                  out.indices[at + j] = renumbered[row[j]];
                              }
                              std::copy_n(&knn.sq_dists[kept[i] * std::size_t(knn.k)], out.k,
                                          &out.sq_dists[at]);
                          }
                      });
    if (std::find(lost.begin(), lost.end(), 1) == lost.end()) return out;
    const PointTree tree(kept_points, kKnnLeafSize);
    tbb::parallel_for(std::size_t{0}, kept.size(), [&](std::size_t i) {
        if (lost[i])
            tree.Nearest(kept_points[i], out.k, &out.indices[i * out.k], &out.sq_dists[i * out.k]);
    });
    return out;
}

}  // namespace pipewall::detail
