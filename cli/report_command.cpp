#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "pipewall/error.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/map/metal_loss.h"
#include "pipewall/report/html_report.h"

namespace pipewall::cli {
namespace {

std::string ReadText(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path.string() + ": cannot open");
    return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

Action AddReportCommand(CLI::App& app) {
    struct Options {
        std::string run_dir;
        std::string output;
    };
    auto options = std::make_shared<Options>();
    CLI::App* report = app.add_subcommand(
        "report", "A finished run's directory -> one self-contained report.html");
    report->add_option("run_dir", options->run_dir, "Output directory of `pipewall run`")
        ->required()
        ->check(CLI::ExistingDirectory);
    report->add_option("-o,--output", options->output, "Report file (default RUN_DIR/report.html)");

    return [options]() -> int {
        namespace fs = std::filesystem;
        const fs::path dir(options->run_dir);
        const ThicknessMap map = ReadThicknessExr((dir / "thickness.exr").string());
        ReportInputs inputs;
        inputs.title = "pipewall report: " + dir.filename().string();
        const fs::path summary_path = dir / "summary.json";
        if (fs::exists(summary_path)) {
            inputs.summary_json = ReadText(summary_path);
            nlohmann::json summary;
            try {
                summary = nlohmann::json::parse(inputs.summary_json);
            } catch (const nlohmann::json::exception& e) {
                throw IoError(summary_path.string() + ": not JSON: " + e.what());
            }
            if (summary.contains("config")) inputs.config_json = summary["config"].dump();
            // The summary without its config, which has a section of its own.
            summary.erase("config");
            inputs.summary_json = summary.dump();
        }
        if (!map.inner_radius.empty() && !map.outer_radius.empty()) {
            inputs.metal_loss = AnalyseMetalLoss(map);
        } else {
            std::cerr << "warning: " << (dir / "thickness.exr").string()
                      << " has no radius layers: no metal-loss analysis in the report\n";
        }
        inputs.provenance = CountPixelProvenance(map);
        const std::string output =
            options->output.empty() ? (dir / "report.html").string() : options->output;
        WriteHtmlReport(output, map, inputs);
        std::cout << "wrote " << output << "\n";
        return 0;
    };
}

}  // namespace pipewall::cli
