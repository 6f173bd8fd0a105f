#include "pipewall/recon/upsampling.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "../measure/wall_meshes.h"
#include "pipewall/error.h"
#include "pipewall/recon/marching_cubes.h"
#include "support/pipe_sampler.h"

namespace pipewall {
namespace {

// One outer wall of radius 100 mm, 40 mm long, sampled at 1 mm with 0.02 mm noise, with a 3 mm
// pit and a 5 mm × 5 mm hole, which the surface bridges: the analytic radius is the truth.
test::PipeSpec Spec() {
    test::PipeSpec spec;
    spec.inner = false;
    spec.r_outer = 100.0;
    spec.length = 40.0;
    spec.noise = 0.02;
    spec.pits.push_back({Wall::kOuter, 15.0, 1.0, 8.0, 3.0});
    spec.hole_theta_lo = 3.0;
    spec.hole_theta_hi = 3.05;
    spec.hole_x_lo = 20.0;
    spec.hole_x_hi = 25.0;
    spec.seed = 3;
    return spec;
}

double Theta(const Eigen::Vector3f& p) { return std::atan2(double{p.z()}, double{p.y()}); }

struct Wall3 {
    test::PipeSpec spec = Spec();
    PointCloud samples = test::SamplePipe(spec).cloud;
    RimlsField field{samples};
    TriangleMesh mesh;
    Wall3() {
        MarchingCubesParams mc;
        mc.cell_size = 2.0 * field.mean_spacing();
        mesh = ExtractIsoSurface(field, mc).mesh;
    }
};

const Wall3& Shared() {
    static const Wall3 wall;
    return wall;
}

UpsamplingParams AtSpacing(double s) {
    UpsamplingParams p;
    p.spacing = s;
    return p;
}

TEST(UpsampleWall, PointsLieOnTheSurfaceOnTheLattice) {
    const Wall3& w = Shared();
    const double s = 0.4;
    const UpsampledWall up = UpsampleWall(w.mesh, &w.field, RadialLayer::kInnermost, AtSpacing(s));
    ASSERT_TRUE(up.points.has_normals());
    ASSERT_GT(up.points.size(), 100000u);
    const UpsamplingReport& r = up.report;
    EXPECT_DOUBLE_EQ(r.spacing, s);
    EXPECT_STREQ(r.spacing_from, "spacing");
    EXPECT_EQ(r.points_out, up.points.size());
    EXPECT_EQ(r.points_in, w.samples.size());
    const double dtheta = r.dtheta_deg * M_PI / 180.0;
    EXPECT_NEAR(w.spec.r_outer * dtheta, s, 0.01 * s);
    double sum_sq = 0.0, worst = 0.0, worst_field = 0.0, worst_normal = 1.0;
    std::size_t off_lattice = 0, plain = 0;
    for (std::size_t k = 0; k < up.points.size(); ++k) {
        const Eigen::Vector3f& p = up.points.points[k];
        // On the field's zero set, wherever the field itself may stray from the truth.
        double f = 0.0;
        ASSERT_TRUE(w.field.Evaluate(p.cast<double>(), f, nullptr));
        worst_field = std::max(worst_field, std::abs(f));
        const double theta = Theta(p);
        const Eigen::Vector3d n = test::SurfaceNormal(w.spec, Wall::kOuter, p.x(), theta);
        worst_normal = std::min(worst_normal, n.dot(up.points.normals[k].cast<double>()));
        // The field rounds the pit's bottom (4 mm radius of curvature at a 1 mm spacing): the
        // truth test and the lattice test are for the plain wall.
        if (std::hypot(p.x() - 15.0, 100.0 * std::remainder(theta - 1.0, 2 * M_PI)) < 10.0)
            continue;
        ++plain;
        const double residual = std::hypot(double{p.y()}, double{p.z()}) -
                                test::SurfaceRadius(w.spec, Wall::kOuter, p.x(), theta);
        sum_sq += residual * residual;
        worst = std::max(worst, std::abs(residual));
        // Away from the pit the projection moves a node along the radius only.
        const double row = p.x() / s - 0.25,
                     column = std::remainder(theta, 2 * M_PI) / dtheta - 0.25;
        off_lattice +=
            std::abs(row - std::round(row)) > 0.01 || std::abs(column - std::round(column)) > 0.01;
    }
    const double rms = std::sqrt(sum_sq / plain);
    // Measured: |f| <= 1.2e-4 mm, RMS 0.0087 mm and max 0.040 mm on the plain wall (noise 0.02 mm
    // averaged by the field; the ends and the hole's rim included), normals within 6.8° of the
    // analytic ones (the pit's flank).
    EXPECT_LT(worst_field, 2e-4);
    EXPECT_LT(rms, 0.013);
    EXPECT_LT(worst, 0.06);
    EXPECT_GT(worst_normal, std::cos(10.0 * M_PI / 180.0));
    EXPECT_GT(plain, up.points.size() / 2);
    EXPECT_EQ(off_lattice, 0u);
}

// Points more than `depth` inside the hole, and those outside the data's x extent.
std::pair<std::size_t, std::size_t> Invented(const UpsampledWall& up, const test::PipeSpec& spec,
                                             const Aabb& data, double depth) {
    std::size_t in_hole = 0, beyond_ends = 0;
    for (const Eigen::Vector3f& p : up.points.points) {
        beyond_ends += p.x() < data.min.x() || p.x() > data.max.x();
        const double theta = std::remainder(Theta(p), 2 * M_PI);
        const double inside = std::min({p.x() - spec.hole_x_lo, spec.hole_x_hi - p.x(),
                                        spec.r_outer * (theta - spec.hole_theta_lo),
                                        spec.r_outer * (spec.hole_theta_hi - theta)});
        in_hole += inside > depth;
    }
    return {in_hole, beyond_ends};
}

TEST(UpsampleWall, StaysOnTheScannedWall) {
    const Wall3& w = Shared();
    const Aabb data = BoundsOf(w.samples.points);
    const UpsampledWall up =
        UpsampleWall(w.mesh, &w.field, RadialLayer::kInnermost, AtSpacing(0.4));
    // The hole's middle lies 2.5 mm from its samples: more than 1.5 h, whatever the rim does to h.
    EXPECT_EQ(Invented(up, w.spec, data, 1.5), std::make_pair(std::size_t{0}, std::size_t{0}));
    EXPECT_GT(up.report.uncovered, 0u);
    EXPECT_EQ(up.report.seeds,
              up.report.points_out + up.report.uncovered + up.report.projection_failures);
    // Without the trim the surface that bridges the hole would be kept.
    UpsamplingParams untrimmed = AtSpacing(0.4);
    untrimmed.max_sample_distance = 100.0;
    const UpsampledWall all = UpsampleWall(w.mesh, &w.field, RadialLayer::kInnermost, untrimmed);
    EXPECT_GT(Invented(all, w.spec, data, 1.5).first, 10u);
}

TEST(UpsampleWall, DerivedSpacingGivesTheFactorAndGridResolutionThePapersCell) {
    const Wall3& w = Shared();
    const UpsampledWall by_factor =
        UpsampleWall(w.mesh, &w.field, RadialLayer::kInnermost, UpsamplingParams{});
    EXPECT_STREQ(by_factor.report.spacing_from, "factor");
    // The mesh reaches a support radius past the data at both ends (about 5 % of its area here);
    // the lattice stops at the data.
    EXPECT_GT(by_factor.report.factor(), 4.5);
    EXPECT_LT(by_factor.report.factor(), 5.0);

    UpsamplingParams paper;
    paper.grid_resolution = 400;
    paper.spacing = 0.3;  // R takes precedence
    const UpsampledWall by_r = UpsampleWall(w.mesh, &w.field, RadialLayer::kInnermost, paper);
    const Aabb box = BoundsOf(w.mesh.vertices);
    EXPECT_STREQ(by_r.report.spacing_from, "grid_resolution");
    EXPECT_DOUBLE_EQ(by_r.report.spacing, (box.max - box.min).cast<double>().maxCoeff() / 400);
}

TEST(UpsampleWall, SameOutputWhateverTheThreadCount) {
    const Wall3& w = Shared();
    const UpsampledWall parallel =
        UpsampleWall(w.mesh, &w.field, RadialLayer::kInnermost, AtSpacing(0.5));
    UpsampledWall serial;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        serial = UpsampleWall(w.mesh, &w.field, RadialLayer::kInnermost, AtSpacing(0.5));
    }
    ASSERT_EQ(parallel.points.size(), serial.points.size());
    EXPECT_EQ(parallel.points.points, serial.points.points);
    EXPECT_EQ(parallel.points.normals, serial.points.normals);
}

TEST(UpsampleWall, WithoutAFieldSamplesTheMeshAcrossTheSeam) {
    // 120 rings × 720 segments: facets 0.33 mm × 0.44 mm on a 50 mm radius, chord sag 0.5 µm.
    const TriangleMesh mesh = test::CylinderWall(50.0, 0.0, 40.0, 120, 720);
    UpsamplingParams params = AtSpacing(0.25);
    const UpsampledWall up = UpsampleWall(mesh, nullptr, RadialLayer::kInnermost, params);
    const std::int64_t rows = 160, columns = std::lround(2 * M_PI * 50.0 / 0.25);
    EXPECT_EQ(up.report.lattice_nodes, std::size_t(rows * columns));
    // Every node of the closed cylinder has a triangle over it, the seam's included.
    EXPECT_EQ(up.points.size(), up.report.lattice_nodes);
    EXPECT_EQ(up.report.points_in, mesh.vertices.size());
    for (std::size_t k = 0; k < up.points.size(); ++k) {
        const Eigen::Vector3f& p = up.points.points[k];
        EXPECT_NEAR(std::hypot(p.y(), p.z()), 50.0, 1e-3);
        const Eigen::Vector3d radial = Eigen::Vector3d(0, p.y(), p.z()).normalized();
        EXPECT_GT(up.points.normals[k].cast<double>().dot(radial), 0.9999);
    }
}

TEST(UpsampleMeshWalls, OneMeshWithBothWallsGivesEachWallItsPoints) {
    const TriangleMesh inner = test::CylinderWall(44.0, 0.0, 20.0, 40, 360);
    const TriangleMesh outer = test::CylinderWall(50.0, 0.0, 20.0, 40, 360);
    const auto separate = UpsampleMeshWalls(inner, outer, TriangleMesh{}, AtSpacing(0.5));
    const auto merged = UpsampleMeshWalls(TriangleMesh{}, TriangleMesh{}, test::Merge(inner, outer),
                                          AtSpacing(0.5));
    for (const auto* walls : {&separate, &merged}) {
        for (int w = 0; w < 2; ++w) {
            const double radius = w == 0 ? 44.0 : 50.0;
            ASSERT_GT((*walls)[w].points.size(), 10000u);
            for (const Eigen::Vector3f& p : (*walls)[w].points.points)
                ASSERT_NEAR(std::hypot(p.y(), p.z()), radius, 0.01) << w;
        }
    }
    // Separate meshes each get a lattice for their own radius; the merged one shares one.
    EXPECT_LT(separate[0].points.size(), separate[1].points.size());
    EXPECT_EQ(merged[0].points.size(), merged[1].points.size());
}

std::string ConfigMessage(const TriangleMesh& mesh, const RimlsField* field,
                          const UpsamplingParams& params) {
    try {
        UpsampleWall(mesh, field, RadialLayer::kInnermost, params);
    } catch (const ConfigError& e) {
        return e.what();
    }
    return "";
}

TEST(UpsampleWall, AbsurdSettingsAreRefusedNamingTheKey) {
    const Wall3& w = Shared();
    const std::string tiny = ConfigMessage(w.mesh, &w.field, AtSpacing(1e-9));
    EXPECT_NE(tiny.find("upsampling.spacing"), std::string::npos) << tiny;
    UpsamplingParams capped = AtSpacing(0.05);
    capped.max_points = 100000;
    const std::string many = ConfigMessage(w.mesh, &w.field, capped);
    EXPECT_NE(many.find("upsampling.spacing"), std::string::npos) << many;
    EXPECT_NE(many.find("max_points"), std::string::npos) << many;
    UpsamplingParams dense_factor;
    dense_factor.factor = 1000.0;
    dense_factor.max_points = 100000;
    EXPECT_NE(ConfigMessage(w.mesh, &w.field, dense_factor).find("upsampling.factor"),
              std::string::npos);
    UpsamplingParams fine_r;
    fine_r.grid_resolution = 50000;
    fine_r.max_points = 100000;
    EXPECT_NE(ConfigMessage(w.mesh, &w.field, fine_r).find("upsampling.grid_resolution"),
              std::string::npos);
    UpsamplingParams bad;
    bad.factor = 0.0;
    EXPECT_NE(ConfigMessage(w.mesh, &w.field, bad).find("upsampling.factor"), std::string::npos);
    bad = UpsamplingParams{};
    bad.max_sample_distance = -1.0;
    EXPECT_NE(ConfigMessage(w.mesh, &w.field, bad).find("max_sample_distance"), std::string::npos);
    EXPECT_THROW(
        UpsampleWall(TriangleMesh{}, &w.field, RadialLayer::kInnermost, UpsamplingParams{}),
        InputError);
}

}  // namespace
}  // namespace pipewall
