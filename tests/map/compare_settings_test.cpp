#include "pipewall/map/compare_settings.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "scratch_dir.h"
#include "settings_test_support.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using test::ErrorOf;

TEST(CompareSettings, FilesAndAssignmentsAreOneGrammar) {
    const fs::path dir = test::ScratchDir("pipewall_compare_settings_test");
    fs::remove_all(dir);
    test::ExpectOneGrammar(CompareSettings(), LoadCompareParams, CompareParamsJson,
                           {{"max_rmse", 0.05}, {"max_abs", 0.25}, {"max_missing", 12}}, dir);
    fs::remove_all(dir);
}

TEST(CompareSettings, UnsetLimitsCheckNothingAndPrintAsNull) {
    const CompareParams defaults = LoadCompareParams("", {});
    EXPECT_TRUE(std::isnan(defaults.max_rmse));
    EXPECT_TRUE(std::isnan(defaults.max_abs));
    EXPECT_FALSE(defaults.max_missing);
    EXPECT_EQ(nlohmann::json::parse(CompareParamsJson(defaults)),
              nlohmann::json::parse(R"({"max_rmse": null, "max_abs": null, "max_missing": null})"));
    // A limit of 0 is a check (B must equal A), not an unset one.
    const CompareParams zero = LoadCompareParams("", {"max_rmse=0", "max_missing=0"});
    EXPECT_EQ(zero.max_rmse, 0.0);
    ASSERT_TRUE(zero.max_missing);
    EXPECT_EQ(*zero.max_missing, 0u);
    // null in a later assignment takes a limit back off.
    EXPECT_TRUE(std::isnan(LoadCompareParams("", {"max_abs=1", "max_abs=null"}).max_abs));
}

TEST(CompareSettings, ErrorsNameTheKey) {
    const auto error = [](const std::string& assignment) {
        return ErrorOf([&] { LoadCompareParams("", {assignment}); });
    };
    EXPECT_EQ(error("max_rms=1"), "compare: unknown key \"max_rms\"");
    EXPECT_EQ(error("max_rmse=abc"), "compare.max_rmse: must be a number or null, got \"abc\"");
    EXPECT_EQ(error("max_rmse=-0.1"), "compare: max_rmse must be >= 0, got -0.1");
    // Past a double's range is not a JSON number, so no limit reads as infinite.
    EXPECT_EQ(error("max_abs=1e999"), "compare.max_abs: must be a number or null, got \"1e999\"");
    EXPECT_EQ(error("max_missing=1.5"), "compare.max_missing: must be an integer, got 1.5");
    EXPECT_EQ(error("max_missing=-1"),
              "compare.max_missing: must be an integer in [0, 18446744073709551615], got -1");
    EXPECT_EQ(error("max_missing=true"), "compare.max_missing: must be an integer, got true");
}

TEST(CompareSettings, AFileErrorNamesTheFile) {
    const fs::path dir = test::ScratchDir("pipewall_compare_settings_test");
    fs::remove_all(dir);
    const std::string file = test::WriteFile(dir / "limits.json", R"({"max_abs": -2})");
    EXPECT_EQ(ErrorOf([&] { LoadCompareParams(file, {}); }),
              file + ": compare: max_abs must be >= 0, got -2");
    const std::string typo = test::WriteFile(dir / "typo.json", R"({"maxabs": 2})");
    EXPECT_EQ(ErrorOf([&] { LoadCompareParams(typo, {}); }),
              typo + ": compare: unknown key \"maxabs\"");
    fs::remove_all(dir);
}

}  // namespace
}  // namespace pipewall
