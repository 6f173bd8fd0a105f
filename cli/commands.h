#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace pipewall::cli {

/// Each subcommand registers its options on `app` and returns the action to run when chosen.
using Action = std::function<int()>;

/// Exit status of a command that ran but whose result failed a requested check (compare's QA
/// limits), apart from 1 (bad input or settings) and 2 (unexpected failure).
constexpr int kExitCheckFailed = 3;

Action AddRunCommand(CLI::App& app);
Action AddConfigCommand(CLI::App& app);
Action AddSynthCommand(CLI::App& app);
Action AddCompareCommand(CLI::App& app);
Action AddFilterSweepCommand(CLI::App& app);
Action AddStreamCommand(CLI::App& app);
/// `stream record` and `stream replay`, registered on the `stream` command.
Action AddStreamRecordCommands(CLI::App& stream);
Action AddSweepCommand(CLI::App& app);
Action AddBatchCommand(CLI::App& app);
Action AddCollectCommand(CLI::App& app);
Action AddReportCommand(CLI::App& app);

}  // namespace pipewall::cli
