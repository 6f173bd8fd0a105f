#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/pipeline/pipeline.h"
#include "progress.h"

namespace pipewall::cli {

Action AddRunCommand(CLI::App& app) {
    struct Options {
        std::vector<std::string> inputs;
        std::string output_dir;
        std::string config_path;
        std::vector<std::string> overrides;
        std::string progress_file;
    };
    auto options = std::make_shared<Options>();
    CLI::App* run = app.add_subcommand(
        "run", "Scan or wall meshes -> thickness map (thickness.exr/.png, summary.json, meshes)");
    run->add_option("inputs", options->inputs,
                    "One point cloud or mesh holding both walls, or two (bore, then outside)")
        ->required()
        ->expected(1, 2)
        ->check(CLI::ExistingFile);
    run->add_option("-o,--output", options->output_dir, "Output directory")->required();
    run->add_option("--config", options->config_path, "Pipeline JSON")->check(CLI::ExistingFile);
    run->add_option("--set", options->overrides, "Override a config key: key=value (repeatable)");
    run->add_option("--progress-file", options->progress_file,
                    "Also keep the current stage and percent in this file (for batch runners)");

    return [options]() -> int {
        const PipelineConfig config = LoadPipelineConfig(options->config_path, options->overrides);
        TerminalProgress progress;
        RunOptions run_options;
        run_options.inputs = options->inputs;
        run_options.output_dir = options->output_dir;
        ProgressFile progress_file(options->progress_file);
        run_options.progress = [&](const std::string& stage, double fraction) {
            progress(stage, fraction);
            progress_file(stage, fraction);
        };
        run_options.warn = [&progress](const std::string& warning) {
            progress.Clear();
            std::cerr << "warning: " << warning << "\n";
        };
        const RunReport report = RunPipeline(config, run_options);
        std::cout << "coverage " << report.before_filling.coverage * 100.0 << " % measured, "
                  << report.after_filling.coverage * 100.0 << " % after hole filling; thickness "
                  << report.after_filling.min << " .. " << report.after_filling.max
                  << " mm (mean " << report.after_filling.mean << ")\n"
                  << "thickness map: " << report.map_path << "\n";
        if (!report.png_path.empty()) std::cout << "picture:       " << report.png_path << "\n";
        std::cout << "summary:       " << report.summary_path << "\n";
        return 0;
    };
}

}  // namespace pipewall::cli
