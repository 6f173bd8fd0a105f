#pragma once

#include <nanoflann.hpp>

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "pipewall/types.h"

namespace pipewall::detail {

/// nanoflann dataset adaptor over a point vector (no copy).
struct PointsAdaptor {
    const std::vector<Eigen::Vector3f>& points;

    std::size_t kdtree_get_point_count() const { return points.size(); }
    float kdtree_get_pt(std::uint32_t i, std::size_t dim) const { return points[i][dim]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
        return false;
    }
};

/// A k-d tree over a point vector, which must outlive it. Queries are const and thread-safe.
/// Its L2_Simple metric sums (a - b)² per axis in float in x, y, z order: the very formula of
/// FLANN's L2_Simple<float> behind pcl::KdTreeFLANN, so squared distances agree with PCL's bit for
/// bit.
class PointTree {
   public:
    /// Small leaves favour the short k-NN queries the filters make.
    static constexpr std::size_t kDefaultLeafSize = 10;

    explicit PointTree(const std::vector<Eigen::Vector3f>& points,
                       std::size_t leaf_size = kDefaultLeafSize)
        : adaptor_{points}, tree_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(leaf_size)) {}
    explicit PointTree(const PointCloud& cloud) : PointTree(cloud.points) {}

    /// The k nearest points of `query` (itself included when it is in the set), ascending
    /// squared distance; returns how many were found (< k only when the set is smaller).
    std::size_t Nearest(const Eigen::Vector3f& query, std::size_t k, std::uint32_t* indices,
                        float* squared_distances) const {
        return tree_.knnSearch(query.data(), k, indices, squared_distances);
    }

    /// Number of points (the query itself included when in the set) at squared distance
    /// < `squared_radius`.
    std::size_t CountWithin(const Eigen::Vector3f& query, float squared_radius) const {
        std::vector<std::pair<std::uint32_t, float>> matches;
        return Within(query, squared_radius, matches);
    }

    /// The points (the query itself included when in the set) at squared distance
    /// < `squared_radius` as (index, squared distance) in `matches`, unsorted; returns how many.
    std::size_t Within(const Eigen::Vector3f& query, float squared_radius,
                       std::vector<std::pair<std::uint32_t, float>>& matches) const {
        nanoflann::SearchParams params;
        params.sorted = false;
        return tree_.radiusSearch(query.data(), squared_radius, matches, params);
    }

    const std::vector<Eigen::Vector3f>& points() const { return adaptor_.points; }

   private:
    using Tree = nanoflann::KDTreeSingleIndexAdaptor<
        nanoflann::L2_Simple_Adaptor<float, PointsAdaptor, float, std::uint32_t>, PointsAdaptor, 3,
        std::uint32_t>;
    PointsAdaptor adaptor_;
    Tree tree_;
};

}  // namespace pipewall::detail
