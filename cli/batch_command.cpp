// `pipewall batch`: many scans, each in its own `pipewall run` process, resumable and sharded;
// `pipewall collect`: the shard summaries of a job array merged into one.
#include <unistd.h>

#include <climits>
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/batch/batch.h"
#include "pipewall/error.h"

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
        std::string manifest, shard;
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
    cmd->add_option("--set", options->batch.overrides, "Override a config key for every scan: key=value");
    cmd->add_option("--jobs", options->batch.jobs, "Scans run at once")->capture_default_str();
    cmd->add_option("--memory-gib", options->batch.memory_gib,
                    "Memory budget for the running scans' estimated peaks, GiB (0 = 80 % of the "
                    "available memory)")
        ->capture_default_str();
    cmd->add_option("--shard", options->shard,
                    "Run the scans i, i+n, i+2n ... of the manifest (i/n); default: "
                    "SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set");
    return [options]() -> int {
        const BatchManifest manifest = ReadBatchManifest(options->manifest);
        BatchOptions batch = options->batch;
        batch.shard = ParseBatchShard(options->shard);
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
