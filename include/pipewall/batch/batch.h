#pragma once

#include <cstddef>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace pipewall {

// Batch processing of a campaign's scans: one `pipewall run` per scan in its own process (a crash
// or a corrupt file costs that scan only), several at a time within a memory budget, each scan's
// outputs committed as a whole, so that a rerun after any interruption redoes only what was not
// committed. Shards split a manifest over the tasks of a Slurm job array.

/// One scan of a manifest.
struct BatchScan {
    /// Names the scan's output folder: letters, digits, '.', '_' and '-'; unique in the manifest.
    std::string id;
    /// One point cloud or mesh with both walls, or the bore and the outside (absolute paths).
    std::vector<std::string> inputs;
    /// Optional analytic or reference thickness map (EXR on the run's grid) to score against.
    std::string truth;
    /// Per-scan `key=value` overrides, applied after the batch's shared ones.
    std::vector<std::string> overrides;
};

struct BatchManifest {
    std::string path;
    std::vector<BatchScan> scans;
};

/// Reads a manifest by extension. `.csv`: a header row naming the columns `id`, `scan` (required),
/// `outside`, `truth`, `set` (optional; `set` holds overrides separated by ';'), one scan a row,
/// RFC 4180 quoting. `.json`: {"scans": [{"id": ..., "inputs": [...], "truth": ..., "set": [...]}]}.
/// Relative paths are taken from the manifest's folder. Throws ConfigError naming the manifest and
/// the row or entry on a malformed file, a missing column, a bad or duplicate id, or an input
/// count other than 1 or 2; IoError when it cannot be read.
BatchManifest ReadBatchManifest(const std::string& path);

/// Which part of a manifest a task runs: the scans whose position p has p mod count == index.
struct BatchShard {
    int index = 0;
    int count = 1;
};

/// `i/n` (0 <= i < n) or, when `text` is empty, SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT
/// from the environment (nullopt when neither is set). Throws ConfigError on a malformed value.
std::optional<BatchShard> ParseBatchShard(const std::string& text);

struct BatchOptions {
    std::string output_dir;
    /// The shared pipeline config file (empty = defaults) and overrides, as for `pipewall run`.
    std::string config_path;
    std::vector<std::string> overrides;
    /// The `pipewall` executable each scan runs in.
    std::string executable;
    /// Scans run at once, >= 1.
    int jobs = 1;
    /// Memory the running scans' estimated peaks may add up to, GiB; 0 = 80 % of the memory the
    /// machine has available when the batch starts. A scan estimated above it is refused.
    double memory_gib = 0.0;
    std::optional<BatchShard> shard;
    /// Called about twice a second with one line of progress (scans done, running stages, ETA).
    std::function<void(const std::string& line)> progress;
};

/// What happened to one scan.
struct BatchScanResult {
    std::string id;
    /// "done" (run now), "skipped" (committed by an earlier run with the same inputs, config and
    /// version), "failed".
    std::string status;
    std::string error;  ///< the run's error line, or why it was not run
    /// The map's figures (NaN for a failed scan): measured share of its pixels, minimum and most
    /// common thickness, and the deepest pit (nominal − minimum), mm.
    double coverage = std::numeric_limits<double>::quiet_NaN();
    double min_thickness = std::numeric_limits<double>::quiet_NaN();
    double nominal_thickness = std::numeric_limits<double>::quiet_NaN();
    double deepest_pit = std::numeric_limits<double>::quiet_NaN();
    std::optional<double> rmse;  ///< against the truth map, mm
    double seconds = 0.0;
    double peak_gib = 0.0;       ///< measured peak memory of the scan's process
    double estimated_gib = 0.0;  ///< the estimate the scheduler used
    std::string input_hash;      ///< of all inputs, in order
    std::string config_hash;
    std::string outputs;  ///< the committed output folder, relative to the batch's; empty if none
};

struct BatchReport {
    std::vector<BatchScanResult> scans;
    std::size_t succeeded = 0;  ///< done or skipped
    std::size_t failed = 0;
    std::string summary_json;   ///< paths of the summary written
    std::string summary_csv;
    std::string summary_html;
    bool interrupted = false;   ///< SIGINT/SIGTERM: running scans stopped, nothing half-committed
};

/// Runs the manifest's scans (those of `options.shard`) into `output_dir`/scans/<id>, staged in
/// `output_dir`/.staging and renamed into place only when complete (files and folders fsynced
/// first), skipping scans committed with the same input hash, config hash and version. Writes
/// `batch_summary.{json,csv,html}`, or `batch_summary.shard-<i>-of-<n>.json` for a shard. On SIGINT
/// or SIGTERM the running scans are stopped and their staging removed. Throws ConfigError for bad
/// options or a shared config that does not load.
BatchReport RunBatch(const BatchManifest& manifest, const BatchOptions& options);

/// Merges the shard summaries in `output_dir` into `batch_summary.{json,csv,html}`. Throws
/// InputError when a shard's summary is missing (naming it) or they disagree on the manifest.
BatchReport CollectBatch(const std::string& output_dir);

/// Peak memory of one scan's run estimated from its inputs' point counts (vertices for meshes),
/// GiB: a line through measured runs of the default pipeline (benchmarks/results/batch.md).
double EstimateRunMemoryGib(const std::vector<std::string>& inputs);

}  // namespace pipewall
