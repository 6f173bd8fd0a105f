#pragma once

#include <string>
#include <vector>

#include "pipewall/settings.h"

// `pipewall batch`'s own settings in the grammar every command shares: the flags `--jobs`,
// `--memory-gib` and `--shard`, a settings file of them (`--batch-config`, what `pipewall config
// batch` prints) and `--set batch.<key>=value` (SplitAssignments). The batch's `--config` and
// `--set section.key=value` stay the pipeline config every scan runs with, as for `run`; the
// manifest and the output folder stay on its command line.
namespace pipewall {

/// How a batch schedules its scans.
struct BatchParams {
    /// Scans run at once, >= 1.
    int jobs = 1;
    /// Memory the running scans' estimated peaks may add up to, GiB, >= 0; 0 = 80 % of the memory
    /// the machine has available when the batch starts.
    double memory_gib = 0.0;
    /// The part of the manifest to run, `i/n` (ParseBatchShard); empty = SLURM_ARRAY_TASK_ID /
    /// SLURM_ARRAY_TASK_COUNT when set, else the whole manifest.
    std::string shard;

    /// Throws ConfigError `batch: <key> ..., got <value>` (the environment is not read).
    void Validate() const;
};

/// Every BatchParams field as a setting (key, help, default).
std::vector<SettingInfo> BatchSettings();

/// The defaults, patched by the settings file at `path` (none when empty) and then by each
/// `key=value` of `assignments` in order (keys without `batch.`); strict (an unknown key, a wrong
/// type or an invalid value throws ConfigError naming `batch.<key>`, prefixed by the file when
/// there is one).
BatchParams LoadBatchParams(const std::string& path, const std::vector<std::string>& assignments);

/// `params` as the JSON settings object.
std::string BatchParamsJson(const BatchParams& params);

}  // namespace pipewall
