#include <iostream>
#include <map>

#include "commands.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/version.h"

int main(int argc, char** argv) {
    CLI::App app{"pipewall: exact 2.5D wall-thickness maps from 3D scans of exhumed pipes"};
    app.set_version_flag("--version", pipewall::kVersion);
    app.require_subcommand(1);

    std::map<CLI::App*, pipewall::cli::Action> actions;
    const auto add = [&](pipewall::cli::Action (*adder)(CLI::App&)) {
        const std::size_t before = app.get_subcommands({}).size();
        pipewall::cli::Action action = adder(app);
        actions[app.get_subcommands({}).at(before)] = std::move(action);
    };
    add(pipewall::cli::AddRunCommand);
    add(pipewall::cli::AddConfigCommand);
    add(pipewall::cli::AddSynthCommand);
    add(pipewall::cli::AddCompareCommand);
    add(pipewall::cli::AddFilterSweepCommand);
    add(pipewall::cli::AddStreamCommand);
    add(pipewall::cli::AddSweepCommand);
    add(pipewall::cli::AddBatchCommand);
    add(pipewall::cli::AddCollectCommand);
    add(pipewall::cli::AddReportCommand);

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        // CLI11 prints the message; a usage error is bad input like any other (exit 1), not one
        // of CLI11's own codes (105-109), which scripts checking for 1 would take for success
        // of another kind. --help and --version stay 0.
        return app.exit(e) == 0 ? 0 : 1;
    }
    pipewall::RemoveTemporariesOnSignals();
    try {
        for (auto& [subcommand, action] : actions) {
            if (subcommand->parsed()) return action();
        }
    } catch (const pipewall::Error& e) {
        std::cerr << "error: " << e.what() << "\n";
        return 1;
    } catch (const std::exception& e) {
        std::cerr << "error: unexpected failure: " << e.what() << "\n";
        return 2;
    }
    return 1;
}
