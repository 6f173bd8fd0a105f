#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <sys/wait.h>
#include <thread>

#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/synth/synth_pipe.h"
#include "scratch_dir.h"
#include "stream/kinect_recording.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

struct CommandResult {
    int exit_code = -1;
    std::string output;  // stdout and stderr together
};

// `environment`: assignments to run it with, e.g. "FAKENECT_PATH=/tmp/x".
CommandResult RunCli(const std::string& arguments, const std::string& environment = "") {
    const std::string command =
        environment + " " + std::string(PIPEWALL_CLI_PATH) + " " + arguments + " 2>&1";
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
        dir_ = test::ScratchDir("pipewall_cli_test");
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

// Issue 13's reproductions on the bundled sample: each ended in "unexpected failure" (exit 2),
// grew until it was killed, or (dtheta) exited 0 with a one-column map. Now: one error line
// naming the key, exit 1, no output.
TEST_F(Cli, OverridesTheSampleCannotAffordFailWithTheKeyAndNoOutput) {
    const std::string sample = std::string(PIPEWALL_SAMPLES_DIR) + "/pipe_scan.ply";
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"filters.voxelgrid=1", "config: --set filters.voxelgrid: name a key of the stage"},
        {"reconstruction.grid_resolution=200000", "reconstruction.grid_resolution: marching cubes"},
        {"map.dx=0.00001", "map.dx: a map of "},
        {"map.dtheta_deg=1e-7", "map.dtheta_deg: a map of "},
        {"filters.voxelgrid.leaf_size=true",
         "config: filters[0] (filters.voxelgrid).leaf_size: must be a number, got true"},
    };
    for (const auto& [override_text, expected] : cases) {
        const CommandResult r = RunCli("run " + sample + " -o " + Path("out") + " --set " + override_text);
        EXPECT_EQ(r.exit_code, 1) << override_text << ": " << r.output;
        EXPECT_EQ(r.output.rfind("error: " + expected, 0), 0u) << r.output;
        EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
        EXPECT_EQ(FilesIn(Path("out")), 0u) << override_text;
    }
}

// The README's configuration table states each default as the JSON value that
// `pipewall config --defaults` prints; `null` is "derived from the data".
TEST_F(Cli, ReadmeConfigurationTableMatchesTheDefaults) {
    const CommandResult defaults_run = RunCli("config --defaults");
    ASSERT_EQ(defaults_run.exit_code, 0) << defaults_run.output;
    const nlohmann::json defaults = nlohmann::json::parse(defaults_run.output);
    // Every stage type's own defaults, for the filters.<type>.<key> rows.
    const std::string stages = WriteText(
        "stages.json",
        R"({"filters": [{"type": "filters.crop"}, {"type": "filters.passthrough"},
            {"type": "filters.voxelgrid"}, {"type": "filters.ror"}, {"type": "filters.sor"}]})");
    const CommandResult stages_run = RunCli("config --config " + stages);
    ASSERT_EQ(stages_run.exit_code, 0) << stages_run.output;
    const nlohmann::json stage_list = nlohmann::json::parse(stages_run.output)["filters"];

    std::ifstream in(PIPEWALL_README_PATH);
    const std::string readme((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t section = readme.find("\n## Configuration\n");
    ASSERT_NE(section, std::string::npos);
    const std::size_t section_end = readme.find("\n## ", section + 1);
    std::istringstream table(readme.substr(section, section_end - section));
    std::set<std::string> sections_named;
    std::size_t rows = 0;
    for (std::string line; std::getline(table, line);) {
        if (line.rfind("| `", 0) != 0) continue;
        // Cells split at '|' not escaped as '\|'.
        std::vector<std::string> cells(1);
        for (std::size_t i = 1; i < line.size(); ++i) {
            if (line[i] == '|' && line[i - 1] != '\\') {
                cells.emplace_back();
            } else {
                cells.back() += line[i];
            }
        }
        ASSERT_GE(cells.size(), 3u) << line;
        const auto trim = [](std::string text) {
            text.erase(0, text.find_first_not_of(' '));
            text.erase(text.find_last_not_of(' ') + 1);
            return text;
        };
        std::vector<std::string> keys;
        for (std::size_t at = cells[0].find('`'); at != std::string::npos;) {
            const std::size_t close = cells[0].find('`', at + 1);
            std::string key = cells[0].substr(at + 1, close - at - 1);
            if (key.front() == '.') key = keys.back().substr(0, keys.back().rfind('.')) + key;
            keys.push_back(key);
            at = cells[0].find('`', close + 1);
        }
        const std::string default_cell = trim(cells[1]);
        ++rows;
        const auto resolve = [&](const std::string& key) -> nlohmann::json {
            std::vector<std::string> parts;
            std::istringstream dotted(key);
            for (std::string part; std::getline(dotted, part, '.');) parts.push_back(part);
            if (key == "filters") {
                nlohmann::json types = nlohmann::json::array();
                for (const auto& stage : defaults["filters"]) types.push_back(stage["type"]);
                return types;
            }
            const nlohmann::json* node = &defaults;
            std::size_t first = 0;
            if (parts[0] == "filters") {
                node = nullptr;
                for (const auto& stage : stage_list) {
                    if (stage["type"] == "filters." + parts[1]) node = &stage;
                }
                first = 2;
            }
            for (std::size_t i = first; node && i < parts.size(); ++i) {
                if (parts[i] == "*") break;
                node = node->is_object() && node->contains(parts[i]) ? &(*node)[parts[i]] : nullptr;
            }
            return node ? *node : nlohmann::json("<missing>");
        };
        for (const auto& key : keys) {
            sections_named.insert(key.substr(0, key.find('.')));
            EXPECT_NE(resolve(key), nlohmann::json("<missing>")) << "README names an unknown key " << key;
        }
        if (default_cell.rfind("see ", 0) == 0) {
            for (const auto& key : keys) {
                EXPECT_EQ(key.substr(key.size() - 2), ".*") << "only wildcard rows may say 'see': " << line;
            }
            continue;
        }
        std::vector<std::string> values;
        for (std::size_t at = 0;;) {
            const std::size_t slash = default_cell.find(" / ", at);
            values.push_back(default_cell.substr(at, slash - at));
            if (slash == std::string::npos) break;
            at = slash + 3;
        }
        ASSERT_EQ(values.size(), keys.size()) << line;
        for (std::size_t k = 0; k < keys.size(); ++k) {
            const nlohmann::json stated = nlohmann::json::parse(values[k], nullptr, false);
            ASSERT_FALSE(stated.is_discarded()) << "not a JSON value: " << values[k] << " in " << line;
            EXPECT_EQ(stated, resolve(keys[k])) << keys[k] << " in the README: " << line;
        }
    }
    EXPECT_GT(rows, 15u);
    for (const auto& [name, value] : defaults.items()) {
        EXPECT_TRUE(sections_named.count(name)) << "the README's table has no row for section " << name;
    }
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
    const CommandResult run =
        RunCli("run " + samples + "/pipe_scan.ply -o " + Path("out") + " --config " + samples +
               "/pipelines/sample.json --set output.upsampled_points=true");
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
    // The run's σ against the truth: measured 99.84 % within 3σ, median σ 1.03 × RMSE.
    EXPECT_EQ(stats.at("sigma_pixels").get<std::size_t>(), 172467u) << stats;
    EXPECT_GT(stats.at("within_3_sigma").get<double>(), 0.99) << stats;
    EXPECT_LT(stats.at("median_sigma").get<double>(), 2.0 * stats.at("rmse").get<double>());

    const ThicknessMap map = ReadThicknessExr(Path("out/thickness.exr"));
    ASSERT_EQ(map.normal_thickness.size(), map.grid.size());
    ASSERT_EQ(map.provenance.size(), map.grid.size());
    for (std::size_t k = 0; k < map.grid.size(); ++k) {
        if (!std::isfinite(map.normal_thickness[k])) continue;
        ASSERT_LE(map.normal_thickness[k], map.thickness[k] + 1e-4f) << "pixel " << k;
    }

    // The deepest pit of the sample (pipe_synth.json: outer, 3.858 mm at x 9.18, θ 249.48°).
    std::ifstream synth_file(samples + "/pipe_synth.json");
    const nlohmann::json synth = nlohmann::json::parse(synth_file);
    nlohmann::json deepest;
    for (const auto& pit : synth.at("pits"))
        if (deepest.is_null() || pit.at("depth") > deepest.at("depth")) deepest = pit;
    std::ifstream pits_file(Path("out/pits.json"));
    const nlohmann::json pits = nlohmann::json::parse(pits_file).at("pits");
    ASSERT_FALSE(pits.empty());
    // Measured 3.900 mm at x 9.25 (a pixel centre), θ 249.5°.
    EXPECT_NEAR(pits[0].at("max_depth_mm").get<double>(), deepest.at("depth").get<double>(), 0.08);
    EXPECT_NEAR(pits[0].at("x_mm").get<double>(), deepest.at("x").get<double>(), 0.5);
    EXPECT_NEAR(pits[0].at("theta_deg").get<double>(), deepest.at("theta_deg").get<double>(), 0.5);
    EXPECT_EQ(pits[0].at("side"), "outer");
    for (const char* name : {"pits.csv", "river_bottom.csv", "block_maxima.csv", "sigma.png",
                             "normal_thickness.png", "radial_minus_normal.png"}) {
        EXPECT_TRUE(fs::exists(Path("out") + "/" + name)) << name;
    }

    // The upsampled cloud of the same run on the truth's walls (measured: radial RMSE 0.0202 mm,
    // max 0.164; 1.4 % of the points past the truth's last row, half a map step short of the end).
    const CommandResult points = RunCli("compare " + samples + "/pipe_truth.exr " +
                                        Path("out/upsampled_points.ply") + " -o " + Path("cmp_up"));
    ASSERT_EQ(points.exit_code, 0) << points.output;
    std::ifstream up_in(Path("cmp_up/comparison.json"));
    const nlohmann::json up = nlohmann::json::parse(up_in).at("stats");
    EXPECT_LT(up.at("rmse").get<double>(), 0.03) << up;
    EXPECT_LT(up.at("max_abs").get<double>(), 0.25) << up;
    EXPECT_GT(up.at("points").get<double>(),
              0.97 * ReadPointCloud(Path("out/upsampled_points.ply")).size())
        << up;
}

TEST_F(Cli, CompareFailsItsQaLimitsWithExitThree) {
    const std::string samples = PIPEWALL_SAMPLES_DIR;
    const std::string truth = samples + "/pipe_truth.exr";
    const CommandResult same =
        RunCli("compare " + truth + " " + truth + " -o " + Path("same") +
               " --max-rmse 0 --max-abs 0 --max-missing 0");
    EXPECT_EQ(same.exit_code, 0) << same.output;

    ThicknessMap off = ReadThicknessExr(truth);
    for (float& t : off.thickness) t += 0.05f;
    off.thickness[7] = std::numeric_limits<float>::quiet_NaN();
    const std::string shifted = Path("shifted.exr");
    WriteThicknessExr(shifted, off);
    const CommandResult loose = RunCli("compare " + truth + " " + shifted + " -o " + Path("loose") +
                                       " --max-rmse 0.06 --max-abs 0.06 --max-missing 1");
    EXPECT_EQ(loose.exit_code, 0) << loose.output;
    const CommandResult strict = RunCli("compare " + truth + " " + shifted + " -o " +
                                        Path("strict") + " --max-rmse 0.04 --max-missing 0");
    EXPECT_EQ(strict.exit_code, 3) << strict.output;
    EXPECT_NE(strict.output.find("QA check failed"), std::string::npos) << strict.output;
    EXPECT_NE(strict.output.find("max_rmse"), std::string::npos) << strict.output;
    EXPECT_NE(strict.output.find("max_missing 1"), std::string::npos) << strict.output;
    std::ifstream in(Path("strict/comparison.json"));
    const nlohmann::json report = nlohmann::json::parse(in);
    EXPECT_FALSE(report.at("pass").get<bool>());
    EXPECT_EQ(report.at("checks").size(), 2u);
}

nlohmann::json ReadJson(const std::string& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
}

// synth's flags, --set and a settings file are one grammar: the same keys, values and errors,
// and `config synth` resolves them as synth does.
TEST_F(Cli, SynthFlagsSetAndSettingsFilesAreOneGrammar) {
    const std::string file = WriteText(
        "small.json", R"({"length": 20, "points": 20000, "mesh_dx": 1, "mesh_dtheta_deg": 1,
                          "map_dx": 1, "map_dtheta_deg": 1, "noise": 0.1, "hole_radius_min": 1,
                          "hole_radius_max": 3})");
    const CommandResult synth =
        RunCli("synth -o " + Path("pipe") + " --config " + file +
               " --noise 0.02 --pose-axis 1,0,0 --pose-angle-deg 90 --split-walls --set seed=5");
    ASSERT_EQ(synth.exit_code, 0) << synth.output;
    const nlohmann::json params = ReadJson(Path("pipe/synth.json")).at("params");
    EXPECT_EQ(params.at("length"), 20.0);
    EXPECT_EQ(params.at("noise"), 0.02);
    EXPECT_EQ(params.at("pose_axis"), nlohmann::json({1.0, 0.0, 0.0}));
    EXPECT_EQ(params.at("split_walls"), true);
    EXPECT_EQ(params.at("seed"), 5);
    EXPECT_TRUE(fs::exists(Path("pipe/bore.ply")));

    const CommandResult resolved =
        RunCli("config synth --config " + file + " --set noise=0.02 --set 'pose_axis=[1,0,0]'" +
               " --set pose_angle_deg=90 --set split_walls=true --set seed=5");
    ASSERT_EQ(resolved.exit_code, 0) << resolved.output;
    EXPECT_EQ(nlohmann::json::parse(resolved.output), params);
    const CommandResult defaults = RunCli("config synth --defaults");
    ASSERT_EQ(defaults.exit_code, 0) << defaults.output;
    EXPECT_EQ(nlohmann::json::parse(defaults.output).at("length"), 200.0);

    for (const auto& [flags, expected] : std::vector<std::pair<std::string, std::string>>{
             {"--noise abc", "synth.noise: must be a number, got \"abc\""},
             {"--pose-axis 1,0,z", "synth.pose_axis: must be [x, y, z], got \"[1,0,z]\""},
             {"--units km", "synth.units: must be one of mm, cm, m, in, got \"km\""},
             {"--set lenght=3", "synth: unknown key \"lenght\""},
             {"--wall 300", "synth: wall must be > 0 and < outer_radius, got 300"}}) {
        const CommandResult bad = RunCli("synth -o " + Path("bad") + " " + flags);
        EXPECT_EQ(bad.exit_code, 1) << flags << ": " << bad.output;
        EXPECT_EQ(bad.output, "error: " + expected + "\n") << flags;
        EXPECT_FALSE(fs::exists(Path("bad"))) << flags;
    }
}

// `compare` with a point cloud: the scan's own points against the truth read their noise back.
TEST_F(Cli, ComparePointsReadsTheScanNoiseBack) {
    const CommandResult synth =
        RunCli("synth -o " + Path("pipe") + " --length 20 --outer-radius 120 --points 200000 " +
               "--sparse-outliers 0 --end-outlier-clusters 0 --holes 0 --noise 0.05 --seed 4");
    ASSERT_EQ(synth.exit_code, 0) << synth.output;
    const CommandResult compare = RunCli("compare " + Path("pipe/truth.exr") + " " +
                                         Path("pipe/scan.ply") + " -o " + Path("cmp"));
    ASSERT_EQ(compare.exit_code, 0) << compare.output;
    std::ifstream in(Path("cmp/comparison.json"));
    const nlohmann::json stats = nlohmann::json::parse(in).at("stats");
    EXPECT_NEAR(stats.at("rmse").get<double>(), 0.05, 0.003) << stats;
    EXPECT_NEAR(stats.at("bias").get<double>(), 0.0, 0.002) << stats;
    EXPECT_GT(stats.at("points").get<int>(), 190000) << stats;
    // A map file as B is still a map comparison; a missing file is refused.
    EXPECT_NE(RunCli("compare " + Path("pipe/truth.exr") + " " + Path("nope.ply") + " -o " +
                     Path("cmp2"))
                  .exit_code,
              0);
}

std::int64_t NowNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
}

// `sweep` takes the map's slice bounds from the config as `run` does.
TEST_F(Cli, SweepKeepsToTheConfiguredSliceBounds) {
    const CommandResult synth =
        RunCli("synth -o " + Path("pipe") + " --length 40 --outer-radius 60 --wall 8 --points 20000 " +
               "--sparse-outliers 0 --end-outlier-clusters 0 --holes 0 --seed 5");
    ASSERT_EQ(synth.exit_code, 0) << synth.output;
    const CommandResult sweep =
        RunCli("sweep " + Path("pipe/walls.ply") + " -o " + Path("sweep") +
               " --voxels 3 --set map.x_min=12 --set map.x_max=28");
    ASSERT_EQ(sweep.exit_code, 0) << sweep.output;
    const nlohmann::json result = ReadJson(Path("sweep/sweep.json"));
    EXPECT_EQ(result.at("x_min"), 12.0);
    EXPECT_EQ(result.at("x_max"), 28.0);
}

// sweep's own keys come from its flags, a --sweep-config file or --set sweep.<key>, alike.
TEST_F(Cli, SweepFlagsSweepConfigAndSetAreOneGrammar) {
    const CommandResult synth =
        RunCli("synth -o " + Path("pipe") + " --length 40 --outer-radius 60 --wall 8 --points 20000 " +
               "--sparse-outliers 0 --end-outlier-clusters 0 --holes 0 --seed 5");
    ASSERT_EQ(synth.exit_code, 0) << synth.output;
    const std::string walls = Path("pipe/walls.ply");
    const CommandResult flags =
        RunCli("sweep " + walls + " -o " + Path("flags") +
               " --voxels 3 --crop-theta-deg 0,90 --map-dx 2 --map-dtheta-deg 3");
    ASSERT_EQ(flags.exit_code, 0) << flags.output;
    const std::string file =
        WriteText("sweep.json", R"({"voxels": [3], "crop_theta_deg": [0, 90], "map_dx": 5})");
    const CommandResult config =
        RunCli("sweep " + walls + " -o " + Path("config") + " --sweep-config " + file +
               " --map-dx 2 --set sweep.map_dtheta_deg=3 --set map.x_min=1");
    ASSERT_EQ(config.exit_code, 0) << config.output;
    const nlohmann::json params = ReadJson(Path("flags/sweep.json")).at("params");
    EXPECT_EQ(ReadJson(Path("config/sweep.json")).at("params"), params);
    EXPECT_EQ(params.at("voxel_resolutions"), nlohmann::json({3.0}));
    EXPECT_EQ(params.at("nyquist_grid"), false);
    EXPECT_EQ(params.at("map_dtheta_deg"), 3.0);
    EXPECT_EQ(params.at("crop_theta_max_deg"), 90.0);
    EXPECT_EQ(ReadJson(Path("config/sweep.json")).at("x_min"), 1.0);
    // `config sweep` resolves the same file and keys.
    const CommandResult resolved =
        RunCli("config sweep --config " + file + " --set map_dx=2 --set map_dtheta_deg=3");
    ASSERT_EQ(resolved.exit_code, 0) << resolved.output;
    EXPECT_EQ(nlohmann::json::parse(resolved.output).at("map_dx"), 2.0);
    // One step of the fixed grid alone is refused before anything is read.
    const CommandResult half = RunCli("sweep " + walls + " -o " + Path("half") + " --map-dx 2");
    EXPECT_EQ(half.exit_code, 1) << half.output;
    EXPECT_NE(half.output.find("error: sweep: map_dx and map_dtheta_deg fix the grid together"),
              std::string::npos)
        << half.output;
    EXPECT_FALSE(fs::exists(Path("half")));
}

// Every command with settings: `config <command>` prints its defaults, which read back as its
// settings file give them again; a flag and the --set of its key fail alike, naming the key,
// before the command does anything; an unknown key is named as well.
TEST_F(Cli, EveryCommandsSettingsAreOneGrammar) {
    const std::string mesh = WriteText("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    struct Case {
        std::string config;   // `pipewall config` name
        std::string command;  // how it runs
        std::string flag, set, error;
        std::string unknown_set, unknown_error;
    };
    const std::string truth = std::string(PIPEWALL_SAMPLES_DIR) + "/pipe_truth.exr";
    const std::string manifest = WriteText("campaign.csv", "id,scan\np1," + mesh + "\n");
    const std::vector<Case> cases = {
        {"compare", "compare " + truth + " " + truth + " -o " + Path("out"), "--max-rmse -1",
         "--set max_rmse=-1", "compare: max_rmse must be >= 0, got -1",
         "--set max_rms=1", "compare: unknown key \"max_rms\""},
        {"batch", "batch " + manifest + " -o " + Path("out"), "--jobs 0", "--set batch.jobs=0",
         "batch: jobs must be >= 1, got 0", "--set batch.job=2",
         "batch: unknown key \"job\""},
        {"sweep", "sweep " + mesh + " -o " + Path("out"), "--crop-theta-deg 200,100",
         "--set 'sweep.crop_theta_deg=[200,100]'",
         "sweep: crop_theta_deg must be [min, max] with 0 <= min < max <= 360, got [200, 100]",
         "--set sweep.voxel=3", "sweep: unknown key \"voxel\""},
        {"filter-sweep", "filter-sweep -o " + Path("out"), "--repeats 0", "--set repeats=0",
         "filter-sweep: repeats must be >= 1, got 0", "--set repeat=1",
         "filter-sweep: unknown key \"repeat\""},
        {"stream-send", "stream send", "--codec png", "--set codec=png",
         "stream.send.codec: must be one of points-zstd, depth-zstd, depth-quantized-zstd, got "
         "\"png\"",
         "--set fsp=3", "stream.send: unknown key \"fsp\""},
        {"stream-merge", "stream merge", "--clock host", "--set clock=host",
         "stream.merge.clock: must be one of sender, merger, got \"host\"", "--set camera=2",
         "stream.merge: unknown key \"camera\""},
        {"stream-record", "stream record --out " + Path("out"), "--instants -2",
         "--set instants=-2",
         "stream.record.instants: must be an integer in [0, 18446744073709551615], got -2",
         "--set instant=2", "stream.record: unknown key \"instant\""},
        {"stream-replay", "stream replay " + Path("rec"), "--fps abc", "--set fps=abc",
         "stream.replay.fps: must be a number, got \"abc\"", "--set lead=1",
         "stream.replay: unknown key \"lead\""},
    };
    for (const Case& c : cases) {
        const CommandResult defaults = RunCli("config " + c.config + " --defaults");
        ASSERT_EQ(defaults.exit_code, 0) << c.config << ": " << defaults.output;
        const std::string file = WriteText(c.config + ".json", defaults.output);
        const CommandResult again = RunCli("config " + c.config + " --config " + file);
        ASSERT_EQ(again.exit_code, 0) << c.config << ": " << again.output;
        EXPECT_EQ(nlohmann::json::parse(again.output), nlohmann::json::parse(defaults.output))
            << c.config;
        for (const auto& [arguments, expected] :
             std::vector<std::pair<std::string, std::string>>{{c.flag, c.error},
                                                              {c.set, c.error},
                                                              {c.unknown_set, c.unknown_error}}) {
            const CommandResult bad = RunCli(c.command + " " + arguments);
            EXPECT_EQ(bad.exit_code, 1) << c.command << " " << arguments << ": " << bad.output;
            EXPECT_EQ(bad.output, "error: " + expected + "\n") << c.command << " " << arguments;
        }
        EXPECT_FALSE(fs::exists(Path("out"))) << c.command;
    }
    // `config` names the key as its command does.
    const CommandResult unknown = RunCli("config stream-send --set fsp=3");
    EXPECT_EQ(unknown.exit_code, 1);
    EXPECT_EQ(unknown.output, "error: stream.send: unknown key \"fsp\"\n");
}

// A batch's own settings file and its `--set batch.` keys are the batch's; its `--config` and
// other `--set` keys stay the pipeline config every scan runs with.
TEST_F(Cli, BatchSettingsAreApartFromThePipelineConfig) {
    const std::string mesh = WriteText("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    const std::string manifest = WriteText("campaign.csv", "id,scan\np1," + mesh + "\n");
    const std::string settings = WriteText("batch.json", R"({"jobs": 0})");
    const std::string batch = "batch " + manifest + " -o " + Path("out") + " ";
    const CommandResult own = RunCli(batch + "--batch-config " + settings);
    EXPECT_EQ(own.exit_code, 1) << own.output;
    EXPECT_EQ(own.output, "error: " + settings + ": batch: jobs must be >= 1, got 0\n");
    // The flag applies over the file.
    const CommandResult flag = RunCli(batch + "--batch-config " + settings + " --jobs 2 --set "
                                      "batch.memory_gib=-1");
    EXPECT_EQ(flag.output,
              "error: " + settings + ": batch: memory_gib must be finite and >= 0 (0 = 80 % of "
              "the available memory), got -1\n");
    // The same file as the pipeline config is the pipeline's unknown key.
    const CommandResult pipeline = RunCli(batch + "--config " + settings);
    EXPECT_EQ(pipeline.exit_code, 1) << pipeline.output;
    EXPECT_NE(pipeline.output.find("unknown key \"jobs\""), std::string::npos) << pipeline.output;
}

// The streaming commands as a user runs them: keys from `stream keygen`, a CURVE merger that
// republishes, a recorder of its instants, two senders; then the recording replayed to a second
// merger; and the cameras recorded without a merger.
// A live Kinect through the executable: a recording played by libfreenect's fakenect in the
// Kinect's place, streamed to a merger; a build without libfreenect says so.
TEST_F(Cli, StreamSendFromAKinect) {
#ifdef PIPEWALL_FAKENECT_DIR
    test::WriteKinectRecording(Path("kinect"), test::KinectRecordingDepths(8), 30.0);
    const std::string in = "ipc://" + Path("in");
    auto merger = std::async(std::launch::async, [&] {
        return RunCli("stream merge --bind " + in + " --idle-s 2 --duration-s 30 --report " +
                      Path("merge.json"));
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const CommandResult sent =
        RunCli("stream send --kinect 0 --frames 8 --connect " + in,
               "LD_LIBRARY_PATH=" PIPEWALL_FAKENECT_DIR " FAKENECT_PATH=" + Path("kinect"));
    ASSERT_EQ(sent.exit_code, 0) << sent.output;
    // A busy machine wakes fakenect late now and then, a missed period at a merger of one camera.
    EXPECT_NE(sent.output.find("acquired 8, sent 8, dropped 0,"), std::string::npos)
        << sent.output;
    const CommandResult merged = merger.get();
    ASSERT_EQ(merged.exit_code, 0) << merged.output;
    const nlohmann::json report = ReadJson(Path("merge.json"));
    EXPECT_EQ(report["instants_complete"], 8) << report.dump();
    EXPECT_EQ(report["instants_partial"], 0) << report.dump();
    // Its intrinsics take four numbers.
    const CommandResult three = RunCli("stream send --kinect 0 --kinect-intrinsics 1 2 3");
    EXPECT_EQ(three.exit_code, 1) << three.output;
#else
    const CommandResult sent = RunCli("stream send --kinect 0 --frames 8");
    EXPECT_EQ(sent.exit_code, 1);
    EXPECT_NE(sent.output.find("built without libfreenect"), std::string::npos) << sent.output;
#endif
}

TEST_F(Cli, StreamRecordAndReplayOverCurve) {
    for (const char* name : {"merger", "camera", "recorder"}) {
        ASSERT_EQ(RunCli("stream keygen " + Path(name)).exit_code, 0);
    }
    // Quoted for the shell: Z85 keys hold & < > ( ) $ and the like.
    std::string merger_key;
    std::ifstream(Path("merger.public")) >> merger_key;
    merger_key = "'" + merger_key + "'";
    const std::string in = "ipc://" + Path("in"), pub = "ipc://" + Path("pub");
    auto merger = std::async(std::launch::async, [&] {
        return RunCli("stream merge --bind " + in + " --cameras 2 --idle-s 3 --duration-s 30 --publish " + pub +
                      " --curve-secret-file " + Path("merger.secret") + " --report " +
                      Path("merge.json"));
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    auto recorder = std::async(std::launch::async, [&] {
        return RunCli("stream record --connect " + pub + " --curve-server " + merger_key +
                      " --curve-secret-file " + Path("recorder.secret") + " --out " +
                      Path("rec") + " --idle-s 2 --wait-s 30 --report " + Path("rec.json"));
    });
    // Without the publisher's key a subscriber gets nothing.
    auto plain = std::async(std::launch::async, [&] {
        return RunCli("stream record --connect " + pub + " --out " + Path("plain") +
                      " --wait-s 4");
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    // Late enough for both senders to have started (a pipewall process takes ~1 s of CPU to
    // load its libraries, and five start at once here on as few as 2 cores), rendered their
    // frames and shaken hands.
    const std::string start = std::to_string(NowNs() + 6'000'000'000);
    const auto send = [&](int camera, const std::string& to) {
        return RunCli("stream send --connect " + to + " --camera " + std::to_string(camera) +
                      " --frames 10 --start-ns " + start + " --curve-server " + merger_key +
                      " --curve-secret-file " + Path("camera.secret"));
    };
    auto camera0 = std::async(std::launch::async, send, 0, in);
    auto camera1 = std::async(std::launch::async, send, 1, in);
    for (auto* camera : {&camera0, &camera1}) {
        const CommandResult sent = camera->get();
        ASSERT_EQ(sent.exit_code, 0) << sent.output;
        EXPECT_NE(sent.output.find("sent 10, dropped 0, missed periods 0, late start periods 0"),
                  std::string::npos)
            << sent.output;
    }
    const CommandResult merged = merger.get();
    ASSERT_EQ(merged.exit_code, 0) << merged.output;
    const CommandResult recorded = recorder.get();
    ASSERT_EQ(recorded.exit_code, 0) << recorded.output;
    const CommandResult refused = plain.get();
    EXPECT_EQ(refused.exit_code, 1) << refused.output;
    EXPECT_NE(refused.output.find("nothing from " + pub), std::string::npos) << refused.output;
    EXPECT_FALSE(fs::exists(Path("plain")));
    EXPECT_FALSE(fs::exists(Path("plain.partial")));
    EXPECT_EQ(ReadJson(Path("merge.json"))["instants_complete"], 10) << merged.output;
    const nlohmann::json rec = ReadJson(Path("rec.json"));
    EXPECT_EQ(rec["instants"], 10);
    EXPECT_EQ(rec["instants_complete"], 10);
    EXPECT_EQ(rec["frames"], 20);
    EXPECT_EQ(rec["gaps"], 0);

    // Replayed to a plain merger: the same 10 complete instants, a period apart.
    const std::string in2 = "ipc://" + Path("in2");
    auto remerger = std::async(std::launch::async, [&] {
        return RunCli("stream merge --bind " + in2 + " --cameras 2 --idle-s 2 --duration-s 30 --report " +
                      Path("merge2.json"));
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const CommandResult replayed =
        RunCli("stream replay " + Path("rec") + " --connect " + in2 + " --report " +
               Path("replay.json"));
    ASSERT_EQ(replayed.exit_code, 0) << replayed.output;
    ASSERT_EQ(remerger.get().exit_code, 0);
    EXPECT_EQ(ReadJson(Path("merge2.json"))["instants_complete"], 10);
    const nlohmann::json replay = ReadJson(Path("replay.json"));
    EXPECT_EQ(replay["sent"], 20);
    EXPECT_NEAR(replay["span_s"].get<double>(), 9 / 30.0, 0.01);

    // Per camera, no merger: the recorder is where the senders connect, and only the allowed
    // camera key gets in.
    std::ofstream(Path("allowed")) << [&] {
        std::string key;
        std::ifstream(Path("camera.public")) >> key;
        return key;
    }() << "\n";
    const std::string direct = "ipc://" + Path("direct");
    auto per_camera = std::async(std::launch::async, [&] {
        return RunCli("stream record --bind " + direct + " --curve-secret-file " +
                      Path("merger.secret") + " --curve-allow " + Path("allowed") + " --out " +
                      Path("cams") + " --idle-s 2 --wait-s 30 --report " + Path("cams.json"));
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    // A PUSH socket drops what it sends before the handshake: the rig starts after it.
    ASSERT_EQ(RunCli("stream send --connect " + direct + " --camera 3 --frames 5 --start-ns " +
                     std::to_string(NowNs() + 3'000'000'000) + " --curve-server " + merger_key +
                     " --curve-secret-file " + Path("camera.secret"))
                  .exit_code,
              0);
    const CommandResult cams = per_camera.get();
    ASSERT_EQ(cams.exit_code, 0) << cams.output;
    const nlohmann::json cams_report = ReadJson(Path("cams.json"));
    EXPECT_EQ(cams_report["frames"], 5);
    EXPECT_EQ(cams_report["per_camera"], true);
    std::ifstream index(Path("cams") + "/index.csv");
    std::string line;
    std::getline(index, line);
    EXPECT_EQ(line, "instant,capture_ns,camera,file");
    int frames = 0;
    while (std::getline(index, line)) frames += line.find(",3,") != std::string::npos;
    EXPECT_EQ(frames, 5);
    // Both sources at once is a usage error.
    const CommandResult both =
        RunCli("stream record --bind " + direct + " --connect " + pub + " --out " + Path("both"));
    EXPECT_EQ(both.exit_code, 1);
    EXPECT_NE(both.output.find("excludes"), std::string::npos) << both.output;
    // So are the other side's CURVE options: a subscriber has no allow list, a recorder bound
    // for senders no publisher key.
    const CommandResult allow_without_bind =
        RunCli("stream record --connect " + pub + " --curve-allow " + Path("allowed") +
               " --out " + Path("subscriber"));
    EXPECT_EQ(allow_without_bind.exit_code, 1);
    EXPECT_NE(allow_without_bind.output.find("curve_allow is for senders, it needs bind"),
              std::string::npos)
        << allow_without_bind.output;
    const CommandResult server_key_with_bind =
        RunCli("stream record --bind " + direct + " --curve-server " + merger_key + " --out " +
               Path("bound"));
    EXPECT_EQ(server_key_with_bind.exit_code, 1);
    EXPECT_NE(server_key_with_bind.output.find("excludes"), std::string::npos)
        << server_key_with_bind.output;
    EXPECT_FALSE(fs::exists(Path("subscriber")));
    EXPECT_FALSE(fs::exists(Path("bound")));
}

}  // namespace
}  // namespace pipewall
