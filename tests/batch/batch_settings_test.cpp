#include "pipewall/batch/batch_settings.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <string>
#include <vector>

#include "scratch_dir.h"
#include "settings_test_support.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using test::ErrorOf;

TEST(BatchSettings, FilesAndAssignmentsAreOneGrammar) {
    const fs::path dir = test::ScratchDir("pipewall_batch_settings_test");
    fs::remove_all(dir);
    test::ExpectOneGrammar(BatchSettings(), LoadBatchParams, BatchParamsJson,
                           {{"jobs", 3}, {"memory_gib", 12.5}, {"shard", "1/4"}}, dir);
    fs::remove_all(dir);
    // The command line's flags, one per key: --jobs, --memory-gib, --shard.
    std::vector<std::string> keys;
    for (const SettingInfo& s : BatchSettings()) keys.push_back(s.key);
    EXPECT_EQ(keys, (std::vector<std::string>{"jobs", "memory_gib", "shard"}));
}

TEST(BatchSettings, ErrorsNameTheKey) {
    const auto error = [](const std::string& assignment) {
        return ErrorOf([&] { LoadBatchParams("", {assignment}); });
    };
    EXPECT_EQ(error("job=2"), "batch: unknown key \"job\"");
    EXPECT_EQ(error("jobs=1.5"), "batch.jobs: must be an integer, got 1.5");
    EXPECT_EQ(error("jobs=0"), "batch: jobs must be >= 1, got 0");
    EXPECT_EQ(error("memory_gib=-1"),
              "batch: memory_gib must be finite and >= 0 (0 = 80 % of the available memory), got "
              "-1");
    EXPECT_EQ(error("memory_gib=lots"), "batch.memory_gib: must be a number, got \"lots\"");
    EXPECT_EQ(error("shard=\"3\""), "batch: shard must be i/n, got \"3\"");
    EXPECT_EQ(error("shard=a/2"), "batch: shard must be whole numbers i/n, got \"a/2\"");
    EXPECT_EQ(error("shard=3/3"), "batch: shard needs 0 <= i < n, got 3/3");
    EXPECT_EQ(error("shard=2"), "batch.shard: wrong type, got 2");
}

TEST(BatchSettings, AnEmptyShardLeavesTheEnvironmentToTheRun) {
    // Validating the settings reads no SLURM variable: a bad one is the batch's error when it
    // starts (ParseBatchShard), not the settings'.
    ::setenv("SLURM_ARRAY_TASK_ID", "9", 1);
    ::setenv("SLURM_ARRAY_TASK_COUNT", "4", 1);
    EXPECT_EQ(LoadBatchParams("", {}).shard, "");
    ::unsetenv("SLURM_ARRAY_TASK_ID");
    ::unsetenv("SLURM_ARRAY_TASK_COUNT");
}

TEST(BatchSettings, SetSplitsBatchKeysFromThePipelines) {
    const SplitSettingAssignments split = SplitAssignments(
        {"map.dx=1", "batch.jobs=4", "hole_filling.enabled=false", "batch.shard=0/2"}, "batch.");
    EXPECT_EQ(split.own, (std::vector<std::string>{"jobs=4", "shard=0/2"}));
    EXPECT_EQ(split.others, (std::vector<std::string>{"map.dx=1", "hole_filling.enabled=false"}));
    const BatchParams params = LoadBatchParams("", split.own);
    EXPECT_EQ(params.jobs, 4);
    EXPECT_EQ(params.shard, "0/2");
}

}  // namespace
}  // namespace pipewall
