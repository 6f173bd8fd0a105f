#include <functional>
#include <iostream>
#include <memory>
#include <utility>

#include "commands.h"
#include "pipewall/batch/batch_settings.h"
#include "pipewall/map/compare_settings.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/stream/filter_sweep_settings.h"
#include "pipewall/stream/stream_settings.h"
#include "pipewall/sweep/sweep_settings.h"
#include "pipewall/synth/synth_settings.h"

namespace pipewall::cli {
namespace {

// A command's settings resolved from a settings file and `key=value` assignments, as JSON text.
using ResolveSettings =
    std::function<std::string(const std::string& path, const std::vector<std::string>& set)>;

template <typename Params>
ResolveSettings Resolve(Params (*load)(const std::string&, const std::vector<std::string>&),
                        std::string (*print)(const Params&)) {
    return [load, print](const std::string& path, const std::vector<std::string>& set) {
        return print(load(path, set));
    };
}

// Each command with settings, by the name `pipewall config` takes.
const std::vector<std::pair<std::string, ResolveSettings>>& Commands() {
    static const std::vector<std::pair<std::string, ResolveSettings>> commands = {
        {"run", Resolve(LoadPipelineConfig, PipelineConfigJson)},
        {"synth", Resolve(LoadSynthParams, SynthParamsJson)},
        {"compare", Resolve(LoadCompareParams, CompareParamsJson)},
        {"sweep", Resolve(LoadSweepParams, SweepParamsJson)},
        {"batch", Resolve(LoadBatchParams, BatchParamsJson)},
        {"filter-sweep", Resolve(LoadFilterSweepParams, FilterSweepParamsJson)},
        {"stream-send", Resolve(LoadStreamSendParams, StreamSendParamsJson)},
        {"stream-merge", Resolve(LoadStreamMergeParams, StreamMergeParamsJson)},
        {"stream-record", Resolve(LoadStreamRecordParams, StreamRecordParamsJson)},
        {"stream-replay", Resolve(LoadStreamReplayParams, StreamReplayParamsJson)},
    };
    return commands;
}

}  // namespace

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
        "records; synth: the params synth.json records; sweep: the keys of --sweep-config; batch: "
        "the keys of --batch-config; the others: the keys of their --config)");
    std::vector<std::string> names;
    for (const auto& [name, resolve] : Commands()) names.push_back(name);
    config->add_option("command", options->command, "The command whose settings to print")
        ->check(CLI::IsMember(names))
        ->capture_default_str();
    config->add_flag("--defaults", options->defaults, "The defaults alone, no file or --set");
    config->add_option("--config", options->config_path, "Settings JSON of that command")
        ->check(CLI::ExistingFile);
    config->add_option("--set", options->overrides, "Override a key: key=value (repeatable)");
    config->get_option("--defaults")->excludes("--config")->excludes("--set");

    return [options]() -> int {
        for (const auto& [name, resolve] : Commands()) {
            if (name == options->command) {
                std::cout << resolve(options->config_path, options->overrides) << "\n";
            }
        }
        return 0;
    };
}

}  // namespace pipewall::cli
