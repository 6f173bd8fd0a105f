#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace pipewall {

/// Which wall of a pipe a point, mesh or hit belongs to.
enum class Wall : std::uint8_t {
    kInner,   ///< bore surface, normals point toward the axis
    kOuter,   ///< outside surface, normals point away from the axis
    kUnknown  ///< outlier or unclassifiable point
};

/// A point cloud in millimetres. `normals` is either empty or has one unit vector per point.
struct PointCloud {
    std::vector<Eigen::Vector3f> points;
    std::vector<Eigen::Vector3f> normals;

    std::size_t size() const { return points.size(); }
    bool empty() const { return points.empty(); }
    bool has_normals() const { return !normals.empty() && normals.size() == points.size(); }
};

/// An indexed triangle mesh in millimetres, a flat struct for input and output (it copies straight
/// into Embree's vertex and index buffers). Triangles index `vertices`; winding is counter-clockwise
/// seen from the side the surface normal points to.
struct TriangleMesh {
    std::vector<Eigen::Vector3f> vertices;
    std::vector<Eigen::Vector3i> triangles;

    bool empty() const { return triangles.empty(); }
};

/// Axis-aligned box, `min` <= `max` on every axis when valid.
struct Aabb {
    Eigen::Vector3f min{Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity())};
    Eigen::Vector3f max{Eigen::Vector3f::Constant(-std::numeric_limits<float>::infinity())};

    bool valid() const { return (min.array() <= max.array()).all(); }
    void Extend(const Eigen::Vector3f& p) {
        min = min.cwiseMin(p);
        max = max.cwiseMax(p);
    }
};

/// Bounding box of a set of points; invalid (min > max) when `points` is empty.
inline Aabb BoundsOf(const std::vector<Eigen::Vector3f>& points) {
    Aabb box;
    for (const auto& p : points) box.Extend(p);
    return box;
}

}  // namespace pipewall
