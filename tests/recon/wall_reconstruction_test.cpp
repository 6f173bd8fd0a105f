#include "pipewall/recon/wall_reconstruction.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/recon/marching_cubes.h"
#include "pipewall/recon/mesh_cleanup.h"
#include "pipewall/recon/normals.h"
#include "pipewall/recon/rimls.h"
#include "pipewall/recon/sheet_filter.h"
#include "support/pipe_sampler.h"

namespace pipewall {
namespace {

test::PipeSpec ShortNoisyPipe() {
    test::PipeSpec spec;
    spec.length = 30.0;
    spec.noise = 0.05;
    spec.seed = 23;
    return spec;
}

// One wall's points with lone points 1 mm off the surface (out of the material and into it),
// which the normal estimation removes as off-surface: their neighbours must then be found again.
PointCloud WallWithOffSurfacePoints(const test::PipeSpec& spec, Wall wall) {
    PointCloud cloud = test::TrueWall(test::SamplePipe(spec), wall);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> ux(3.0, spec.length - 3.0), ut(0.0, 2.0 * test::kPi);
    for (int k = 0; k < 30; ++k) {
        const double x = ux(rng), t = ut(rng);
        const double r = test::SurfaceRadius(spec, wall, x, t) + (k % 2 == 0 ? 1.0 : -1.0);
        cloud.points.push_back(Eigen::Vector3f(x, r * std::cos(t), r * std::sin(t)));
    }
    cloud.normals.clear();
    return cloud;
}

// The wall's mesh as each step's public function makes it, the field searching its own
// neighbours among the points the normal estimation kept.
TriangleMesh WallMeshStepByStep(PointCloud points, Wall wall, const ReconstructionParams& params,
                                double& mean_h) {
    RemoveOffSheetPoints(points, wall, params.sheet);
    EstimateWallNormals(points, wall, params.normals);
    const RimlsField field(points, params.rimls);
    mean_h = field.mean_h();
    MarchingCubesParams mc = params.marching_cubes;
    mc.cell_size = params.cell_size_spacing * field.mean_spacing();
    MarchingCubesResult extracted = ExtractIsoSurface(field, mc);
    CleanMesh(extracted.mesh, params.cleanup);
    return std::move(extracted.mesh);
}

double LargestVertexDistance(const TriangleMesh& a, const TriangleMesh& b) {
    double largest = 0.0;
    for (std::size_t i = 0; i < a.vertices.size(); ++i)
        largest = std::max(largest, double((a.vertices[i] - b.vertices[i]).norm()));
    return largest;
}

TEST(ReconstructGivenWalls, ReusedNeighboursGiveTheFieldOfAFreshSearch) {
    // The field reuses the normal estimation's neighbours (renumbered past the removed points,
    // searched again where one was removed); its mesh must be the one a field searching its own
    // gives.
    const test::PipeSpec spec = ShortNoisyPipe();
    const ReconstructionParams params;
    PointCloud inner = WallWithOffSurfacePoints(spec, Wall::kInner);
    PointCloud outer = WallWithOffSurfacePoints(spec, Wall::kOuter);
    double inner_h = 0.0, outer_h = 0.0;
    const TriangleMesh inner_ref = WallMeshStepByStep(inner, Wall::kInner, params, inner_h);
    const TriangleMesh outer_ref = WallMeshStepByStep(outer, Wall::kOuter, params, outer_h);
    const WallReconstruction r = ReconstructGivenWalls(inner, outer, params);
    // The sheet filter takes some of the lone points, the normal estimation the rest.
    EXPECT_GT(r.inner_report.normals.off_surface, 0u);
    EXPECT_GT(r.outer_report.normals.off_surface, 0u);
    EXPECT_EQ(r.inner_report.mean_h, inner_h);
    EXPECT_EQ(r.outer_report.mean_h, outer_h);
    ASSERT_EQ(r.inner.vertices.size(), inner_ref.vertices.size());
    ASSERT_EQ(r.outer.vertices.size(), outer_ref.vertices.size());
    EXPECT_EQ(r.inner.triangles, inner_ref.triangles);
    EXPECT_EQ(r.outer.triangles, outer_ref.triangles);
    EXPECT_EQ(LargestVertexDistance(r.inner, inner_ref), 0.0);
    EXPECT_EQ(LargestVertexDistance(r.outer, outer_ref), 0.0);
}

TEST(ReconstructGivenWalls, BothWallsReportOneProgressThatEndsDone) {
    const test::PipeSpec spec = ShortNoisyPipe();
    const test::SampledPipe pipe = test::SamplePipe(spec);
    std::mutex mutex;
    std::vector<std::pair<std::string, double>> calls;
    std::atomic<int> inside{0};
    std::atomic<bool> overlapped{false};
    ReconstructGivenWalls(test::TrueWall(pipe, Wall::kInner), test::TrueWall(pipe, Wall::kOuter),
                          ReconstructionParams{}, [&](const std::string& stage, double fraction) {
                              {
                                  const std::lock_guard<std::mutex> lock(mutex);
                                  calls.emplace_back(stage, fraction);
                              }
                              if (inside.fetch_add(1) != 0) overlapped = true;
                              inside.fetch_sub(1);
                          });
    ASSERT_FALSE(calls.empty());
    EXPECT_FALSE(overlapped);
    for (const auto& [stage, fraction] : calls) {
        EXPECT_EQ(stage, "walls");
        EXPECT_GE(fraction, 0.0);
        EXPECT_LE(fraction, 1.0);
    }
    EXPECT_DOUBLE_EQ(calls.back().second, 1.0);
}

TEST(ReconstructGivenWalls, TheInnerWallsFailureIsReportedWhenBothFail) {
    PointCloud two;
    two.points = {Eigen::Vector3f(0.0f, 263.0f, 0.0f), Eigen::Vector3f(1.0f, 263.0f, 0.0f)};
    PointCloud one;
    one.points = {Eigen::Vector3f(0.0f, 275.0f, 0.0f)};
    for (int attempt = 0; attempt < 5; ++attempt) {
        try {
            ReconstructGivenWalls(two, one, ReconstructionParams{});
            FAIL() << "walls of 2 and 1 points were reconstructed";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("got 2"), std::string::npos) << e.what();
        }
    }
}

}  // namespace
}  // namespace pipewall
