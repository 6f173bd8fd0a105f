#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "pipewall/error.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/synth/synth_pipe.h"
#include "scratch_dir.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

class SynthOutput : public ::testing::Test {
   protected:
    void SetUp() override {
        dir_ = test::ScratchDir("pipewall_synth_test");
        fs::remove_all(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    fs::path dir_;
};

SynthParams TinyParams() {
    SynthParams p;
    p.length = 40.0;
    p.points = 20000;
    p.outer_pits = 2;
    p.inner_pits = 1;
    p.mesh_dx = 1.0;
    p.mesh_dtheta_deg = 1.0;
    p.map_dx = 1.0;
    p.map_dtheta_deg = 1.0;
    return p;
}

TEST_F(SynthOutput, WritesEveryFileAndTheyReadBack) {
    const SynthPipe pipe = GenerateSynthPipe(TinyParams());
    const fs::path out = dir_ / "nested" / "out";
    WriteSynthOutputs(pipe, out.string());
    for (const char* name : {"scan.ply", "walls.ply", "truth.exr", "truth.png", "synth.json"}) {
        EXPECT_TRUE(fs::is_regular_file(out / name)) << name;
    }
    // Nothing but the five files (no temporaries left behind).
    EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator{}), 5);

    const PointCloud scan = ReadPointCloud((out / "scan.ply").string());
    EXPECT_FALSE(scan.has_normals());  // a scanner gives points only
    ASSERT_EQ(scan.size(), pipe.scan.cloud.size());
    EXPECT_TRUE(scan.points == pipe.scan.cloud.points);

    const TriangleMesh walls = ReadMesh((out / "walls.ply").string());
    EXPECT_EQ(walls.triangles.size(), pipe.walls.triangles.size());
    EXPECT_EQ(walls.vertices.size(), pipe.walls.vertices.size());

    const ThicknessMap truth = ReadThicknessExr((out / "truth.exr").string());
    EXPECT_TRUE(truth.grid == pipe.truth.grid);
    EXPECT_TRUE(truth.thickness == pipe.truth.thickness);
    EXPECT_TRUE(truth.hole_mask == pipe.truth.hole_mask);
    EXPECT_TRUE(truth.outer_radius == pipe.truth.outer_radius);

    std::ifstream in(out / "synth.json");
    const nlohmann::json report = nlohmann::json::parse(in);
    EXPECT_EQ(report["params"]["points"], 20000);
    EXPECT_EQ(report["pits"].size(), 3u);
    EXPECT_EQ(report["holes"].size(), 3u);
    EXPECT_EQ(report["clusters"].size(), 6u);
    EXPECT_EQ(report["counts"]["total_points"], 20000);
    EXPECT_EQ(report["counts"]["wall_triangles"], pipe.walls.triangles.size());
    EXPECT_DOUBLE_EQ(report["pits"][0]["depth"].get<double>(), pipe.model.pits()[0].depth);
}

TEST_F(SynthOutput, UnusableDirectoryLeavesNothing) {
    fs::create_directories(dir_);
    std::ofstream(dir_ / "file") << "x";
    const SynthPipe pipe = GenerateSynthPipe(TinyParams());
    EXPECT_THROW(WriteSynthOutputs(pipe, (dir_ / "file" / "out").string()), IoError);
    EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 1);
}

}  // namespace
}  // namespace pipewall
