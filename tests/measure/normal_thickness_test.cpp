#include "pipewall/measure/normal_thickness.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/closest_point.h"
#include "pipewall/error.h"
#include "pipewall/measure/embree_ray_caster.h"
#include "pipewall/measure/thickness.h"
#include "wall_meshes.h"

namespace pipewall {
namespace {

ThicknessMap Measure(const TriangleMesh& inner, const TriangleMesh& outer, const MapGrid& grid) {
    return MeasureThickness(*MakeEmbreeRayCaster(inner, outer), grid);
}

// The inner-wall point of a pixel, as NormalThickness takes it.
Eigen::Vector3d InnerPoint(const ThicknessMap& map, int i, int j) {
    const double r = map.inner_radius[map.grid.Index(i, j)], theta = map.grid.Theta(j);
    return {map.grid.X(i), r * std::cos(theta), r * std::sin(theta)};
}

// A rectangle {base + u·a + v·b : u, v ∈ [0, 1]} as two triangles.
TriangleMesh Rectangle(const Eigen::Vector3d& base, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    TriangleMesh mesh;
    for (const Eigen::Vector3d& p : {base, Eigen::Vector3d(base + a), Eigen::Vector3d(base + a + b),
                                     Eigen::Vector3d(base + b)}) {
        mesh.vertices.push_back(p.cast<float>());
    }
    mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
    return mesh;
}

TEST(NormalThickness, EqualsTheRadialThicknessOnAPlainWall) {
    const TriangleMesh inner = test::CylinderWall(100.0, 0.0, 20.0, 40, 3600);
    const TriangleMesh outer = test::CylinderWall(110.0, 0.0, 20.0, 40, 3600);
    ThicknessMap map = Measure(inner, outer, MapGrid{0.25, 0.5, 40, 360});
    const std::vector<float> normal = NormalThickness(map, outer);
    ASSERT_EQ(normal.size(), map.grid.size());
    double worst = 0.0;
    for (std::size_t k = 0; k < normal.size(); ++k) {
        ASSERT_TRUE(std::isfinite(normal[k])) << k;
        worst = std::max(worst, std::abs(double(normal[k]) - map.thickness[k]));
    }
    EXPECT_LT(worst, 1e-4);  // the issue asks for 1e-3
}

// Parallel planes y = x·tan α + a (inner) and + w (outer), tilted by α along the axis: a ray at θ
// crosses the wall over w / cos θ, the planes are w·cos α apart.
TEST(NormalThickness, TiltedPlanePairIsWCosAlphaWhereTheRayReadsWOverCosTheta) {
    const double alpha = 25.0 * M_PI / 180.0, a = 100.0, w = 8.0;
    const Eigen::Vector3d along(1.0, std::tan(alpha), 0.0);
    const Eigen::Vector3d across(0.0, 0.0, 1.0);
    const auto plane = [&](double offset) {
        return Rectangle({-40.0, offset - 40.0 * std::tan(alpha), -80.0}, 120.0 * along, 160.0 * across);
    };
    const TriangleMesh inner = plane(a), outer = plane(a + w);
    const ThicknessMap map = Measure(inner, outer, MapGrid{0.5, 1.0, 40, 360});
    const std::vector<float> normal = NormalThickness(map, outer);
    int checked = 0;
    for (int i = 0; i < map.grid.n_x; ++i) {
        for (int j : {0, 10, 20, 30, 330, 340, 350}) {
            const std::size_t k = map.grid.Index(i, j);
            const double theta = map.grid.Theta(j);
            ASSERT_NEAR(map.thickness[k], w / std::cos(theta), 2e-4) << i << " " << j;
            ASSERT_NEAR(normal[k], w * std::cos(alpha), 2e-4) << i << " " << j;
            ++checked;
        }
    }
    EXPECT_EQ(checked, 40 * 7);
    // Rays that miss the planes have neither thickness.
    EXPECT_TRUE(std::isnan(normal[map.grid.Index(5, 180)]));
}

// A lattice over part of the circumference: x0..x1 in n_rings, φ in [−half, half] in n_seg.
TriangleMesh Patch(const std::function<double(double, double)>& radius, double x0, double x1, int n_rings,
                   double half, int n_seg) {
    TriangleMesh mesh;
    for (int k = 0; k <= n_rings; ++k) {
        const double x = x0 + (x1 - x0) * k / n_rings;
        for (int m = 0; m <= n_seg; ++m) {
            const double phi = -half + 2.0 * half * m / n_seg;
            const double r = radius(x, phi);
            mesh.vertices.emplace_back(float(x), float(r * std::cos(phi)), float(r * std::sin(phi)));
        }
    }
    const int row = n_seg + 1;
    for (int k = 0; k < n_rings; ++k) {
        for (int m = 0; m < n_seg; ++m) {
            const int p = k * row + m;
            mesh.triangles.emplace_back(p, p + 1, p + 1 + row);
            mesh.triangles.emplace_back(p, p + 1 + row, p + row);
        }
    }
    return mesh;
}

// A spherical pit: a ball of radius ρ centred outside the outer wall (radius R) at C, carving a
// cap of depth d into it. The corroded outer surface is the cylinder outside the ball and the
// sphere inside the cylinder; the exact distance from a point below it is the least of the
// sphere's (if its nearest sphere point lies on the cap), the cylinder's (if the radial foot is
// outside the ball) and the crease circle's, sampled finely.
struct SphericalPit {
    double R = 110.0, rho = 8.0, depth = 3.0, x = 20.0;
    Eigen::Vector3d Centre() const { return {x, R + rho - depth, 0.0}; }

    double OuterRadius(double px, double phi) const {
        const Eigen::Vector3d dir(0.0, std::cos(phi), std::sin(phi));
        const Eigen::Vector3d origin(px, 0.0, 0.0), oc = origin - Centre();
        const double b = oc.dot(dir), c = oc.squaredNorm() - rho * rho, disc = b * b - c;
        if (disc < 0.0) return R;
        return std::min(R, -b - std::sqrt(disc));
    }
    double Distance(const Eigen::Vector3d& p) const {
        const Eigen::Vector3d c = Centre();
        double best = std::numeric_limits<double>::infinity();
        const Eigen::Vector3d q = c + rho * (p - c).normalized();
        if (std::hypot(q.y(), q.z()) <= R) best = std::min(best, (p - c).norm() - rho);
        const double r_p = std::hypot(p.y(), p.z());
        const Eigen::Vector3d foot(p.x(), p.y() * R / r_p, p.z() * R / r_p);
        if ((foot - c).norm() >= rho) best = std::min(best, R - r_p);
        for (int s = 0; s <= 4000; ++s) {
            const double phi = -0.08 + 0.16 * s / 4000.0;
            const Eigen::Vector3d on(0.0, R * std::cos(phi), R * std::sin(phi));
            const double lateral2 = (on - Eigen::Vector3d(0.0, c.y(), c.z())).squaredNorm();
            if (lateral2 > rho * rho) continue;
            for (double sign : {-1.0, 1.0}) {
                const Eigen::Vector3d crease(c.x() + sign * std::sqrt(rho * rho - lateral2), on.y(), on.z());
                best = std::min(best, (crease - p).norm());
            }
        }
        return best;
    }
};

TEST(NormalThickness, SphericalPitFlanksAreThinnerThanTheRaysSay) {
    const SphericalPit pit;
    const double half = 0.14;  // 15 mm of arc either side
    const TriangleMesh inner = Patch([](double, double) { return 100.0; }, 0.0, 40.0, 200, half, 300);
    const TriangleMesh outer =
        Patch([&](double x, double phi) { return pit.OuterRadius(x, phi); }, 0.0, 40.0, 800, half, 700);
    // 0.2 mm rows over the pit, columns 0.05° wide.
    const ThicknessMap map = Measure(inner, outer, MapGrid{10.1, 0.2, 100, 7200});
    const std::vector<float> normal = NormalThickness(map, outer);
    double worst = 0.0, largest_gap = 0.0, largest_gap_truth = 0.0, radial_error_there = 0.0;
    int in_pit = 0;
    for (int i = 0; i < map.grid.n_x; i += 2) {
        for (int offset = -120; offset <= 120; offset += 3) {  // ±6°, 11.5 mm of inner arc
            const int j = (offset + 7200) % 7200;
            const std::size_t k = map.grid.Index(i, j);
            ASSERT_TRUE(std::isfinite(normal[k])) << i << " " << j;
            const Eigen::Vector3d p = InnerPoint(map, i, j);
            const double truth = pit.Distance(p);
            worst = std::max(worst, std::abs(normal[k] - truth));
            if (map.thickness[k] < 9.99) ++in_pit;
            if (map.thickness[k] - normal[k] > largest_gap) {
                largest_gap = map.thickness[k] - normal[k];
                const double radial_truth = pit.OuterRadius(p.x(), map.grid.Theta(j)) - 100.0;
                largest_gap_truth = radial_truth - truth;
                radial_error_there = std::abs(map.thickness[k] - radial_truth);
            }
        }
    }
    EXPECT_GT(in_pit, 900);
    EXPECT_LT(worst, 5e-4);
    // The flank's gap between the two definitions, as the sphere gives it, up to how far the
    // lattice's facets move the radial hit on that steep flank.
    EXPECT_GT(largest_gap, 1.5);
    EXPECT_NEAR(largest_gap, largest_gap_truth, radial_error_there + 5e-4);
    EXPECT_LT(radial_error_there, 0.02);
}

// An oval outer wall, about 4 mm outside the inner one (thin beside the grid's cells, so a loose
// bound would skip the cell that holds the nearest point), with two pits (one across θ = 0, where
// the lattice's seam triangles straddle the angle's wrap), a hole, a triangle with two equal
// vertices, a flat sliver and a triangle across the axis, as no pipe has.
TriangleMesh UnevenOuterWall() {
    const auto pit = [](double x, double phi, double x0, double phi0, double depth) {
        const double arc = 104.0 * std::remainder(phi - phi0, 2.0 * M_PI);
        return depth * std::exp(-((x - x0) * (x - x0) + arc * arc) / (2.0 * 1.5 * 1.5));
    };
    TriangleMesh wall = test::LatticeWall(
        [&](double x, double phi) {
            return 104.0 * (1.0 + 0.005 * std::cos(2.0 * phi)) - pit(x, phi, 10.0, -0.01, 2.0) -
                   pit(x, phi, 14.0, 2.0, 1.5);
        },
        0.0, 30.0, 24, 300);
    std::vector<Eigen::Vector3i> kept;
    for (const Eigen::Vector3i& t : wall.triangles) {
        const Eigen::Vector3f c =
            (wall.vertices[t[0]] + wall.vertices[t[1]] + wall.vertices[t[2]]) / 3.0f;
        const double phi = std::atan2(c.z(), c.y());
        if (!(c.x() > 14.0 && c.x() < 17.0 && phi > 1.0 && phi < 1.1)) kept.push_back(t);
    }
    wall.triangles = kept;
    const int v = int(wall.vertices.size());
    // Beside the pit at θ = 0: a triangle with two equal vertices, a sliver with three in a row.
    wall.vertices.emplace_back(9.0f, 103.5f, 0.5f);
    wall.vertices.emplace_back(11.0f, 103.0f, -0.5f);
    wall.vertices.emplace_back(10.0f, 103.25f, 0.0f);
    wall.triangles.emplace_back(v, v, v + 1);
    wall.triangles.emplace_back(v, v + 2, v + 1);
    // Across the axis, between the last two rows of the map.
    wall.vertices.emplace_back(29.1f, -300.0f, -300.0f);
    wall.vertices.emplace_back(29.1f, 300.0f, -300.0f);
    wall.vertices.emplace_back(29.1f, 0.0f, 300.0f);
    wall.triangles.emplace_back(v + 3, v + 4, v + 5);
    return wall;
}

// The nearest triangle by brute force, as the stage defines it: the least distance the closest-
// point routine gives (a degenerate triangle's non-finite one aside), and no more than the radial
// thickness.
float BruteForceNormal(const TriangleMesh& outer, const Eigen::Vector3d& p, double radial) {
    double best = radial;
    for (const Eigen::Vector3i& t : outer.triangles) {
        const auto vertex = [&](int k) { return outer.vertices[std::size_t(t[k])].cast<double>(); };
        const double d =
            (detail::ClosestPointOnTriangle(p, vertex(0), vertex(1), vertex(2)) - p).norm();
        if (d < best) best = d;
    }
    return static_cast<float>(best);
}

TEST(NormalThickness, IsTheNearestTriangleBitForBitOnAnUnevenWallWithDegenerateAndAxialTriangles) {
    const TriangleMesh inner = test::CylinderWall(100.0, 0.0, 30.0, 30, 600);
    const TriangleMesh outer = UnevenOuterWall();
    const ThicknessMap map = Measure(inner, outer, MapGrid{0.5, 1.0, 30, 600});
    const std::vector<float> normal = NormalThickness(map, outer);
    std::vector<float> one_thread;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        one_thread = NormalThickness(map, outer);
    }
    ASSERT_EQ(std::memcmp(normal.data(), one_thread.data(), normal.size() * sizeof(float)), 0);
    int checked = 0, thinner = 0, on_axial = 0;
    for (int i = 0; i < map.grid.n_x; ++i) {
        for (int j = 0; j < map.grid.n_theta; ++j) {
            // Every pixel about the pits (θ = −0.01 and 2), a seventh elsewhere.
            if (j > 15 && j < 585 && std::abs(j - 191) > 15 && j % 7 != 0) continue;
            const std::size_t k = map.grid.Index(i, j);
            if (!std::isfinite(map.thickness[k])) {
                ASSERT_TRUE(std::isnan(normal[k])) << i << " " << j;
                continue;
            }
            const float truth = BruteForceNormal(outer, InnerPoint(map, i, j), map.thickness[k]);
            ASSERT_EQ(normal[k], truth) << i << " " << j;
            ++checked;
            if (std::abs(normal[k] - std::abs(map.grid.X(i) - 29.1)) < 1e-4) {
                ++on_axial;
            } else if (normal[k] < map.thickness[k] - 0.05) {
                ++thinner;
            }
        }
    }
    // What the mesh makes the test cover: most pixels, the triangle across the axis nearest for
    // the rows within a wall's thickness of it, elsewhere thinner than radial on the pits' flanks.
    EXPECT_GT(checked, 4100);
    EXPECT_GT(thinner, 90);
    EXPECT_GT(on_axial, 640);
}

TEST(NormalThickness, RefusesAMapWithoutRadiiAndAnEmptyMesh) {
    const TriangleMesh outer = test::CylinderWall(110.0, 0.0, 20.0, 4, 36);
    const ThicknessMap bare = ThicknessMap::Empty(MapGrid{0.5, 1.0, 4, 8}, false);
    EXPECT_THROW(NormalThickness(bare, outer), InputError);
    const ThicknessMap map = ThicknessMap::Empty(MapGrid{0.5, 1.0, 4, 8}, true);
    EXPECT_THROW(NormalThickness(map, TriangleMesh{}), InputError);
}

}  // namespace
}  // namespace pipewall
