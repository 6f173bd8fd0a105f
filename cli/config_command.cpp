#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/pipeline/pipeline.h"

namespace pipewall::cli {

Action AddConfigCommand(CLI::App& app) {
    struct Options {
        bool defaults = false;
        std::string config_path;
        std::vector<std::string> overrides;
    };
    auto options = std::make_shared<Options>();
    CLI::App* config = app.add_subcommand(
        "config", "Print the fully defaulted pipeline config (what summary.json records)");
    config->add_flag("--defaults", options->defaults, "The defaults alone, no file or --set");
    config->add_option("--config", options->config_path, "Pipeline JSON")->check(CLI::ExistingFile);
    config->add_option("--set", options->overrides, "Override a config key: key=value (repeatable)");
    config->get_option("--defaults")->excludes("--config")->excludes("--set");

    return [options]() -> int {
        std::cout << PipelineConfigJson(LoadPipelineConfig(options->config_path, options->overrides))
                  << "\n";
        return 0;
    };
}

}  // namespace pipewall::cli
