#include "pipewall/stream/filter_sweep_settings.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "scratch_dir.h"
#include "settings_test_support.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using test::ErrorOf;

TEST(FilterSweepSettings, FilesAndAssignmentsAreOneGrammar) {
    const fs::path dir = test::ScratchDir("pipewall_filter_sweep_settings_test");
    fs::remove_all(dir);
    test::ExpectOneGrammar(FilterSweepSettings(), LoadFilterSweepParams, FilterSweepParamsJson,
                           {{"synthetic", 0}, {"repeats", 1}, {"no_pcl", true}, {"pcl_frames", 2}},
                           dir);
    fs::remove_all(dir);
}

TEST(FilterSweepSettings, ErrorsNameTheKey) {
    const auto error = [](const std::string& assignment) {
        return ErrorOf([&] { LoadFilterSweepParams("", {assignment}); });
    };
    EXPECT_EQ(error("repeat=2"), "filter-sweep: unknown key \"repeat\"");
    EXPECT_EQ(error("repeats=1.5"), "filter-sweep.repeats: must be an integer, got 1.5");
    EXPECT_EQ(error("no_pcl=1"), "filter-sweep.no_pcl: must be true or false, got 1");
    EXPECT_EQ(error("repeats=0"), "filter-sweep: repeats must be >= 1, got 0");
    EXPECT_EQ(LoadFilterSweepParams("", {"pcl_frames=4"}).pcl_frames, 4);
}

}  // namespace
}  // namespace pipewall
