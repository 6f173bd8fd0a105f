#pragma once

// Hand-built pipe walls and independent double-precision truth for the measure tests.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "pipewall/types.h"

namespace pipewall::test {

/// A wall tessellated on a regular (x, φ) lattice: rings at x0 + k·(x1 − x0)/n_rings, n_seg
/// vertices per ring at φ_m = m·2π/n_seg and radius radius(x, φ). Two triangles per quad.
inline TriangleMesh LatticeWall(const std::function<double(double, double)>& radius, double x0,
                                double x1, int n_rings, int n_seg) {
    TriangleMesh mesh;
    for (int k = 0; k <= n_rings; ++k) {
        const double x = x0 + (x1 - x0) * k / n_rings;
        for (int m = 0; m < n_seg; ++m) {
            const double phi = 2.0 * M_PI * m / n_seg;
            const double r = radius(x, phi);
            mesh.vertices.emplace_back(static_cast<float>(x), static_cast<float>(r * std::cos(phi)),
                                       static_cast<float>(r * std::sin(phi)));
        }
    }
    for (int k = 0; k < n_rings; ++k) {
        for (int m = 0; m < n_seg; ++m) {
            const int a = k * n_seg + m;
            const int b = k * n_seg + (m + 1) % n_seg;
            mesh.triangles.emplace_back(a, b, b + n_seg);
            mesh.triangles.emplace_back(a, b + n_seg, a + n_seg);
        }
    }
    return mesh;
}

inline TriangleMesh CylinderWall(double radius, double x0, double x1, int n_rings, int n_seg) {
    return LatticeWall([radius](double, double) { return radius; }, x0, x1, n_rings, n_seg);
}

inline TriangleMesh Merge(const TriangleMesh& a, const TriangleMesh& b) {
    TriangleMesh out = a;
    const int base = static_cast<int>(a.vertices.size());
    out.vertices.insert(out.vertices.end(), b.vertices.begin(), b.vertices.end());
    for (const auto& t : b.triangles) out.triangles.emplace_back(t + Eigen::Vector3i::Constant(base));
    return out;
}

/// Distance along the 2D ray from the origin at angle θ to the closed polygon of the first
/// `n_seg` vertices of `mesh` (one ring of a CylinderWall), from the float vertices in double:
/// the exact hit on the flat facets, chord effect included. +inf if none.
inline double PolygonHit(const TriangleMesh& mesh, int n_seg, double theta) {
    const double dy = std::cos(theta), dz = std::sin(theta);
    double best = std::numeric_limits<double>::infinity();
    for (int m = 0; m < n_seg; ++m) {
        const Eigen::Vector3d p = mesh.vertices[m].cast<double>();
        const Eigen::Vector3d q = mesh.vertices[(m + 1) % n_seg].cast<double>();
        const double ey = q.y() - p.y(), ez = q.z() - p.z();
        const double den = dy * ez - dz * ey;
        if (den == 0.0) continue;
        const double t = (p.y() * ez - p.z() * ey) / den;
        const double s = (p.y() * dz - p.z() * dy) / den;
        if (t > 0.0 && s >= 0.0 && s <= 1.0) best = std::min(best, t);
    }
    return best;
}

/// One ray/triangle crossing found by brute force: distance, how far (in barycentric units) the
/// hit is from the triangle's border and |cos| of the incidence angle, so tests can skip rays that
/// graze an edge and scale tolerances for oblique hits (float t error grows like 1 / cos).
struct Crossing {
    double t;
    double margin;
    double cosine;
    int triangle;
};

/// Möller–Trumbore in double over every triangle of `mesh`, sorted by t.
inline std::vector<Crossing> BruteForceCrossings(const TriangleMesh& mesh, const Eigen::Vector3d& org,
                                                 const Eigen::Vector3d& dir) {
    std::vector<Crossing> out;
    for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
        const Eigen::Vector3d v0 = mesh.vertices[mesh.triangles[f][0]].cast<double>();
        const Eigen::Vector3d e1 = mesh.vertices[mesh.triangles[f][1]].cast<double>() - v0;
        const Eigen::Vector3d e2 = mesh.vertices[mesh.triangles[f][2]].cast<double>() - v0;
        const Eigen::Vector3d p = dir.cross(e2);
        const double det = e1.dot(p);
        if (std::abs(det) < 1e-12) continue;
        const Eigen::Vector3d s = org - v0;
        const double u = s.dot(p) / det;
        const Eigen::Vector3d q = s.cross(e1);
        const double v = dir.dot(q) / det;
        const double t = e2.dot(q) / det;
        const double margin = std::min({u, v, 1.0 - u - v});
        if (margin >= -1e-12 && t > 0.0) {  // a hair of slack: rays exactly on an edge
            const double cosine = std::abs(e1.cross(e2).normalized().dot(dir.normalized()));
            out.push_back({t, margin, cosine, static_cast<int>(f)});
        }
    }
    std::sort(out.begin(), out.end(), [](const Crossing& a, const Crossing& b) { return a.t < b.t; });
    return out;
}

}  // namespace pipewall::test
