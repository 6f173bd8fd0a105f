#pragma once

#include <nanoflann.hpp>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "pipewall/filters/point_resolution.h"
#include "pipewall/types.h"

namespace pipewall::detail {

/// nanoflann dataset adaptor over PointCloud::points (no copy).
struct CloudAdaptor {
    const std::vector<Eigen::Vector3f>& points;

    std::size_t kdtree_get_point_count() const { return points.size(); }
    float kdtree_get_pt(std::uint32_t i, std::size_t dim) const { return points[i][dim]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
        return false;
    }
};

/// L2_Simple sums (a - b)² per axis in float in x, y, z order: the very formula of FLANN's
/// L2_Simple<float> behind pcl::KdTreeFLANN, so squared distances agree with PCL's bit for bit.
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<float, CloudAdaptor, float, std::uint32_t>, CloudAdaptor, 3,
    std::uint32_t>;

/// A k-d tree over `cloud`, which must outlive it. Queries are const and thread-safe.
class PointTree {
   public:
    explicit PointTree(const PointCloud& cloud)
        : adaptor_{cloud.points},
          tree_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(kLeafSize)) {}

    /// The k nearest points of `query` (itself included when it is in the cloud), ascending
    /// squared distance; returns how many were found (< k only when the cloud is smaller).
    std::size_t Nearest(const Eigen::Vector3f& query, std::size_t k, std::uint32_t* indices,
                        float* squared_distances) const {
        return tree_.knnSearch(query.data(), k, indices, squared_distances);
    }

    /// Number of points (the query itself included when in the cloud) at squared distance
    /// < `squared_radius`.
    std::size_t CountWithin(const Eigen::Vector3f& query, float squared_radius) const {
        std::vector<std::pair<std::uint32_t, float>> matches;
        return Within(query, squared_radius, matches);
    }

    /// The points (the query itself included when in the cloud) at squared distance
    /// < `squared_radius` as (index, squared distance) in `matches`, unsorted; returns how many.
    std::size_t Within(const Eigen::Vector3f& query, float squared_radius,
                       std::vector<std::pair<std::uint32_t, float>>& matches) const {
        nanoflann::SearchParams params;
        params.sorted = false;
        return tree_.radiusSearch(query.data(), squared_radius, matches, params);
    }

    const std::vector<Eigen::Vector3f>& points() const { return adaptor_.points; }

   private:
    // Small leaves favour the short k-NN queries the filters make.
    static constexpr std::size_t kLeafSize = 10;
    CloudAdaptor adaptor_;
    KdTree tree_;
};

/// A resolution estimate and the sample it was measured on.
struct ResolutionSample {
    double resolution = 0.0;             ///< mean nearest-neighbour distance (or x gap), mm
    std::vector<std::uint32_t> indices;  ///< the sampled point indices
};

/// EstimatePointResolution on an already built tree (params already validated, >= 2 points).
ResolutionSample SampleResolution(const PointTree& tree, const PointResolutionParams& params);

}  // namespace pipewall::detail
