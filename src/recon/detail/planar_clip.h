#pragma once

#include <Eigen/Core>
#include <array>

namespace pipewall::detail {

/// A triangle's plane with an orthonormal frame: the origin at its first corner, u along its first
/// edge, n its unit normal (right-handed with the winding) and w = n × u, so that the triangle
/// projects counter-clockwise.
struct PlaneFrame {
    Eigen::Vector3d origin, u, w, n;

    /// Orthogonal projection of `x` onto the plane, in (u, w) coordinates.
    Eigen::Vector2d Project(const Eigen::Vector3d& x) const {
        const Eigen::Vector3d d = x - origin;
        return {d.dot(u), d.dot(w)};
    }
    /// The point of the plane at (u, w) coordinates `q`.
    Eigen::Vector3d Lift(const Eigen::Vector2d& q) const { return origin + q.x() * u + q.y() * w; }
};

/// True when abc is too thin to have a plane one can trust: its doubled area is below 1e-10 times
/// its longest edge squared (or it is a point).
bool IsDegenerateTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c);

/// The frame of abc; false (and `frame` unchanged) when IsDegenerateTriangle.
bool MakePlaneFrame(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    PlaneFrame* frame);

using Triangle2 = std::array<Eigen::Vector2d, 3>;

/// Twice the signed area of abc: positive when counter-clockwise.
inline double DoubleSignedArea(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                               const Eigen::Vector2d& c) {
    return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

/// A convex polygon of a plane frame. A triangle clipped by three half-planes has at most six
/// corners in exact arithmetic; each half-plane at most doubles the count whatever the rounding,
/// so 24 always holds the result.
struct ConvexPolygon {
    std::array<Eigen::Vector2d, 24> corners;
    int size = 0;

    /// Absolute area (shoelace).
    double Area() const;
};

/// The counter-clockwise `subject` ∩ `clip` (Sutherland–Hodgman), whatever the winding of
/// `clip`; empty (size 0) when they do not meet, and when `clip` has zero area.
ConvexPolygon ClipTriangle(const Triangle2& subject, const Triangle2& clip);

/// True when the segment pq has a point strictly inside the counter-clockwise triangle: a segment
/// along an edge or through a corner only does not enter it.
bool SegmentEntersTriangle(const Eigen::Vector2d& p, const Eigen::Vector2d& q,
                           const Triangle2& triangle);

/// Whether the closed triangle (either winding; false for zero area) contains p.
bool TriangleContains(const Triangle2& triangle, const Eigen::Vector2d& p);

/// Whether the (closed) bounding boxes of two triangles of the plane meet.
bool BoxesMeet(const Triangle2& a, const Triangle2& b);

/// Whether two closed triangles of the plane (either winding) may meet: false only when their
/// boxes or an edge line separates them, so a degenerate triangle may give a false positive.
bool TrianglesMeet(const Triangle2& a, const Triangle2& b);

}  // namespace pipewall::detail
