#include "pipewall/pipeline/pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/compare.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/synth/synth_pipe.h"
#include "model_errors.h"
#include "scratch_dir.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

class PipelineRun : public ::testing::Test {
   protected:
    void SetUp() override {
        dir_ = test::ScratchDir("pipewall_pipeline_test");
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }

    // The run's map grid is the truth's, so pixels compare one to one.
    static PipelineConfig ConfigOnGrid(const SynthParams& p, bool fill_holes) {
        return LoadPipelineConfig(
            "", {"map.x_min=0", "map.x_max=" + std::to_string(p.length),
                 "map.dx=" + std::to_string(p.map_dx),
                 "map.dtheta_deg=" + std::to_string(p.map_dtheta_deg),
                 "hole_filling.enabled=" + std::string(fill_holes ? "true" : "false")});
    }

    // Writes the pipe's two wall meshes and returns a run of them into `output_dir`.
    RunOptions TwoMeshRun(const SynthPipe& pipe, const fs::path& output_dir) const {
        const std::string inner = (dir_ / "inner.ply").string();
        const std::string outer = (dir_ / "outer.ply").string();
        WriteMesh(inner, pipe.inner_wall);
        WriteMesh(outer, pipe.outer_wall);
        RunOptions options;
        options.inputs = {inner, outer};
        options.output_dir = output_dir.string();
        return options;
    }

    fs::path dir_;
};

TEST_F(PipelineRun, ExactMeshReproducesAnalyticThicknessWithinTessellationError) {
    SynthParams p;
    p.length = 60.0;
    p.points = 20000;  // the scan is not used here
    p.outer_pits = 3;
    p.inner_pits = 2;
    p.ovality = 0.004;
    p.holes = 2;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const std::string mesh_path = (dir_ / "walls.ply").string();
    WriteMesh(mesh_path, pipe.walls);

    RunOptions options;
    options.inputs = {mesh_path};
    options.output_dir = (dir_ / "out").string();
    const RunReport report = RunPipeline(ConfigOnGrid(p, false), options);
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    ASSERT_EQ(map.grid, pipe.truth.grid);

    const test::ModelErrors e = test::AgainstModel(map, pipe.model);
    // Chord sag r·Δθ²/8 = 1.2e-4 mm on the plain wall; the steepest pits' facets (0.5 mm axial
    // step) allow about 0.05 mm (the synth tests bound it per pit).
    EXPECT_LT(e.rmse, 0.002);
    EXPECT_LT(e.p99, 0.005);
    EXPECT_LT(e.max, 0.06);
    EXPECT_EQ(e.missing_outside_holes, 0u);
    EXPECT_GT(e.compared, map.grid.size() * 9 / 10);
    for (const auto& path : {report.png_path, report.summary_path}) EXPECT_TRUE(fs::exists(path));
}

TEST_F(PipelineRun, SummaryCountsEachWallMeshsHolesAsBoundaryLoops) {
    SynthParams p;
    p.length = 60.0;
    p.points = 20000;
    p.holes = 3;  // outer, inner, outer
    const SynthPipe pipe = GenerateSynthPipe(p);
    const RunOptions options = TwoMeshRun(pipe, dir_ / "out");
    const RunReport report = RunPipeline(ConfigOnGrid(p, false), options);
    std::ifstream in(report.summary_path);
    const nlohmann::json meshes = nlohmann::json::parse(in)["wall_meshes"];
    // Two open ends per wall, plus the wall's own holes.
    EXPECT_EQ(meshes["inner_wall"]["boundary_loops"], 2 + 1);
    EXPECT_EQ(meshes["outer_wall"]["boundary_loops"], 2 + 2);
    for (const char* wall : {"inner_wall", "outer_wall"}) {
        EXPECT_EQ(meshes[wall]["components"], 1) << wall;
        EXPECT_EQ(meshes[wall]["non_manifold_triangles"], 0) << wall;
        EXPECT_EQ(meshes[wall]["non_manifold_edges"], 0) << wall;
    }
    EXPECT_EQ(meshes["inner_wall"]["triangles"], pipe.inner_wall.triangles.size());
}

// output.mesh_tolerance decimates only what is written: the map is measured on the full meshes.
TEST_F(PipelineRun, MeshToleranceWritesSmallerMeshesAndLeavesTheMapAlone) {
    SynthParams p;
    p.length = 60.0;
    p.points = 20000;
    p.holes = 1;
    p.mesh_dx = 2.0;  // a coarse exact wall keeps the decimation quick
    p.mesh_dtheta_deg = 1.0;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const RunReport full = RunPipeline(ConfigOnGrid(p, false), TwoMeshRun(pipe, dir_ / "full"));
    PipelineConfig config = ConfigOnGrid(p, false);
    config.output.mesh_tolerance =
        LoadPipelineConfig("", {"output.mesh_tolerance=0.02"}).output.mesh_tolerance;
    ASSERT_EQ(config.output.mesh_tolerance, 0.02);
    const RunReport decimated = RunPipeline(config, TwoMeshRun(pipe, dir_ / "decimated"));

    std::ifstream in(decimated.summary_path);
    const nlohmann::json meshes = nlohmann::json::parse(in)["wall_meshes"];
    ASSERT_EQ(full.mesh_paths.size(), 2u);
    ASSERT_EQ(decimated.mesh_paths.size(), 2u);
    const char* walls[] = {"inner_wall", "outer_wall"};
    for (std::size_t w = 0; w < 2; ++w) {
        const TriangleMesh whole = ReadMesh(full.mesh_paths[w]);
        const TriangleMesh written = ReadMesh(decimated.mesh_paths[w]);
        const nlohmann::json& decimation = meshes[walls[w]]["decimation"];
        EXPECT_LT(written.triangles.size(), whole.triangles.size() / 2) << walls[w];
        EXPECT_EQ(decimation["tolerance"], 0.02);
        EXPECT_EQ(decimation["triangles_in"], whole.triangles.size());
        EXPECT_EQ(decimation["triangles_out"], written.triangles.size());
        EXPECT_EQ(meshes[walls[w]]["triangles"], whole.triangles.size()) << "topology of the full mesh";
    }
    // Two runs of the same meshes already differ by a float step of 12 mm (3e-5 mm) in a pixel
    // or two, so the maps are compared by a tolerance far below any decimation's effect.
    const ThicknessMap a = ReadThicknessExr(full.map_path), b = ReadThicknessExr(decimated.map_path);
    ASSERT_EQ(a.grid, b.grid);
    ASSERT_EQ(a.thickness.size(), b.thickness.size());
    for (std::size_t k = 0; k < a.thickness.size(); ++k) {
        ASSERT_EQ(std::isnan(a.thickness[k]), std::isnan(b.thickness[k])) << "pixel " << k;
        if (!std::isnan(a.thickness[k])) {
            ASSERT_NEAR(a.thickness[k], b.thickness[k], 1e-4) << "pixel " << k;
        }
    }
}

TEST_F(PipelineRun, HoleFillingFillsOnlySmallHolesAndMarksThem) {
    SynthParams p;
    p.length = 60.0;
    p.points = 20000;
    p.holes = 2;
    p.hole_radius_min = 2.0;
    p.hole_radius_max = 14.0;  // hole 0 under 10 mm across, hole 1 above
    const SynthPipe pipe = GenerateSynthPipe(p);
    const std::string mesh_path = (dir_ / "walls.ply").string();
    WriteMesh(mesh_path, pipe.walls);
    RunOptions options;
    options.inputs = {mesh_path};
    options.output_dir = (dir_ / "out").string();
    const RunReport report = RunPipeline(ConfigOnGrid(p, true), options);
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    ASSERT_EQ(map.filled.size(), map.grid.size());

    const SynthHole& small = pipe.model.holes()[0];
    const SynthHole& large = pipe.model.holes()[1];
    ASSERT_LT(2 * small.radius, 10.0);
    ASSERT_GT(2 * large.radius, 10.0);
    std::size_t small_filled = 0, large_nan = 0, large_pixels = 0;
    for (int i = 0; i < map.grid.n_x; ++i) {
        for (int j = 0; j < map.grid.n_theta; ++j) {
            const double x = map.grid.X(i), theta = map.grid.Theta(j);
            const std::size_t k = map.grid.Index(i, j);
            if (pipe.model.InHole(x, theta, small.wall)) {
                small_filled += map.filled[k];
                EXPECT_TRUE(std::isfinite(map.thickness[k]));
                if (map.filled[k]) {
                    EXPECT_NEAR(map.thickness[k], pipe.model.Thickness(x, theta), 0.5);
                }
            }
            if (pipe.model.InHole(x, theta, large.wall)) {
                ++large_pixels;
                large_nan += !std::isfinite(map.thickness[k]);
            }
        }
    }
    EXPECT_GT(small_filled, 0u);
    // The exact mesh keeps a rim under one mesh cell inside the hole; the rest stays no data.
    EXPECT_GT(large_nan, large_pixels * 8 / 10);
    EXPECT_GT(report.after_filling.coverage, report.before_filling.coverage);
}

TEST_F(PipelineRun, RawScanReconstructsBothWallsAccurately) {
    SynthParams p;
    p.length = 40.0;
    p.outer_radius = 120.0;
    p.points = 250000;
    p.outer_pits = 2;
    p.inner_pits = 1;
    p.pit_width_min = 10.0;
    p.holes = 1;
    p.hole_radius_min = 6.0;
    p.hole_radius_max = 7.0;
    p.end_outlier_clusters = 3;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const std::string scan_path = (dir_ / "scan.ply").string();
    WritePointCloud(scan_path, pipe.scan.cloud);

    RunOptions options;
    options.inputs = {scan_path};
    options.output_dir = (dir_ / "out").string();
    const RunReport report = RunPipeline(ConfigOnGrid(p, false), options);
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    const test::ModelErrors e = test::AgainstModel(map, pipe.model);
    // Noise σ = 0.05 mm averaged by the voxel grid and the RIMLS kernel. Bounds about 1.5 × what
    // is measured (RMSE 0.0170, p99 0.047, max 0.086 mm; 289 pixels in the hole, none missing
    // beside it): the 160-240 pixels the hole rim once lost would fail here.
    EXPECT_LT(e.rmse, 0.026);
    EXPECT_LT(e.p99, 0.07);
    EXPECT_LT(e.max, 0.13) << "an outlier cluster or the hole rim bent a wall";
    EXPECT_EQ(e.missing_outside_holes, 0u);
    EXPECT_LT(map.grid.size() - e.compared, 434u) << "pixels in the hole, none measured";
    for (const auto& name : {"inner_wall.ply", "outer_wall.ply"}) {
        EXPECT_TRUE(fs::exists(dir_ / "out" / name)) << name;
    }
    // Nothing was upsampled: the run did not ask for the points.
    EXPECT_FALSE(fs::exists(dir_ / "out" / "upsampled_points.ply"));
    std::ifstream summary_file(report.summary_path);
    const std::string summary((std::istreambuf_iterator<char>(summary_file)),
                              std::istreambuf_iterator<char>());
    EXPECT_NE(summary.find("\"upsampling\": null"), std::string::npos);
}

TEST_F(PipelineRun, UpsampledPointsLieOnTheTruthWallsAtTheAskedDensity) {
    SynthParams p;
    p.length = 40.0;
    p.outer_radius = 120.0;
    p.points = 250000;
    p.holes = 1;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const std::string scan_path = (dir_ / "scan.ply").string();
    WritePointCloud(scan_path, pipe.scan.cloud);
    RunOptions options;
    options.inputs = {scan_path};
    options.output_dir = (dir_ / "out").string();
    PipelineConfig config = ConfigOnGrid(p, false);
    config.output.upsampled_points = true;
    const RunReport report = RunPipeline(config, options);

    const PointCloud up = ReadPointCloud((dir_ / "out" / "upsampled_points.ply").string());
    ASSERT_TRUE(up.has_normals());
    const PointTruthStats truth = ComparePointsToTruth(pipe.truth, up);
    // Measured: radial RMSE 0.0157 mm, max 0.090 mm; 4.99 points per filtered wall point.
    EXPECT_LT(truth.rmse, 0.024);
    EXPECT_LT(truth.max_abs, 0.14);
    // The truth's last row is half a map step short of the pipe's end.
    EXPECT_GT(truth.points, up.size() * 98 / 100);
    std::ifstream summary_file(report.summary_path);
    const auto summary = nlohmann::json::parse(summary_file);
    nlohmann::json upsampling;
    for (const auto& stage : summary["stages"])
        if (stage["stage"] == "reconstruction") upsampling = stage["upsampling"];
    ASSERT_TRUE(upsampling.is_object());
    EXPECT_EQ(upsampling["points_out"].get<std::size_t>(), up.size());
    EXPECT_GT(upsampling["factor"].get<double>(), 4.5);
    EXPECT_LT(upsampling["factor"].get<double>(), 5.3);
    EXPECT_NEAR(upsampling["factor"].get<double>(),
                double(up.size()) / upsampling["points_in"].get<double>(), 1e-9);
}

TEST_F(PipelineRun, BothModesWriteOctreeMapAndItsErrorAgainstTheMesh) {
    SynthParams p;
    p.length = 30.0;
    p.points = 20000;
    p.holes = 0;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const std::string mesh_path = (dir_ / "walls.ply").string();
    WriteMesh(mesh_path, pipe.walls);
    RunOptions options;
    options.inputs = {mesh_path};
    options.output_dir = (dir_ / "out").string();
    PipelineConfig config = ConfigOnGrid(p, false);
    config.measurement.mode = MeasureMode::kBoth;
    config.measurement.voxel_resolution = 1.0;
    const RunReport report = RunPipeline(config, options);

    const ThicknessMap embree = ReadThicknessExr(report.map_path);
    const ThicknessMap octree = ReadThicknessExr((dir_ / "out" / "thickness_octree.exr").string());
    const ThicknessMap difference =
        ReadThicknessExr((dir_ / "out" / "octree_minus_embree.exr").string());
    EXPECT_EQ(embree.metadata.at("mode"), "embree");
    EXPECT_EQ(octree.metadata.at("mode"), "octree");
    const test::ModelErrors mesh_error = test::AgainstModel(embree, pipe.model);
    const test::ModelErrors octree_error = test::AgainstModel(octree, pipe.model);
    EXPECT_LT(mesh_error.rmse, 0.002);
    // Voxel centres quantise each wall to v: the octree is off by a fraction of v, far more than
    // the mesh.
    EXPECT_GT(octree_error.rmse, 10 * mesh_error.rmse);
    EXPECT_LT(octree_error.rmse, config.measurement.voxel_resolution);
    std::size_t checked = 0;
    for (std::size_t k = 0; k < difference.thickness.size(); ++k) {
        if (!std::isfinite(difference.thickness[k])) continue;
        EXPECT_NEAR(difference.thickness[k], octree.thickness[k] - embree.thickness[k], 1e-5);
        ++checked;
    }
    EXPECT_GT(checked, difference.thickness.size() / 2);

    // The sub-voxel estimate on the same voxels, from the upsampled cloud's normals.
    config.measurement.octree_hit = OctreeHit::kSurface;
    options.output_dir = (dir_ / "out_surface").string();
    RunPipeline(config, options);
    const test::ModelErrors surface_error = test::AgainstModel(
        ReadThicknessExr((dir_ / "out_surface" / "thickness_octree.exr").string()), pipe.model);
    // Measured 0.00097 mm, against 0.50 from the voxel centres and 0.0004 from the mesh.
    EXPECT_LT(surface_error.rmse, 0.0015);
    config.measurement.octree_hit = OctreeHit::kVoxelCentre;

    config.measurement.octree_cloud = OctreeCloud::kFiltered;  // needs a scan, not a mesh
    options.output_dir = (dir_ / "out2").string();
    EXPECT_THROW(RunPipeline(config, options), ConfigError);
}

TEST_F(PipelineRun, FailedRunLeavesNoOutput) {
    const std::string bad = (dir_ / "flat.obj").string();
    std::ofstream(bad) << "v 0 300 0\nv 10 300 0\nv 0 300 10\nf 1 2 3\n";
    RunOptions options;
    options.inputs = {bad};
    options.output_dir = (dir_ / "out").string();
    EXPECT_THROW(RunPipeline(LoadPipelineConfig("", {}), options), InputError);
    EXPECT_TRUE(!fs::exists(dir_ / "out") || fs::is_empty(dir_ / "out"));
}

std::string Contents(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Issue 13: the outputs were renamed one by one, so a rename failing after the first left a mix
// of this run's files and the earlier run's. Here the failure comes after the folder exists and
// an earlier run's outputs are in it: outer_wall.ply is in the way as a directory.
TEST_F(PipelineRun, FailedCommitLeavesTheEarlierRunsOutputsUntouched) {
    SynthParams p;
    p.length = 20.0;
    p.points = 20000;  // the scan is not used here
    p.holes = 0;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const fs::path out = dir_ / "out";
    fs::create_directories(out / "outer_wall.ply");
    for (const char* name : {"thickness.exr", "thickness.png", "summary.json", "inner_wall.ply"}) {
        std::ofstream(out / name) << "earlier run's " << name;
    }
    // Two-mesh input, so that the run writes inner_wall.ply and outer_wall.ply.
    const RunOptions options = TwoMeshRun(pipe, out);
    try {
        RunPipeline(ConfigOnGrid(p, false), options);
        ADD_FAILURE() << "the run succeeded";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("outer_wall.ply: cannot replace it with an output, it "
                                             "is not a file, got a directory"),
                  std::string::npos)
            << e.what();
    }
    for (const char* name : {"thickness.exr", "thickness.png", "summary.json", "inner_wall.ply"}) {
        EXPECT_EQ(Contents(out / name), std::string("earlier run's ") + name) << name;
    }
    std::size_t entries = 0;
    for (const auto& entry : fs::directory_iterator(out)) {
        ++entries;
        EXPECT_EQ(entry.path().filename().string().rfind(".", 0), std::string::npos)
            << "temporary left: " << entry.path();
    }
    EXPECT_EQ(entries, 5u);

    // With the obstacle gone the run replaces every file, and the earlier run's outputs it does
    // not write (walls.ply of a one-mesh run) go.
    fs::remove_all(out / "outer_wall.ply");
    std::ofstream(out / "walls.ply") << "earlier run's walls.ply";
    std::ofstream(out / "notes.txt") << "not pipewall's";
    RunPipeline(ConfigOnGrid(p, false), options);
    EXPECT_FALSE(fs::exists(out / "walls.ply"));
    EXPECT_EQ(Contents(out / "notes.txt"), "not pipewall's");
    EXPECT_NE(Contents(out / "summary.json").rfind("{", 0), std::string::npos);
    EXPECT_NO_THROW(ReadThicknessExr((out / "thickness.exr").string()));
    EXPECT_NO_THROW(ReadMesh((out / "outer_wall.ply").string()));
}

}  // namespace
}  // namespace pipewall
