#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "pipewall/error.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

class ScaleGuard : public ::testing::Test {
   protected:
    static void SetUpTestSuite() {
        // One folder per process: CTest runs each test in its own, in parallel.
        dir_ = new fs::path(fs::temp_directory_path() /
                            ("pipewall_scale_guard_test_" + std::to_string(::getpid())));
        fs::remove_all(*dir_);
        fs::create_directories(*dir_);
        SynthParams p;
        p.length = 30.0;
        p.outer_radius = 120.0;
        p.points = 60000;
        p.holes = 0;
        const SynthPipe pipe = GenerateSynthPipe(p);
        WritePointCloud(Scan(), pipe.scan.cloud);
        WriteMesh(Walls(), pipe.walls);
    }
    static void TearDownTestSuite() {
        fs::remove_all(*dir_);
        delete dir_;
    }
    static std::string Scan() { return (*dir_ / "scan.ply").string(); }
    static std::string Walls() { return (*dir_ / "walls.ply").string(); }
    static std::string Out() { return (*dir_ / "out").string(); }

    // The ConfigError of a run with `overrides`, or "" when it succeeded.
    static std::string Refusal(const std::string& input, const std::vector<std::string>& overrides) {
        RunOptions options;
        options.inputs = {input};
        options.output_dir = Out();
        try {
            RunPipeline(LoadPipelineConfig("", overrides), options);
        } catch (const ConfigError& e) {
            return e.what();
        }
        return "";
    }

    static nlohmann::json Summary() {
        std::ifstream in(*dir_ / "out" / "summary.json");
        return nlohmann::json::parse(in);
    }

    static fs::path* dir_;
};
fs::path* ScaleGuard::dir_ = nullptr;

// Issue 13's reproductions on the bundled sample, here on a smaller synth scan: each grew until
// it was killed or threw bad_alloc, or (dtheta) silently made a one-column map.
TEST_F(ScaleGuard, SettingsTooLargeForTheMachineAreRefusedWithTheEstimate) {
    const std::string cells = Refusal(Scan(), {"reconstruction.grid_resolution=200000"});
    EXPECT_EQ(cells.rfind("reconstruction.grid_resolution: marching cubes at 0.0012 mm cells (about ",
                          0),
              0u)
        << cells;
    EXPECT_NE(cells.find("above limits.memory_gib = "), std::string::npos) << cells;
    EXPECT_NE(cells.find("; coarsen the cells or raise limits.memory_gib, got 200000"),
              std::string::npos)
        << cells;

    const std::string dx = Refusal(Scan(), {"map.dx=0.00001"});
    EXPECT_EQ(dx.rfind("map.dx: a map of ", 0), 0u) << dx;
    EXPECT_NE(dx.find("got 1e-05"), std::string::npos) << dx;
    const std::string dtheta = Refusal(Scan(), {"map.dtheta_deg=1e-7"});
    EXPECT_EQ(dtheta.rfind("map.dtheta_deg: a map of 50 x 3.6e+09 = 1.8e+11 pixels", 0), 0u)
        << dtheta;
    EXPECT_FALSE(fs::exists(Out()));
}

// The estimates are within a factor of what the run then does, and a limit below the estimate
// refuses while a raised one lets the run through.
TEST_F(ScaleGuard, EstimatesTrackTheRunAndTheLimitCanBeRaised) {
    ASSERT_EQ(Refusal(Scan(), {}), "");
    const nlohmann::json summary = Summary();
    const nlohmann::json& e = summary.at("scale_estimate");
    EXPECT_EQ(e.at("map_pixels").get<double>(),
              summary["grid"]["n_x"].get<double>() * summary["grid"]["n_theta"].get<double>());
    double vertices = 0.0, corners = 0.0, cell = 0.0;
    for (const auto& stage : summary.at("stages")) {
        if (stage.at("stage") != "reconstruction") continue;
        for (const char* wall : {"inner_wall", "outer_wall"}) {
            vertices += stage[wall]["marching_cubes"]["vertices"].get<double>();
            corners += stage[wall]["marching_cubes"]["evaluated_corners"].get<double>();
            cell = stage[wall]["marching_cubes"]["cell_size"].get<double>();
        }
    }
    ASSERT_GT(vertices, 0.0);
    EXPECT_GT(e.at("vertices").get<double>(), 0.8 * vertices);
    EXPECT_LT(e.at("vertices").get<double>(), 1.5 * vertices);
    EXPECT_GT(e.at("marching_cubes_corners").get<double>(), 0.8 * corners);
    EXPECT_LT(e.at("marching_cubes_corners").get<double>(), 2.0 * corners);
    EXPECT_NEAR(e.at("cell_size").get<double>(), cell, 0.2 * cell);
    const double peak_gib = e.at("peak_gib").get<double>();
    EXPECT_GT(peak_gib, 0.0);

    const std::string refused =
        Refusal(Scan(), {"limits.memory_gib=" + std::to_string(peak_gib / 2)});
    EXPECT_EQ(refused.rfind("reconstruction.cell_size_spacing: marching cubes at ", 0), 0u)
        << refused;
    EXPECT_EQ(refused.find("machine"), std::string::npos) << "an explicit limit: " << refused;
    EXPECT_EQ(Refusal(Scan(), {"limits.memory_gib=" + std::to_string(peak_gib * 2)}), "");

    // Meshes: the map is the only thing to size.
    EXPECT_EQ(Refusal(Walls(), {"map.dx=0.5"}), "");
    const double mesh_gib = Summary().at("scale_estimate").at("peak_gib").get<double>();
    const std::string map = Refusal(Walls(), {"map.dx=0.5", "limits.memory_gib=" + std::to_string(mesh_gib / 2)});
    EXPECT_EQ(map.rfind("map.dx: a map of ", 0), 0u) << map;
    EXPECT_THROW(LoadPipelineConfig("", {"limits.memory_gib=0"}), ConfigError);
}

// The triangles `count` of a refusal "output.mesh_tolerance: decimating about <count> wall ...".
double DecimatedTriangles(const std::string& refusal) {
    const std::string prefix = "output.mesh_tolerance: decimating about ";
    if (refusal.rfind(prefix, 0) != 0) return 0.0;
    return std::stod(refusal.substr(prefix.size()));
}

// A limit just above what a run needs without output.mesh_tolerance lets it through; with the
// tolerance the decimation's memory is counted and the run is refused, naming the key, with the
// triangles it would decimate (estimated from the scan, counted from the meshes).
TEST_F(ScaleGuard, ADecimationTooLargeForTheLimitIsRefusedNamingMeshTolerance) {
    ASSERT_EQ(Refusal(Scan(), {}), "");
    const nlohmann::json summary = Summary();
    const double scan_gib = summary.at("scale_estimate").at("peak_gib").get<double>();
    EXPECT_EQ(summary.at("scale_estimate").at("decimated_triangles").get<double>(), 0.0);
    const double triangles = summary["wall_meshes"]["inner_wall"]["triangles"].get<double>() +
                             summary["wall_meshes"]["outer_wall"]["triangles"].get<double>();
    const std::string limit = "limits.memory_gib=" + std::to_string(1.05 * scan_gib);
    ASSERT_EQ(Refusal(Scan(), {limit}), "");
    const std::string refused = Refusal(Scan(), {"output.mesh_tolerance=0.02", limit});
    EXPECT_NE(refused.find(" wall triangles would need about "), std::string::npos) << refused;
    EXPECT_NE(refused.find("; write the meshes in full (0) or raise limits.memory_gib, got 0.02"),
              std::string::npos)
        << refused;
    EXPECT_GT(DecimatedTriangles(refused), 0.8 * triangles) << refused;
    EXPECT_LT(DecimatedTriangles(refused), 1.5 * triangles) << refused;
    // Written in full, nothing is decimated, whatever the tolerance.
    EXPECT_EQ(Refusal(Scan(), {"output.mesh_tolerance=0.02", "output.meshes=false", limit}), "");

    ASSERT_EQ(Refusal(Walls(), {"map.dx=0.5"}), "");
    const double mesh_gib = Summary().at("scale_estimate").at("peak_gib").get<double>();
    const std::string mesh_limit = "limits.memory_gib=" + std::to_string(1.05 * mesh_gib);
    const std::string mesh_refused =
        Refusal(Walls(), {"map.dx=0.5", "output.mesh_tolerance=0.05", mesh_limit});
    const double mesh_triangles = double(ReadMesh(Walls()).triangles.size());
    EXPECT_NEAR(DecimatedTriangles(mesh_refused), mesh_triangles, 0.005 * mesh_triangles)
        << mesh_refused;  // three digits
    EXPECT_NE(mesh_refused.find("got 0.05"), std::string::npos) << mesh_refused;
    EXPECT_EQ(Refusal(Walls(), {"map.dx=0.5", mesh_limit}), "");
}

}  // namespace
}  // namespace pipewall
