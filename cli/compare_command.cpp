#include <cctype>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <string>
#include <vector>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/compare.h"
#include "pipewall/map/compare_settings.h"
#include "pipewall/map/map_image_io.h"
#include "setting_flags.h"

namespace pipewall::cli {

namespace {

bool HasExrExtension(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return ext == ".exr";
}

// A truth map A and the points B, e.g. an upsampled cloud, against the truth's walls.
int ComparePoints(const std::string& truth_path, const std::string& points_path,
                  const std::string& output_dir) {
    const ThicknessMap truth = ReadThicknessExr(truth_path);
    const PointTruthStats s = ComparePointsToTruth(truth, ReadPointCloud(points_path));
    CreateOutputDirectory(output_dir);
    const std::string json_path = (std::filesystem::path(output_dir) / "comparison.json").string();
    const nlohmann::json report = {
        {"a", truth_path},
        {"b", points_path},
        {"units", "mm"},
        {"residual", "radial: point's distance from the axis - the nearer truth wall's radius"},
        {"stats", nlohmann::json::parse(FormatPointTruthStatsJson(s))}};
    OutputTransaction outputs;
    outputs.StageText(json_path, report.dump(2) + "\n");
    outputs.Commit();
    std::cout << "compared " << s.points << " points (" << s.inner << " on the inner wall, "
              << s.in_holes << " over holes; " << s.outside << " outside the map): radial "
              << "residual RMSE " << s.rmse << " mm, bias " << s.bias << " mm, |residual| p99 "
              << s.p99_abs << ", max " << s.max_abs << " mm\nwritten: " << json_path << "\n";
    return 0;
}

}  // namespace

Action AddCompareCommand(CLI::App& app) {
    struct Options {
        std::string a;
        std::string b;
        std::string output_dir;
    };
    auto options = std::make_shared<Options>();
    CLI::App* compare = app.add_subcommand(
        "compare",
        "Two thickness maps on the same grid -> difference B - A (difference.exr/.png, "
        "comparison.json); or a truth map and a point cloud -> the points' radial distance "
        "from the truth walls (comparison.json)");
    compare->add_option("a", options->a, "Reference map A (EXR)")
        ->required()
        ->check(CLI::ExistingFile);
    compare->add_option("b", options->b, "Compared map B (EXR), or a point cloud (PLY, PCD, XYZ)")
        ->required()
        ->check(CLI::ExistingFile);
    compare->add_option("-o,--output", options->output_dir, "Output directory")->required();
    auto settings =
        std::make_shared<CommandSettings>(*compare, CompareSettings(), "Compare QA limits JSON");

    return [options, settings]() -> int {
        namespace fs = std::filesystem;
        const CompareParams limits = LoadCompareParams(settings->file(), settings->Assignments());
        if (!HasExrExtension(options->b) &&
            ProbeGeometryKind(options->b) == GeometryKind::kPointCloud) {
            return ComparePoints(options->a, options->b, options->output_dir);
        }
        const ThicknessMap a = ReadThicknessExr(options->a);
        const ThicknessMap b = ReadThicknessExr(options->b);
        MapComparison comparison = CompareMaps(a, b);
        const CompareStats& s = comparison.stats;
        comparison.difference.metadata["a"] = options->a;
        comparison.difference.metadata["b"] = options->b;

        CreateOutputDirectory(options->output_dir);
        const std::string exr_path = (fs::path(options->output_dir) / "difference.exr").string();
        const std::string png_path = (fs::path(options->output_dir) / "difference.png").string();
        const std::string json_path = (fs::path(options->output_dir) / "comparison.json").string();

        MapImageOptions picture;
        picture.diverging = true;
        picture.label = "B - A [mm]";
        const double range = DifferenceColourRange(s);
        if (range > 0.0) {
            picture.value_min = -range;
            picture.value_max = range;
        }

        // A check fails on a NaN figure too (no common pixel): nothing was shown to be in bounds.
        nlohmann::json checks = nlohmann::json::array();
        std::vector<std::string> failed;
        const auto check = [&](const char* name, double value, double limit) {
            if (std::isnan(limit)) return;
            const bool pass = value <= limit;
            checks.push_back({{"check", name}, {"value", value}, {"limit", limit}, {"pass", pass}});
            if (!pass) {
                failed.push_back(std::string(name) + " " + std::to_string(value) + " > " +
                                 std::to_string(limit));
            }
        };
        check("max_rmse", s.rmse, limits.max_rmse);
        check("max_abs", s.max_abs, limits.max_abs);
        check("max_missing", static_cast<double>(s.missing_in_b),
              limits.max_missing ? static_cast<double>(*limits.max_missing)
                                 : std::numeric_limits<double>::quiet_NaN());

        nlohmann::json report = {{"a", options->a},
                                 {"b", options->b},
                                 {"units", "mm"},
                                 {"difference", "B - A"},
                                 {"grid", nlohmann::json::parse(FormatMapGridJson(a.grid))},
                                 {"stats", nlohmann::json::parse(FormatCompareStatsJson(s))},
                                 {"png_range", {-range, range}},
                                 {"checks", checks},
                                 {"pass", failed.empty()}};

        OutputTransaction outputs;
        outputs.Stage(exr_path, [&](const std::string& temporary) {
            WriteThicknessExr(temporary, comparison.difference);
        });
        outputs.Stage(png_path, [&](const std::string& temporary) {
            WriteMapPng(temporary, comparison.difference.grid, comparison.difference.thickness,
                        comparison.difference.filled, picture);
        });
        outputs.StageText(json_path, report.dump(2) + "\n");
        outputs.Commit();

        std::cout << "compared " << s.pixels << " pixels: coverage A " << s.coverage_a * 100.0
                  << " %, B " << s.coverage_b * 100.0 << " %, both " << s.coverage_both * 100.0
                  << " %\n"
                  << "B - A: bias " << s.bias << " mm, RMSE " << s.rmse << " mm, |diff| p95 "
                  << s.p95_abs << ", p99 " << s.p99_abs << ", max " << s.max_abs << " mm\n"
                  << "missing: " << s.missing_in_b << " in B, " << s.missing_in_a << " in A";
        if (!b.hole_mask.empty() || !a.hole_mask.empty()) {
            std::cout << "; B finite in A's holes: " << s.b_finite_in_a_holes;
        }
        if (s.sigma_pixels > 0) {
            std::cout << "\nB's sigma: |B - A| <= 3 sigma on " << s.within_3_sigma * 100.0
                      << " % of " << s.sigma_pixels << " pixels, median sigma " << s.median_sigma
                      << " mm";
        }
        std::cout << "\nwritten: " << exr_path << ", " << png_path << ", " << json_path << "\n";
        if (!failed.empty()) {
            std::string text;
            for (const std::string& f : failed) text += (text.empty() ? "" : "; ") + f;
            std::cerr << "error: " << options->b << ": QA check failed against " << options->a
                      << ": " << text << "\n";
            return kExitCheckFailed;
        }
        return 0;
    };
}

}  // namespace pipewall::cli
