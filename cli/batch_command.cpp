// `pipewall batch`: many scans, each in its own `pipewall run` process, resumable and sharded;
// `pipewall collect`: the shard summaries of a job array merged into one.
#include <unistd.h>

#include <climits>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "pipewall/batch/batch.h"
#include "pipewall/batch/batch_settings.h"
#include "pipewall/error.h"
#include "setting_flags.h"

namespace pipewall::cli {
namespace {

std::string ThisExecutable() {
    char path[PATH_MAX] = {};
    const ssize_t length = ::readlink("/proc/self/exe", path, sizeof path - 1);
    if (length <= 0) throw IoError("batch: cannot find the pipewall executable (/proc/self/exe)");
    return std::string(path, std::size_t(length));
}

void PrintOutcome(const BatchReport& report) {
    std::cout << "batch: " << report.succeeded << " succeeded, " << report.failed << " failed\n";
    for (const BatchScanResult& r : report.scans) {
        if (r.status == "failed") std::cout << "  failed " << r.id << ": " << r.error << "\n";
    }
    std::cout << "summary: " << report.summary_json << "\n";
    if (!report.summary_html.empty()) std::cout << "index:   " << report.summary_html << "\n";
}

}  // namespace

Action AddBatchCommand(CLI::App& app) {
    struct Options {
        std::string manifest;
        std::string batch_config_path;
        std::vector<std::string> overrides;
        BatchOptions batch;
    };
    auto options = std::make_shared<Options>();
    CLI::App* cmd = app.add_subcommand(
        "batch", "Run every scan of a manifest (CSV or JSON), each in its own process; a rerun "
                 "skips what is committed");
    cmd->add_option("manifest", options->manifest, "Manifest: .csv (id,scan[,outside,truth,set]) or .json")
        ->required()
        ->check(CLI::ExistingFile);
    cmd->add_option("-o,--output", options->batch.output_dir, "Output directory")->required();
    cmd->add_option("--config", options->batch.config_path, "Pipeline JSON shared by every scan")
        ->check(CLI::ExistingFile);
    cmd->add_option("--batch-config", options->batch_config_path,
                    "Batch settings JSON (the keys `pipewall config batch` prints; flags and --set "
                    "batch.<key>=value apply on top)")
        ->check(CLI::ExistingFile);
    cmd->add_option("--set", options->overrides,
                    "Set a key: section.key=value of the pipeline config of every scan, or "
                    "batch.<key>=value of the batch's (repeatable; batch keys after the flags)");
    auto flags = std::make_shared<SettingFlags>(*cmd, BatchSettings());
    return [options, flags]() -> int {
        const SplitSettingAssignments set = SplitAssignments(options->overrides, "batch.");
        std::vector<std::string> assignments = flags->Assignments();
        assignments.insert(assignments.end(), set.own.begin(), set.own.end());
        const BatchParams params = LoadBatchParams(options->batch_config_path, assignments);
        const BatchManifest manifest = ReadBatchManifest(options->manifest);
        BatchOptions batch = options->batch;
        batch.overrides = set.others;
        batch.jobs = params.jobs;
        batch.memory_gib = params.memory_gib;
        batch.shard = ParseBatchShard(params.shard);
        batch.executable = ThisExecutable();
        const bool terminal = ::isatty(STDERR_FILENO) == 1;
        if (terminal) {
            batch.progress = [](const std::string& line) {
                std::fprintf(stderr, "\r\033[K%s", line.substr(0, 160).c_str());
                std::fflush(stderr);
            };
        }
        const BatchReport report = RunBatch(manifest, batch);
        if (terminal) std::fputs("\r\033[K", stderr);
        if (report.interrupted) {
            std::cerr << "batch: interrupted; running scans stopped, committed ones kept\n";
            return 130;
        }
        PrintOutcome(report);
        return report.failed == 0 ? 0 : 1;
    };
}

Action AddCollectCommand(CLI::App& app) {
    auto output_dir = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand(
        "collect", "Merge the shard summaries of a batch's job array into one summary");
    cmd->add_option("output", *output_dir, "The batch's output directory")
        ->required()
        ->check(CLI::ExistingDirectory);
    return [output_dir]() -> int {
        const BatchReport report = CollectBatch(*output_dir);
        PrintOutcome(report);
        return report.failed == 0 ? 0 : 1;
    };
}

}  // namespace pipewall::cli
