#include "recon/detail/planar_clip.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <utility>

namespace pipewall::detail {

bool IsDegenerateTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c) {
    const double longest =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    return !((b - a).cross(c - a).norm() > 1e-10 * longest);
}

bool MakePlaneFrame(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    PlaneFrame* frame) {
    if (IsDegenerateTriangle(a, b, c)) return false;
    frame->origin = a;
    frame->u = (b - a).normalized();
    frame->n = (b - a).cross(c - a).normalized();
    frame->w = frame->n.cross(frame->u);
    return true;
}

double ConvexPolygon::Area() const {
    double twice = 0.0;
    for (int i = 0, j = size - 1; i < size; j = i++) {
        twice += corners[j].x() * corners[i].y() - corners[j].y() * corners[i].x();
    }
    return 0.5 * std::abs(twice);
}

namespace {

bool Inside(const Triangle2& ccw, const Eigen::Vector2d& p) {
    return DoubleSignedArea(ccw[0], ccw[1], p) >= 0.0 &&
           DoubleSignedArea(ccw[1], ccw[2], p) >= 0.0 && DoubleSignedArea(ccw[2], ccw[0], p) >= 0.0;
}

ConvexPolygon PolygonOf(const Triangle2& triangle) {
    ConvexPolygon polygon;
    for (const Eigen::Vector2d& corner : triangle) polygon.corners[polygon.size++] = corner;
    return polygon;
}

}  // namespace

ConvexPolygon ClipTriangle(const Triangle2& subject, const Triangle2& clip) {
    Triangle2 ccw = clip;
    const double orientation = DoubleSignedArea(ccw[0], ccw[1], ccw[2]);
    if (orientation == 0.0) return {};
    if (orientation < 0.0) std::swap(ccw[1], ccw[2]);
    // Most pairs are nested, one triangle much smaller than the other.
    if (Inside(ccw, subject[0]) && Inside(ccw, subject[1]) && Inside(ccw, subject[2])) {
        return PolygonOf(subject);
    }
    if (Inside(subject, ccw[0]) && Inside(subject, ccw[1]) && Inside(subject, ccw[2])) {
        return PolygonOf(ccw);
    }
    ConvexPolygon buffers[2];
    buffers[0] = PolygonOf(subject);
    int current = 0;
    for (int e = 0; e < 3 && buffers[current].size > 0; ++e) {
        const Eigen::Vector2d& a = ccw[e];
        const Eigen::Vector2d& b = ccw[(e + 1) % 3];
        const ConvexPolygon& in = buffers[current];
        ConvexPolygon& kept = buffers[1 - current];
        kept.size = 0;
        double side[24];
        for (int i = 0; i < in.size; ++i) side[i] = DoubleSignedArea(a, b, in.corners[i]);
        for (int i = 0; i < in.size; ++i) {
            const int j = i + 1 == in.size ? 0 : i + 1;
            const Eigen::Vector2d& p = in.corners[i];
            const double sp = side[i], sq = side[j];
            if (sp >= 0.0) kept.corners[kept.size++] = p;
            if ((sp > 0.0 && sq < 0.0) || (sp < 0.0 && sq > 0.0)) {
                kept.corners[kept.size++] = p + (in.corners[j] - p) * (sp / (sp - sq));
            }
        }
        current = 1 - current;
    }
    return buffers[current];
}

bool SegmentEntersTriangle(const Eigen::Vector2d& p, const Eigen::Vector2d& q,
                           const Triangle2& triangle) {
    // The parameters s in [0, 1] of p + s (q - p) strictly inside all three edges form an open
    // interval (lo, hi); the segment enters the triangle when it is not empty.
    double lo = 0.0, hi = 1.0;
    for (int e = 0; e < 3; ++e) {
        const Eigen::Vector2d& a = triangle[e];
        const Eigen::Vector2d& b = triangle[(e + 1) % 3];
        const double fp = DoubleSignedArea(a, b, p), fq = DoubleSignedArea(a, b, q);
        if (fp <= 0.0 && fq <= 0.0) return false;
        if (fp > 0.0 && fq > 0.0) continue;
        const double s = fp / (fp - fq);
        if (fp > 0.0) {
            hi = std::min(hi, s);
        } else {
            lo = std::max(lo, s);
        }
    }
    return lo < hi;
}

bool TriangleContains(const Triangle2& triangle, const Eigen::Vector2d& p) {
    const double orientation = DoubleSignedArea(triangle[0], triangle[1], triangle[2]);
    if (orientation == 0.0) return false;
    for (int e = 0; e < 3; ++e) {
        if (DoubleSignedArea(triangle[e], triangle[e == 2 ? 0 : e + 1], p) * orientation < 0.0) {
            return false;
        }
    }
    return true;
}

bool TrianglesMeet(const Triangle2& a, const Triangle2& b) {
    // Separating axes: two triangles are disjoint when some edge line leaves the other triangle
    // strictly on its outer side. Edges of zero length separate nothing.
    const auto separates = [](const Triangle2& edges, const Triangle2& other) {
        const double orientation = DoubleSignedArea(edges[0], edges[1], edges[2]);
        for (int e = 0; e < 3; ++e) {
            const Eigen::Vector2d& p = edges[e];
            const Eigen::Vector2d& q = edges[e == 2 ? 0 : e + 1];
            bool all_outside = true;
            for (const Eigen::Vector2d& corner : other) {
                if (!(DoubleSignedArea(p, q, corner) * orientation < 0.0)) {
                    all_outside = false;
                    break;
                }
            }
            if (all_outside) return true;
        }
        return false;
    };
    return BoxesMeet(a, b) && !separates(a, b) && !separates(b, a);
}

bool BoxesMeet(const Triangle2& a, const Triangle2& b) {
    for (int axis = 0; axis < 2; ++axis) {
        const double a_min = std::min({a[0][axis], a[1][axis], a[2][axis]});
        const double a_max = std::max({a[0][axis], a[1][axis], a[2][axis]});
        const double b_min = std::min({b[0][axis], b[1][axis], b[2][axis]});
        const double b_max = std::max({b[0][axis], b[1][axis], b[2][axis]});
        if (a_max < b_min || b_max < a_min) return false;
    }
    return true;
}

}  // namespace pipewall::detail
