#include "pipewall/recon/mesh_decimation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include "../measure/wall_meshes.h"
#include "pipewall/error.h"
#include "pipewall/recon/implicit_field.h"
#include "pipewall/recon/marching_cubes.h"
#include "pipewall/recon/mesh_cleanup.h"
#include "sampled_distance.h"

namespace pipewall {
namespace {

using test::MeasureTwoSided;
using test::TwoSided;

constexpr double kRadius = 50.0;
constexpr double kLength = 100.0;

// ---- Test meshes. -------------------------------------------------------------------------------

// r = 50 mm, 100 mm long, `rings` x `segments` quads.
TriangleMesh OpenCylinder(int rings, int segments) {
    return test::CylinderWall(kRadius, 0.0, kLength, rings, segments);
}

// A Gaussian pit 1.5 mm deep (σ = 6 mm on the surface) at x = 40, φ = 1, and a hole of 5 mm
// radius at x = 70, φ = 4.
TriangleMesh PittedCylinderWithHole() {
    TriangleMesh mesh = test::LatticeWall(
        [](double x, double phi) {
            const double dx = x - 40.0, ds = kRadius * (phi - 1.0);
            return kRadius - 1.5 * std::exp(-(dx * dx + ds * ds) / (2.0 * 6.0 * 6.0));
        },
        0.0, kLength, 80, 256);
    std::vector<Eigen::Vector3i> kept;
    for (const Eigen::Vector3i& t : mesh.triangles) {
        Eigen::Vector3d centre = Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) centre += mesh.vertices[std::size_t(t[k])].cast<double>() / 3.0;
        const double dx = centre.x() - 70.0;
        const double ds =
            kRadius * std::remainder(std::atan2(centre.z(), centre.y()) - 4.0, 2 * M_PI);
        if (dx * dx + ds * ds > 5.0 * 5.0) kept.push_back(t);
    }
    mesh.triangles = kept;
    return mesh;
}

// The signed distance to a cylinder of radius 50 about the x axis, defined for x in [0, 30]
// within 4 mm of the surface: marching cubes of it give the slivers and odd fans of a real wall.
class CylinderField : public ImplicitField {
   public:
    bool Evaluate(const Eigen::Vector3d& x, double& value,
                  Eigen::Vector3d* gradient) const override {
        const double r = std::hypot(x.y(), x.z());
        if (x.x() < 0.0 || x.x() > 30.0 || std::abs(r - kRadius) > 4.0 || r == 0.0) return false;
        value = r - kRadius;
        if (gradient) *gradient = Eigen::Vector3d(0.0, x.y() / r, x.z() / r);
        return true;
    }
    bool Project(Eigen::Vector3d& x, Eigen::Vector3d* normal) const override {
        double value;
        Eigen::Vector3d g;
        if (!Evaluate(x, value, &g)) return false;
        x -= value * g;
        if (normal) *normal = g;
        return true;
    }
    void SupportBalls(std::vector<Eigen::Vector3f>& centres,
                      std::vector<float>& radii) const override {
        for (double x = 0.0; x <= 30.0; x += 2.0)
            for (int m = 0; m < 160; ++m) {
                const double phi = 2 * M_PI * m / 160;
                centres.emplace_back(float(x), float(kRadius * std::cos(phi)),
                                     float(kRadius * std::sin(phi)));
                radii.push_back(4.0f);
            }
    }
};

TriangleMesh MarchingCubesCylinder() {
    MarchingCubesParams params;
    params.cell_size = 0.9;
    return ExtractIsoSurface(CylinderField(), params).mesh;
}

// Decimates `input` and checks the bound; that the bound is used, the measured distance above
// `min_used_share` of it (a decimation that kept far inside it fails); the size, below
// `max_kept_share` (about 1.5 times the share measured) of the input's; the boundary loops.
MeshDecimationResult ExpectWithinToleranceAndSmaller(const TriangleMesh& input, double tolerance,
                                                     double max_kept_share, double min_used_share,
                                                     const std::string& what) {
    const MeshDecimationResult result = DecimateWithinTolerance(input, tolerance);
    const TwoSided d = MeasureTwoSided(input, result.mesh, tolerance);
    EXPECT_LE(d.max(), tolerance + 1e-9) << what << ": input -> output " << d.input_to_output
                                         << ", output -> input " << d.output_to_input << " mm";
    EXPECT_GE(d.max(), min_used_share * tolerance) << what;
    EXPECT_LT(double(result.mesh.triangles.size()), max_kept_share * double(input.triangles.size()))
        << what;
    EXPECT_EQ(AnalyzeTopology(result.mesh).boundary_loops, AnalyzeTopology(input).boundary_loops)
        << what;
    std::cout << what << ": " << input.triangles.size() << " -> " << result.mesh.triangles.size()
              << " triangles in " << result.report.seconds << " s; sampled two-sided distance "
              << d.input_to_output << " / " << d.output_to_input << " mm at t = " << tolerance
              << '\n';
    return result;
}

// ---- Tests. -------------------------------------------------------------------------------------

TEST(DecimateWithinTolerance, ZeroToleranceReturnsTheMeshUnchanged) {
    const TriangleMesh cylinder = OpenCylinder(40, 128);
    const MeshDecimationResult result = DecimateWithinTolerance(cylinder, 0.0);
    EXPECT_EQ(result.mesh.vertices, cylinder.vertices);
    EXPECT_EQ(result.mesh.triangles, cylinder.triangles);
    EXPECT_EQ(result.report.triangles_out, result.report.triangles_in);
    EXPECT_EQ(result.report.collapses, 0u);
}

TEST(DecimateWithinTolerance, ANegativeNanOrInfiniteToleranceIsAConfigErrorNamingIt) {
    const TriangleMesh cylinder = test::CylinderWall(kRadius, 0.0, 10.0, 2, 16);
    for (const double bad : {-0.01, std::nan(""), std::numeric_limits<double>::infinity()}) {
        try {
            DecimateWithinTolerance(cylinder, bad);
            ADD_FAILURE() << "accepted " << bad;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find("recon.mesh_decimation: tolerance"),
                      std::string::npos)
                << e.what();
        }
    }
}

struct CylinderCase {
    int rings, segments;
    double tolerance;
    /// About 1.5 times the share of triangles measured to remain.
    double max_kept_share;
};

class DecimatedCylinder : public ::testing::TestWithParam<CylinderCase> {};

// The bound holds both ways on an independent sampled distance. A cylinder's quads are planar
// along its axis, so every interior vertex goes at no cost, and the two boundary rings, which are
// kept, are all that remains: 2 x segments triangles, exact, at every tolerance.
TEST_P(DecimatedCylinder, StaysWithinTheBoundBothWays) {
    const CylinderCase c = GetParam();
    const TriangleMesh cylinder = OpenCylinder(c.rings, c.segments);
    const MeshDecimationResult result = DecimateWithinTolerance(cylinder, c.tolerance);
    const TwoSided d = MeasureTwoSided(cylinder, result.mesh, c.tolerance);
    const double kept = double(result.mesh.triangles.size()) / double(cylinder.triangles.size());
    std::cout << "cylinder " << c.rings << " x " << c.segments << ": " << cylinder.triangles.size()
              << " -> " << result.mesh.triangles.size() << " triangles (" << kept << ") in "
              << result.report.seconds << " s; sampled two-sided distance " << d.input_to_output
              << " / " << d.output_to_input << " mm at t = " << c.tolerance << '\n';
    EXPECT_LE(d.max(), c.tolerance + 1e-9)
        << "input -> output " << d.input_to_output << ", output -> input " << d.output_to_input;
    EXPECT_LT(kept, c.max_kept_share);
    EXPECT_EQ(result.report.triangles_out, result.mesh.triangles.size());
    EXPECT_EQ(result.report.vertices_out, result.mesh.vertices.size());
    EXPECT_EQ(AnalyzeTopology(result.mesh).boundary_loops, 2u);
    EXPECT_EQ(AnalyzeTopology(result.mesh).non_manifold_edges, 0u);
}

// 40 x 128 is the mesh on which OpenMesh's Hausdorff module was measured to end 0.120 mm from
// its input at a 0.02 mm tolerance (docs/ARCHITECTURE.md).
INSTANTIATE_TEST_SUITE_P(Tolerances, DecimatedCylinder,
                         ::testing::Values(CylinderCase{40, 128, 0.02, 0.0375},
                                           CylinderCase{80, 256, 0.02, 0.019}));

TEST(DecimateWithinTolerance, APitAndAHoleStayWithinTheBound) {
    const TriangleMesh pitted = PittedCylinderWithHole();
    ASSERT_EQ(AnalyzeTopology(pitted).boundary_loops, 3u);
    ExpectWithinToleranceAndSmaller(pitted, 0.02, 0.034, 0.3, "pitted cylinder with a hole");
}

// Small enough for the sanitizer suite, which leaves the larger meshes to the Release run.
TEST(DecimateWithinTolerance, ASmallPittedPatchStaysWithinTheBound) {
    const TriangleMesh patch = test::LatticeWall(
        [](double x, double phi) {
            const double dx = x - 5.0, ds = kRadius * (phi - 0.3);
            return kRadius - 0.5 * std::exp(-(dx * dx + ds * ds) / (2.0 * 3.0 * 3.0));
        },
        0.0, 10.0, 8, 128);
    ExpectWithinToleranceAndSmaller(patch, 0.02, 0.24, 0.3, "small pitted patch");
}

TEST(DecimateWithinTolerance, AMarchingCubesWallStaysWithinTheBound) {
    const TriangleMesh wall = MarchingCubesCylinder();
    ASSERT_GT(wall.triangles.size(), 10000u);
    ExpectWithinToleranceAndSmaller(wall, 0.02, 0.048, 0.3, "marching-cubes cylinder");
}

// A zero-area triangle has no plane to project onto: it and its corners stay, the rest decimates.
TEST(DecimateWithinTolerance, AZeroAreaTriangleIsKeptAndTheRestDecimates) {
    TriangleMesh mesh = test::CylinderWall(kRadius, 0.0, 40.0, 32, 128);
    // Split the edge a-b of triangle (a, b, c) at its midpoint m: (a, m, c), (m, b, c) and the
    // flat (a, b, m) that closes the T-junction against the neighbour across a-b.
    const Eigen::Vector3i t = mesh.triangles[1000];
    const int m = int(mesh.vertices.size());
    mesh.vertices.push_back(0.5f *
                            (mesh.vertices[std::size_t(t[0])] + mesh.vertices[std::size_t(t[1])]));
    mesh.triangles[1000] = {t[0], m, t[2]};
    mesh.triangles.push_back({m, t[1], t[2]});
    mesh.triangles.push_back({t[0], t[1], m});
    ASSERT_EQ(AnalyzeTopology(mesh).non_manifold_triangles, 0u);
    const TriangleMesh out = ExpectWithinToleranceAndSmaller(mesh, 0.02, 0.048, 0.0,
                                                             "cylinder with a zero-area triangle")
                                 .mesh;
    const Eigen::Vector3f flat_corner = mesh.vertices[std::size_t(m)];
    EXPECT_NE(std::find(out.vertices.begin(), out.vertices.end(), flat_corner), out.vertices.end());
}

// A third triangle on an edge cannot be held by the half-edge mesh: it is written as it came,
// its corners kept, and the rest still decimates within the bound.
TEST(DecimateWithinTolerance, ATriangleTheHalfEdgeMeshRefusesIsWrittenAsItCame) {
    TriangleMesh mesh = test::CylinderWall(kRadius, 0.0, 40.0, 32, 128);
    const Eigen::Vector3i t = mesh.triangles[2000];
    const Eigen::Vector3f a = mesh.vertices[std::size_t(t[0])],
                          b = mesh.vertices[std::size_t(t[1])];
    const Eigen::Vector3f middle = 0.5f * (a + b);
    mesh.vertices.push_back(middle +
                            0.05f * Eigen::Vector3f(0.0f, middle.y(), middle.z()).normalized());
    const Eigen::Vector3i fin(t[0], t[1], int(mesh.vertices.size()) - 1);
    mesh.triangles.push_back(fin);
    ASSERT_EQ(AnalyzeTopology(mesh).non_manifold_triangles, 1u);
    const MeshDecimationResult result = DecimateWithinTolerance(mesh, 0.02);
    EXPECT_EQ(result.report.kept_non_manifold_triangles, 1u);
    const auto& v = result.mesh.vertices;
    const bool fin_written = std::any_of(
        result.mesh.triangles.begin(), result.mesh.triangles.end(), [&](const Eigen::Vector3i& o) {
            return v[std::size_t(o[0])] == mesh.vertices[std::size_t(fin[0])] &&
                   v[std::size_t(o[1])] == mesh.vertices[std::size_t(fin[1])] &&
                   v[std::size_t(o[2])] == mesh.vertices[std::size_t(fin[2])];
        });
    EXPECT_TRUE(fin_written);
    const TwoSided d = MeasureTwoSided(mesh, result.mesh, 0.02);
    EXPECT_LE(d.max(), 0.02 + 1e-9) << d.input_to_output << " / " << d.output_to_input;
    EXPECT_LT(result.mesh.triangles.size(), mesh.triangles.size() / 2);
}

TEST(DecimateWithinTolerance, AnIndexOutOfRangeIsAnInputError) {
    TriangleMesh mesh = test::CylinderWall(kRadius, 0.0, 10.0, 2, 16);
    mesh.triangles.push_back({0, 1, 999});
    EXPECT_THROW(DecimateWithinTolerance(mesh, 0.02), InputError);
}

}  // namespace
}  // namespace pipewall
