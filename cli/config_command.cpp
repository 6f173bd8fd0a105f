#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/synth/synth_settings.h"

namespace pipewall::cli {

Action AddConfigCommand(CLI::App& app) {
    struct Options {
        std::string command = "run";
        bool defaults = false;
        std::string config_path;
        std::vector<std::string> overrides;
    };
    auto options = std::make_shared<Options>();
    CLI::App* config = app.add_subcommand(
        "config",
        "Print a command's fully defaulted settings (run: the pipeline config summary.json "
        "records; synth: the params synth.json records)");
    config->add_option("command", options->command, "The command whose settings to print")
        ->check(CLI::IsMember({"run", "synth"}))
        ->capture_default_str();
    config->add_flag("--defaults", options->defaults, "The defaults alone, no file or --set");
    config->add_option("--config", options->config_path, "Settings JSON of that command")
        ->check(CLI::ExistingFile);
    config->add_option("--set", options->overrides, "Override a key: key=value (repeatable)");
    config->get_option("--defaults")->excludes("--config")->excludes("--set");

    return [options]() -> int {
        if (options->command == "synth") {
            std::cout << SynthParamsJson(LoadSynthParams(options->config_path, options->overrides))
                      << "\n";
            return 0;
        }
        std::cout << PipelineConfigJson(LoadPipelineConfig(options->config_path, options->overrides))
                  << "\n";
        return 0;
    };
}

}  // namespace pipewall::cli
