#include "pipewall/batch/batch.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <chrono>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/synth/synth_pipe.h"
#include "scratch_dir.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class Batch : public ::testing::Test {
   protected:
    void SetUp() override {
        dir_ = test::ScratchDir("pipewall_batch_test");
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    std::string Path(const std::string& name) const { return (dir_ / name).string(); }
    std::string Write(const std::string& name, const std::string& text) const {
        std::ofstream(Path(name), std::ios::binary) << text;
        return Path(name);
    }

    // Four small pipes (two with their truth), a truncated file and a plane: 4 succeed, 2 fail.
    std::string Campaign() const {
        std::string csv = "id,scan,truth,set\n";
        for (int k = 1; k <= 4; ++k) {
            SynthParams p;
            p.length = 20.0;
            p.points = 40000;
            p.holes = 0;
            p.seed = std::uint64_t(k);
            p.map_dtheta_deg = 0.5;
            const SynthPipe pipe = GenerateSynthPipe(p);
            const std::string scan = "pipe" + std::to_string(k) + ".ply";
            WritePointCloud(Path(scan), pipe.scan.cloud);
            std::string truth;
            if (k <= 2) {
                truth = "truth" + std::to_string(k) + ".exr";
                WriteThicknessExr(Path(truth), pipe.truth);
            }
            csv += "p" + std::to_string(k) + "," + scan + "," + truth + "," +
                   (k <= 2 ? "\"map.x_min=0;map.x_max=20;map.dx=0.5;map.dtheta_deg=0.5\"" : "") +
                   "\n";
        }
        Write("truncated.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1000\n"
                               "property float x\nproperty float y\nproperty float z\nend_header\n" +
                                   std::string(64, '\0'));
        PointCloud plane;
        for (int i = 0; i < 150; ++i)
            for (int j = 0; j < 150; ++j) plane.points.emplace_back(float(i), float(j), 0.0f);
        WritePointCloud(Path("plane.ply"), plane);
        csv += "broken,truncated.ply,,\nflat,plane.ply,,\n";
        return Write("campaign.csv", csv);
    }

    BatchOptions Options(const std::string& out) const {
        BatchOptions o;
        o.output_dir = Path(out);
        o.executable = PIPEWALL_CLI_PATH;
        o.jobs = 2;
        return o;
    }

    fs::path dir_;
};

const BatchScanResult& Row(const BatchReport& report, const std::string& id) {
    for (const BatchScanResult& r : report.scans) {
        if (r.id == id) return r;
    }
    throw std::runtime_error("no row " + id);
}

std::vector<std::string> Leftovers(const fs::path& out) {
    std::vector<std::string> left;
    for (const auto& entry : fs::recursive_directory_iterator(out)) {
        const std::string rel = fs::relative(entry.path(), out).string();
        if (rel.find(".staging") != std::string::npos || rel.find(".tmp") != std::string::npos ||
            rel.find("~") != std::string::npos) {
            left.push_back(rel);
        }
    }
    return left;
}

TEST_F(Batch, ReadsCsvAndJsonManifestsRelativeToThemselves) {
    Write("a.ply", "");
    const std::string csv = Write(
        "m.csv", "id,scan,outside,truth,set\nbore-1,a.ply,b.ply,t.exr,\"map.dx=0.5; map.x_min=0\"\n"
                 "only,/abs/c.ply,,,\n\n");
    const BatchManifest m = ReadBatchManifest(csv);
    ASSERT_EQ(m.scans.size(), 2u);
    EXPECT_EQ(m.scans[0].id, "bore-1");
    EXPECT_EQ(m.scans[0].inputs, (std::vector<std::string>{Path("a.ply"), Path("b.ply")}));
    EXPECT_EQ(m.scans[0].truth, Path("t.exr"));
    EXPECT_EQ(m.scans[0].overrides, (std::vector<std::string>{"map.dx=0.5", "map.x_min=0"}));
    EXPECT_EQ(m.scans[1].inputs, (std::vector<std::string>{"/abs/c.ply"}));
    const BatchManifest j = ReadBatchManifest(Write(
        "m.json", R"({"scans": [{"id": "x", "inputs": ["a.ply"], "set": ["hole_filling.enabled=false"]}]})"));
    ASSERT_EQ(j.scans.size(), 1u);
    EXPECT_EQ(j.scans[0].overrides.front(), "hole_filling.enabled=false");
}

TEST_F(Batch, RejectsBadManifestsNamingTheRow) {
    const auto expect = [&](const std::string& name, const std::string& text, const std::string& why) {
        try {
            ReadBatchManifest(Write(name, text));
            ADD_FAILURE() << name << " accepted";
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
        }
    };
    expect("no_scan.csv", "id,truth\na,t.exr\n", "id and scan are required");
    expect("twice.csv", "id,scan\na,x.ply\na,y.ply\n", "row 3: id: \"a\" appears twice");
    expect("slash.csv", "id,scan\n../up,x.ply\n", "letters, digits");
    expect("ragged.csv", "id,scan\na,x.ply,extra\n", "row 2: 3 fields");
    expect("quote.csv", "id,scan\n\"a,x.ply\n", "not closed");
    expect("key.json", R"({"scans": [{"id": "a", "inputs": ["x"], "truht": "t"}]})", "scans[0]: unknown key");
    expect("three.json", R"({"scans": [{"id": "a", "inputs": ["x", "y", "z"]}]})", "got 3 inputs");
}

TEST(BatchShard, FromTheCommandLineOrSlurm) {
    ::unsetenv("SLURM_ARRAY_TASK_ID");
    ::unsetenv("SLURM_ARRAY_TASK_COUNT");
    ::unsetenv("SLURM_ARRAY_TASK_MIN");
    EXPECT_FALSE(ParseBatchShard(""));
    EXPECT_EQ(ParseBatchShard("2/5")->index, 2);
    ::setenv("SLURM_ARRAY_TASK_ID", "4", 1);
    ::setenv("SLURM_ARRAY_TASK_COUNT", "4", 1);
    ::setenv("SLURM_ARRAY_TASK_MIN", "1", 1);  // --array=1-4
    const auto shard = ParseBatchShard("");
    ASSERT_TRUE(shard);
    EXPECT_EQ(shard->index, 3);
    EXPECT_EQ(shard->count, 4);
    ::unsetenv("SLURM_ARRAY_TASK_MIN");
    EXPECT_THROW(ParseBatchShard(""), ConfigError);  // task 4 of 0..3
    ::unsetenv("SLURM_ARRAY_TASK_ID");
    ::unsetenv("SLURM_ARRAY_TASK_COUNT");
    for (const char* bad : {"3/3", "1", "a/2", "1/0", "-1/2"}) EXPECT_THROW(ParseBatchShard(bad), ConfigError) << bad;
}

TEST_F(Batch, FailuresAreIsolatedAndARerunSkipsWhatIsCommitted) {
    const BatchManifest manifest = ReadBatchManifest(Campaign());
    const BatchReport first = RunBatch(manifest, Options("out"));
    EXPECT_EQ(first.succeeded, 4u);
    EXPECT_EQ(first.failed, 2u);
    EXPECT_NE(Row(first, "broken").error.find("truncated"), std::string::npos);
    EXPECT_NE(Row(first, "flat").error.find("not a pipe"), std::string::npos);
    for (const std::string id : {"p1", "p2", "p3", "p4"}) {
        const BatchScanResult& r = Row(first, id);
        EXPECT_EQ(r.status, "done") << id << ": " << r.error;
        EXPECT_GT(r.coverage, 0.99) << id;
        EXPECT_NEAR(r.nominal_thickness, 12.0, 0.05) << id;
        EXPECT_GT(r.deepest_pit, 0.1) << id;  // synth pipes are pitted
        EXPECT_GT(r.peak_gib, 0.05) << id;
        EXPECT_TRUE(fs::exists(dir_ / "out" / r.outputs / "thickness.exr")) << id;
    }
    ASSERT_TRUE(Row(first, "p1").rmse && Row(first, "p2").rmse);
    EXPECT_LT(*Row(first, "p1").rmse, 0.06);
    EXPECT_FALSE(Row(first, "p3").rmse);
    for (const auto& path : {first.summary_json, first.summary_csv, first.summary_html}) {
        EXPECT_TRUE(fs::exists(path)) << path;
    }
    EXPECT_TRUE(Leftovers(dir_ / "out").empty());

    BatchOptions changed = Options("out");
    const BatchReport second = RunBatch(manifest, changed);
    for (const std::string id : {"p1", "p2", "p3", "p4"}) EXPECT_EQ(Row(second, id).status, "skipped");
    EXPECT_EQ(Row(second, "p1").coverage, Row(first, "p1").coverage);
    // Another config is another measurement: every scan runs again.
    changed.overrides = {"hole_filling.enabled=false"};
    const BatchReport third = RunBatch(manifest, changed);
    for (const std::string id : {"p1", "p2", "p3", "p4"}) EXPECT_EQ(Row(third, id).status, "done");
}

TEST_F(Batch, ScansAboveTheMemoryBudgetAreRefusedWithTheEstimate) {
    const BatchManifest manifest = ReadBatchManifest(Campaign());
    BatchOptions o = Options("out");
    o.memory_gib = 0.05;
    const BatchReport report = RunBatch(manifest, o);
    EXPECT_EQ(report.succeeded, 0u);
    const std::string& why = Row(report, "p1").error;
    EXPECT_NE(why.find("needs about"), std::string::npos) << why;
    EXPECT_NE(why.find("--memory-gib"), std::string::npos) << why;
    EXPECT_GT(EstimateRunMemoryGib({Path("pipe1.ply")}), 0.2);
}

// A kill -9 at three random moments, a rerun after each: the end is the clean run's result.
TEST_F(Batch, KillNineAtAnyMomentLosesNothing) {
    const std::string manifest = Campaign();
    const BatchReport clean = RunBatch(ReadBatchManifest(manifest), Options("clean"));
    std::mt19937 rng(17);
    std::uniform_int_distribution<int> delay_ms(300, 4000);
    for (int round = 0; round < 3; ++round) {
        const pid_t pid = ::fork();
        ASSERT_GE(pid, 0);
        if (pid == 0) {
            const int null = ::open("/dev/null", O_WRONLY);
            ::dup2(null, 1);
            ::dup2(null, 2);
            ::execl(PIPEWALL_CLI_PATH, PIPEWALL_CLI_PATH, "batch", manifest.c_str(), "-o",
                    Path("killed").c_str(), "--jobs", "2", static_cast<char*>(nullptr));
            ::_exit(127);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
        ::kill(pid, SIGKILL);
        ::waitpid(pid, nullptr, 0);
    }
    const BatchReport final_run = RunBatch(ReadBatchManifest(manifest), Options("killed"));
    EXPECT_EQ(final_run.succeeded, 4u);
    EXPECT_EQ(final_run.failed, 2u);
    EXPECT_TRUE(Leftovers(dir_ / "killed").empty());
    for (const std::string id : {"p1", "p2", "p3", "p4"}) {
        const ThicknessMap a = ReadThicknessExr(Path("clean/scans/" + id + "/thickness.exr"));
        const ThicknessMap b = ReadThicknessExr(Path("killed/scans/" + id + "/thickness.exr"));
        ASSERT_EQ(a.grid, b.grid) << id;
        EXPECT_EQ(0, std::memcmp(a.thickness.data(), b.thickness.data(), a.thickness.size() * sizeof(float)))
            << id << ": the committed map differs from a clean run's";
        EXPECT_EQ(Row(final_run, id).coverage, Row(clean, id).coverage);
    }
}

TEST_F(Batch, ShardsCollectIntoTheSingleMachineSummary) {
    const BatchManifest manifest = ReadBatchManifest(Campaign());
    const BatchReport whole = RunBatch(manifest, Options("whole"));
    for (int i = 0; i < 3; ++i) {
        BatchOptions o = Options("sharded");
        o.shard = BatchShard{i, 3};
        const BatchReport part = RunBatch(manifest, o);
        EXPECT_EQ(part.scans.size(), 2u);
    }
    const BatchReport merged = CollectBatch(Path("sharded"));
    ASSERT_EQ(merged.scans.size(), whole.scans.size());
    for (std::size_t k = 0; k < whole.scans.size(); ++k) {
        EXPECT_EQ(merged.scans[k].id, whole.scans[k].id);
        EXPECT_EQ(merged.scans[k].status, whole.scans[k].status);
        EXPECT_EQ(merged.scans[k].error, whole.scans[k].error);
        if (whole.scans[k].status == "done") {
            EXPECT_EQ(merged.scans[k].coverage, whole.scans[k].coverage);
            EXPECT_EQ(merged.scans[k].min_thickness, whole.scans[k].min_thickness);
        }
    }
    fs::remove(Path("sharded/batch_summary.shard-1-of-3.json"));
    try {
        CollectBatch(Path("sharded"));
        ADD_FAILURE();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("shard-1-of-3"), std::string::npos) << e.what();
    }
}

}  // namespace
}  // namespace pipewall
