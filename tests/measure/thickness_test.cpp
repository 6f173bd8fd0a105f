#include "pipewall/measure/thickness.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/measure/embree_ray_caster.h"
#include "wall_meshes.h"

namespace pipewall {
namespace {

using test::CylinderWall;
using test::LatticeWall;
using test::PolygonHit;

MapGrid Grid(double x_start, double dx, int n_x, int n_theta) {
    MapGrid grid;
    grid.x_start = x_start;
    grid.dx = dx;
    grid.n_x = n_x;
    grid.n_theta = n_theta;
    return grid;
}

// Chord-exact distance to a ring polygon of radius r with the test meshes' angular tessellation,
// per map column.
std::vector<double> ChordHits(double r, int n_seg, const MapGrid& grid) {
    const TriangleMesh ring = CylinderWall(r, 0.0, 1.0, 1, n_seg);
    std::vector<double> hits;
    for (int j = 0; j < grid.n_theta; ++j) hits.push_back(PolygonHit(ring, n_seg, grid.Theta(j)));
    return hits;
}

TEST(MeasureThickness, CylinderShellGivesChordCorrectedThickness) {
    const int n_seg = 720;
    const auto caster = MakeEmbreeRayCaster(CylinderWall(263.0, 0.0, 40.0, 40, n_seg),
                                            CylinderWall(275.0, 0.0, 40.0, 40, n_seg));
    const MapGrid grid = Grid(0.25, 0.5, 79, 900);
    MeasureReport report;
    const ThicknessMap map = MeasureThickness(*caster, grid, &report);
    ASSERT_EQ(map.grid, grid);
    ASSERT_EQ(map.thickness.size(), grid.size());
    const std::vector<double> inner_hits = ChordHits(263.0, n_seg, grid);
    const std::vector<double> outer_hits = ChordHits(275.0, n_seg, grid);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const double r_in = inner_hits[j];
            const double r_out = outer_hits[j];
            const std::size_t k = grid.Index(i, j);
            ASSERT_NEAR(map.inner_radius[k], r_in, 1e-4);
            ASSERT_NEAR(map.outer_radius[k], r_out, 1e-4);
            ASSERT_NEAR(map.at(i, j), r_out - r_in, 1e-4);
        }
    }
    EXPECT_EQ(map.metadata.at("mode"), caster->name());
    EXPECT_EQ(report.rays, grid.size());
    EXPECT_EQ(report.rays_two_hits, grid.size());
    EXPECT_EQ(report.rays_no_hit + report.rays_one_hit + report.rays_extra_hits, 0u);
    EXPECT_GT(report.seconds, 0.0);
    EXPECT_GT(report.rays_per_second, 0.0);
}

// A 3 mm pit at x in [15, 25], θ in [40°, 60°] and a 2 mm bump at x in [5, 10], θ in [200°, 230°]
// cut into the outer wall's vertices. The mesh slopes between the last nominal and the first
// displaced vertex (0.5 mm, 0.25°); cells in that band are not asserted.
TEST(MeasureThickness, PitAndBumpLandOnTheirCells) {
    const int n_seg = 1440;
    const double eps = 1e-9;
    const auto in = [eps](double v, double lo, double hi) { return v >= lo - eps && v <= hi + eps; };
    const auto outer_r = [&](double x, double phi) {
        const double deg = phi * 180.0 / M_PI;
        if (in(x, 15.0, 25.0) && in(deg, 40.0, 60.0)) return 272.0;
        if (in(x, 5.0, 10.0) && in(deg, 200.0, 230.0)) return 277.0;
        return 275.0;
    };
    const auto caster = MakeEmbreeRayCaster(CylinderWall(263.0, 0.0, 40.0, 80, n_seg),
                                            LatticeWall(outer_r, 0.0, 40.0, 80, n_seg));
    const MapGrid grid = Grid(0.25, 0.5, 80, 720);
    const ThicknessMap map = MeasureThickness(*caster, grid);

    // Tolerant comparisons: θ_j in degrees is not exact, and a column at exactly 40° belongs to
    // the band, not to either side.
    const double tol = 1e-6;
    const auto strictly = [tol](double v, double lo, double hi) { return v > lo + tol && v < hi - tol; };
    const auto band = [tol](double v, double lo, double hi, double step) {
        return (v >= lo - step - tol && v <= lo + tol) || (v >= hi - tol && v <= hi + step + tol);
    };
    const std::vector<double> inner_hits = ChordHits(263.0, n_seg, grid);
    const std::map<double, std::vector<double>> outer_hits = {
        {272.0, ChordHits(272.0, n_seg, grid)},
        {275.0, ChordHits(275.0, n_seg, grid)},
        {277.0, ChordHits(277.0, n_seg, grid)}};
    std::size_t pit_cells = 0, bump_cells = 0;
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const double x = grid.X(i), theta = grid.Theta(j), deg = theta * 180.0 / M_PI;
            const bool in_pit = strictly(x, 15.0, 25.0) && strictly(deg, 40.0, 60.0);
            const bool in_bump = strictly(x, 5.0, 10.0) && strictly(deg, 200.0, 230.0);
            const bool near_pit = in(x, 14.5, 25.5) && in(deg, 39.75, 60.25) &&
                                  (band(x, 15.0, 25.0, 0.5) || band(deg, 40.0, 60.0, 0.25));
            const bool near_bump = in(x, 4.5, 10.5) && in(deg, 199.75, 230.25) &&
                                   (band(x, 5.0, 10.0, 0.5) || band(deg, 200.0, 230.0, 0.25));
            if (near_pit || near_bump) continue;
            const double r_out = in_pit ? 272.0 : in_bump ? 277.0 : 275.0;
            const double want = outer_hits.at(r_out)[j] - inner_hits[j];
            ASSERT_NEAR(map.at(i, j), want, 1e-4) << "cell " << i << "," << j;
            pit_cells += map.at(i, j) < 10.5;
            bump_cells += map.at(i, j) > 13.0;
        }
    }
    // x centres 15.25..24.75 (20 rows) by θ 40.5°..59.5° (39 columns); 5.25..9.75 by 200.5°..229.5°.
    EXPECT_EQ(pit_cells, 20u * 39u);
    EXPECT_EQ(bump_cells, 10u * 59u);
}

TEST(MeasureThickness, MissesAreNaNAndCounted) {
    TriangleMesh inner = CylinderWall(263.0, 0.0, 10.0, 10, 360);
    inner.triangles.erase(inner.triangles.begin(), inner.triangles.begin() + 2 * 360 * 3);  // x < 3
    const auto caster = MakeEmbreeRayCaster(inner, CylinderWall(275.0, 0.0, 10.0, 10, 360));
    const MapGrid grid = Grid(-1.5, 1.0, 10, 100);  // x = -1.5 .. 7.5
    MeasureReport report;
    const ThicknessMap map = MeasureThickness(*caster, grid, &report);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const std::size_t k = grid.Index(i, j);
            const double x = grid.X(i);
            EXPECT_EQ(std::isnan(map.thickness[k]), x < 3.0);
            EXPECT_EQ(std::isnan(map.inner_radius[k]), x < 3.0);
            EXPECT_EQ(std::isnan(map.outer_radius[k]), x < 0.0);
        }
    }
    EXPECT_EQ(report.rays_no_hit, 2u * 100u);
    EXPECT_EQ(report.rays_one_hit, 3u * 100u);
    EXPECT_EQ(report.rays_two_hits, 5u * 100u);
    EXPECT_EQ(report.rays_extra_hits, 0u);
}

TEST(MeasureThickness, ExtraCrossingsAreCountedButIgnored) {
    // A second, complete sheet outside the pipe (a spurious reconstruction layer).
    const TriangleMesh outer = test::Merge(CylinderWall(275.0, 0.0, 10.0, 10, 360),
                                           CylinderWall(290.0, 0.0, 10.0, 10, 360));
    const auto caster = MakeEmbreeRayCaster(CylinderWall(263.0, 0.0, 10.0, 10, 360), outer);
    MeasureReport report;
    const ThicknessMap map = MeasureThickness(*caster, Grid(0.5, 1.0, 10, 90), &report);
    EXPECT_EQ(report.rays_extra_hits, report.rays);
    for (float t : map.thickness) EXPECT_NEAR(t, 12.0, 0.05);
}

TEST(MeasureThickness, RejectsInvalidGrid) {
    const auto caster = MakeEmbreeRayCaster(CylinderWall(263.0, 0.0, 10.0, 2, 16));
    EXPECT_THROW(MeasureThickness(*caster, Grid(0.0, 0.5, 4, 0)), ConfigError);
}

TEST(MedianRadius, CylinderGivesItsRadius) {
    EXPECT_NEAR(MedianRadius(CylinderWall(275.0, 0.0, 10.0, 5, 100)), 275.0, 1e-4);
}

TEST(MedianRadius, TakesTheMiddleVertexRadius) {
    TriangleMesh mesh;
    for (float r : {5.0f, 1.0f, 3.0f}) mesh.vertices.emplace_back(7.0f, 0.6f * r, -0.8f * r);
    EXPECT_NEAR(MedianRadius(mesh), 3.0, 1e-6);
    mesh.vertices.emplace_back(-2.0f, 0.0f, 4.0f);  // radii 1, 3, 4, 5
    EXPECT_NEAR(MedianRadius(mesh), 3.5, 1e-6);
}

TEST(MedianRadius, RejectsEmptyMesh) {
    EXPECT_THROW(MedianRadius(TriangleMesh{}), InputError);
}

}  // namespace
}  // namespace pipewall
