#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

struct CommandResult {
    int exit_code = -1;
    std::string output;  // stdout and stderr together
};

CommandResult RunCli(const std::string& arguments) {
    const std::string command = std::string(PIPEWALL_CLI_PATH) + " " + arguments + " 2>&1";
    CommandResult result;
    FILE* pipe = ::popen(command.c_str(), "r");
    if (!pipe) return result;
    std::array<char, 4096> buffer;
    while (std::fgets(buffer.data(), buffer.size(), pipe)) result.output += buffer.data();
    const int status = ::pclose(pipe);
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return result;
}

class Cli : public ::testing::Test {
   protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() /
               ("pipewall_cli_test_" +
                std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }

    std::string Path(const std::string& name) const { return (dir_ / name).string(); }

    std::string WriteText(const std::string& name, const std::string& text) const {
        std::ofstream(Path(name), std::ios::binary) << text;
        return Path(name);
    }

    static std::size_t FilesIn(const fs::path& dir) {
        if (!fs::exists(dir)) return 0;
        return static_cast<std::size_t>(
            std::distance(fs::directory_iterator(dir), fs::directory_iterator{}));
    }

    // Bad input must fail with a message naming the file and leave no output behind.
    void ExpectCleanFailure(const std::string& input, const std::string& expected_text) {
        const std::string out = Path("out");
        const CommandResult r = RunCli("run " + input + " -o " + out);
        EXPECT_NE(r.exit_code, 0) << r.output;
        EXPECT_NE(r.output.find("error:"), std::string::npos) << r.output;
        EXPECT_NE(r.output.find(fs::path(input).filename().string()), std::string::npos) << r.output;
        EXPECT_NE(r.output.find(expected_text), std::string::npos) << r.output;
        EXPECT_EQ(FilesIn(out), 0u) << "partial output left in " << out;
    }

    fs::path dir_;
};

TEST_F(Cli, TruncatedPlyFailsCleanly) {
    const std::string header =
        "ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\n"
        "property float y\nproperty float z\nend_header\n";
    ExpectCleanFailure(WriteText("truncated.ply", header + std::string(100, '\0')), "truncated");
}

TEST_F(Cli, NanCoordinatesFailCleanly) {
    ExpectCleanFailure(WriteText("nan.xyz", "0 275 0\n1 nan 0\n2 0 275\n"), "non-finite");
}

TEST_F(Cli, EmptyCloudFailsCleanly) {
    const std::string ply =
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n";
    ExpectCleanFailure(WriteText("empty.ply", ply), "no points");
}

TEST_F(Cli, FaceIndexingMissingVertexFailsCleanly) {
    const std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n";
    ExpectCleanFailure(WriteText("bad.obj", obj), "vertex");
}

TEST_F(Cli, UnknownConfigKeyFailsBeforeReadingInput) {
    const std::string config = WriteText("pipeline.json", R"({"map": {"dxx": 1}})");
    const std::string obj = WriteText("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    const CommandResult r = RunCli("run " + obj + " -o " + Path("out") + " --config " + config);
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find("dxx"), std::string::npos) << r.output;
    EXPECT_EQ(FilesIn(Path("out")), 0u);
}

TEST_F(Cli, MeshThatIsNotAPipeFailsCleanly) {
    // A small triangle far from the x axis is not a pipe: no ray from the axis hits two walls.
    const std::string obj = WriteText("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    const CommandResult r = RunCli("run " + obj + " -o " + Path("out"));
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("pipe"), std::string::npos) << r.output;
    EXPECT_EQ(FilesIn(Path("out")), 0u);
}

// One line on stderr naming the file and the reason, exit 1, nothing written.
TEST_F(Cli, ScanThatIsNotAPipeIsRefusedWithItsReason) {
    PointCloud plane;
    for (int i = 0; i < 200; ++i)
        for (int j = 0; j < 200; ++j) plane.points.emplace_back(float(i), float(j), 0.0f);
    WritePointCloud(Path("plane.ply"), plane);
    ExpectCleanFailure(Path("plane.ply"), "not a pipe");
    const CommandResult r = RunCli("run " + Path("plane.ply") + " -o " + Path("out"));
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
}

TEST_F(Cli, RealKinectSceneIsRefusedWithItsReason) {
    ExpectCleanFailure(std::string(PIPEWALL_REAL_DATA_DIR) + "/mosd-cylindric/learn33.pcd",
                       "not a pipe");
}

SynthParams SmallPipe() {
    SynthParams p;
    p.length = 40.0;
    p.points = 150000;
    p.holes = 0;
    return p;
}

TEST_F(Cli, UnitsFoundAreNamedConvertedOrAskedFor) {
    SynthParams p = SmallPipe();
    p.units = LengthUnit::kMetre;
    WritePlacedPointCloud(Path("metres.ply"), PosedScan(GenerateSynthPipe(p), ScanPart::kAll));
    const CommandResult metres = RunCli("run " + Path("metres.ply") + " -o " + Path("out_m"));
    EXPECT_EQ(metres.exit_code, 0) << metres.output;
    EXPECT_NE(metres.output.find("warning: " + Path("metres.ply") + ": input.units: auto:"),
              std::string::npos) << metres.output;
    EXPECT_NE(metres.output.find("fit m (275 mm radius, 12 mm wall)"), std::string::npos)
        << metres.output;

    p.units = LengthUnit::kInch;
    WritePlacedPointCloud(Path("inches.ply"), PosedScan(GenerateSynthPipe(p), ScanPart::kAll));
    ExpectCleanFailure(Path("inches.ply"), "--set input.units=cm or --set input.units=in");
    const CommandResult told =
        RunCli("run " + Path("inches.ply") + " -o " + Path("out_in") + " --set input.units=in");
    EXPECT_EQ(told.exit_code, 0) << told.output;
    EXPECT_EQ(told.output.find("warning"), std::string::npos) << told.output;
}

TEST_F(Cli, BoreAndOutsideFilesInTheWrongOrderAreRefused) {
    const SynthPipe pipe = GenerateSynthPipe(SmallPipe());
    WritePlacedPointCloud(Path("bore.ply"), PosedScan(pipe, ScanPart::kBore));
    WritePlacedPointCloud(Path("outside.ply"), PosedScan(pipe, ScanPart::kOutside));
    const CommandResult ok =
        RunCli("run " + Path("bore.ply") + " " + Path("outside.ply") + " -o " + Path("out"));
    EXPECT_EQ(ok.exit_code, 0) << ok.output;
    const CommandResult swapped =
        RunCli("run " + Path("outside.ply") + " " + Path("bore.ply") + " -o " + Path("out2"));
    EXPECT_EQ(swapped.exit_code, 1) << swapped.output;
    EXPECT_NE(swapped.output.find("give the bore first"), std::string::npos) << swapped.output;
    EXPECT_EQ(FilesIn(Path("out2")), 0u);
}

// The README's first command end to end: the bundled scan with the bundled pipeline, measured by
// `pipewall compare` against the scan's analytic truth. Bounds are about 1.5x what this build
// measured (RMSE 0.0237 mm, p99 0.0636, max 0.185, no pixel missing outside the true holes).
TEST_F(Cli, BundledSampleMatchesItsTruth) {
    const std::string samples = PIPEWALL_SAMPLES_DIR;
    const CommandResult run = RunCli("run " + samples + "/pipe_scan.ply -o " + Path("out") +
                                     " --config " + samples + "/pipelines/sample.json");
    ASSERT_EQ(run.exit_code, 0) << run.output;
    const CommandResult compare = RunCli("compare " + samples + "/pipe_truth.exr " +
                                         Path("out/thickness.exr") + " -o " + Path("cmp"));
    ASSERT_EQ(compare.exit_code, 0) << compare.output;
    std::ifstream in(Path("cmp/comparison.json"));
    const nlohmann::json stats = nlohmann::json::parse(in).at("stats");
    EXPECT_LT(stats.at("rmse").get<double>(), 0.035) << stats;
    EXPECT_LT(stats.at("p99_abs").get<double>(), 0.095) << stats;
    EXPECT_LT(stats.at("max_abs").get<double>(), 0.28) << stats;
    EXPECT_EQ(stats.at("missing_in_b").get<int>(), 0) << stats;
    EXPECT_GT(stats.at("coverage_both").get<double>(), 0.998) << stats;
}

}  // namespace
}  // namespace pipewall
