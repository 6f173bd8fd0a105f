#pragma once

// An independent two-sided distance between two meshes: dense samples of each against the other's
// triangles. It shares no code with the library's certificate (src/recon/mesh_decimation.cpp), so
// the decimation tests and benchmarks/mesh_decimation_bench.cpp measure the bound with it.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>
#include <vector>

#include "pipewall/types.h"

namespace pipewall::test {

inline double SegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                              const Eigen::Vector3d& b) {
    const Eigen::Vector3d d = b - a;
    const double s =
        d.squaredNorm() > 0.0 ? std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
    return (a + s * d - p).norm();
}

// The foot of the perpendicular when it falls inside the triangle, else the nearest edge: a
// different route from the library's (Ericson's Voronoi regions).
inline double TriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    double best =
        std::min({SegmentDistance(p, a, b), SegmentDistance(p, b, c), SegmentDistance(p, c, a)});
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.squaredNorm() > 0.0) {
        const Eigen::Vector3d foot = p - n * ((p - a).dot(n) / n.squaredNorm());
        if ((b - a).cross(foot - a).dot(n) >= 0.0 && (c - b).cross(foot - b).dot(n) >= 0.0 &&
            (a - c).cross(foot - c).dot(n) >= 0.0) {
            best = std::min(best, (p - foot).norm());
        }
    }
    return best;
}

// The triangles of a mesh binned in a uniform grid, each in every cell its box grown by `reach`
// touches: a point's own cell then lists every triangle within `reach` of it.
class TriangleGrid {
   public:
    TriangleGrid(const TriangleMesh& mesh, double reach) : mesh_(mesh), reach_(reach) {
        for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
            Eigen::Vector3d lo = Vertex(t, 0), hi = lo;
            for (int k = 1; k < 3; ++k) {
                lo = lo.cwiseMin(Vertex(t, k));
                hi = hi.cwiseMax(Vertex(t, k));
            }
            const Eigen::Vector3i first = CellOf(lo.array() - reach),
                                  last = CellOf(hi.array() + reach);
            for (int x = first.x(); x <= last.x(); ++x)
                for (int y = first.y(); y <= last.y(); ++y)
                    for (int z = first.z(); z <= last.z(); ++z)
                        cells_[Key({x, y, z})].push_back(int(t));
        }
    }

    // The distance to the nearest triangle, or +inf when none lies within `reach`.
    double Distance(const Eigen::Vector3d& p) const {
        const auto cell = cells_.find(Key(CellOf(p)));
        double best = std::numeric_limits<double>::infinity();
        if (cell == cells_.end()) return best;
        for (const int t : cell->second) {
            best = std::min(best, TriangleDistance(p, Vertex(t, 0), Vertex(t, 1), Vertex(t, 2)));
        }
        return best <= reach_ ? best : std::numeric_limits<double>::infinity();
    }

   private:
    static constexpr double kCell = 1.0;  // mm

    Eigen::Vector3d Vertex(std::size_t t, int k) const {
        return mesh_.vertices[std::size_t(mesh_.triangles[t][k])].cast<double>();
    }
    static Eigen::Vector3i CellOf(const Eigen::Vector3d& p) {
        return (p / kCell).array().floor().cast<int>();
    }
    static std::int64_t Key(const Eigen::Vector3i& c) {
        const auto part = [](int v) { return std::int64_t(v + (1 << 20)) & ((1 << 21) - 1); };
        return (part(c.x()) << 42) | (part(c.y()) << 21) | part(c.z());
    }

    const TriangleMesh& mesh_;
    double reach_;
    std::unordered_map<std::int64_t, std::vector<int>> cells_;
};

// The largest distance from a sample of `from` to `to`: samples on rows parallel to each
// triangle's longest edge, `spacing` apart along and across, corners and edges included.
inline double SampledDistance(const TriangleMesh& from, const TriangleMesh& to, double spacing,
                              double reach) {
    const TriangleGrid grid(to, reach);
    double worst = 0.0;
    for (const Eigen::Vector3i& t : from.triangles) {
        Eigen::Vector3d c[3];
        for (int k = 0; k < 3; ++k) c[k] = from.vertices[std::size_t(t[k])].cast<double>();
        int base = 0;
        for (int k = 1; k < 3; ++k)
            if ((c[(k + 1) % 3] - c[k]).norm() > (c[(base + 1) % 3] - c[base]).norm()) base = k;
        const Eigen::Vector3d a = c[base], b = c[(base + 1) % 3], apex = c[(base + 2) % 3];
        const double height = (b - a).cross(apex - a).norm() / std::max((b - a).norm(), 1e-300);
        const int rows = std::max(1, int(std::ceil(height / spacing)));
        for (int r = 0; r <= rows; ++r) {
            const double v = double(r) / rows;
            const Eigen::Vector3d left = a + v * (apex - a), right = b + v * (apex - b);
            const int steps = std::max(1, int(std::ceil((right - left).norm() / spacing)));
            for (int s = 0; s <= steps; ++s) {
                worst = std::max(worst, grid.Distance(left + (right - left) * (double(s) / steps)));
            }
        }
    }
    return worst;
}

/// The sampled distance both ways, mm.
struct TwoSided {
    double input_to_output = 0.0;
    double output_to_input = 0.0;
    double max() const { return std::max(input_to_output, output_to_input); }
};

/// Samples 0.15 mm apart; a sample with no triangle within 5 x `tolerance` reads +inf, so a
/// distance past that reach still fails a bound check.
inline TwoSided MeasureTwoSided(const TriangleMesh& input, const TriangleMesh& output,
                                double tolerance) {
    const double spacing = 0.15, reach = 5.0 * tolerance;
    return {SampledDistance(input, output, spacing, reach),
            SampledDistance(output, input, spacing, reach)};
}

}  // namespace pipewall::test
