#pragma once

#include <string>
#include <vector>

#include "pipewall/settings.h"

// `pipewall filter-sweep`'s settings in the grammar every command shares: a JSON object of the
// FilterSweepParams keys (`--config`, what `pipewall config filter-sweep` prints), `--set
// key=value` and one flag per key (`--no-pcl` for `no_pcl`). Its frame files and output folder stay
// on its command line.
namespace pipewall {

/// How paper 2's filter evaluation runs: which frames besides the files, how often each point is
/// timed, and whether PCL's implementations run beside pipewall's.
struct FilterSweepParams {
    int synthetic = 1;    ///< synthetic frames swept after the frame files
    int repeats = 3;      ///< timed runs per point of pipewall's filters (>= 1; PCL's run once)
    bool no_pcl = false;  ///< skip PCL's implementations
    int pcl_frames = -1;  ///< PCL runs on the first pcl_frames frames only; < 0 = all

    /// Throws ConfigError `filter-sweep: <key> ..., got <value>`.
    void Validate() const;
};

/// Every FilterSweepParams field as a setting (key, help, default).
std::vector<SettingInfo> FilterSweepSettings();

/// The defaults, patched by the settings file at `path` (none when empty) and then by each
/// `key=value` of `assignments` in order; strict (an unknown key, a wrong type or an invalid
/// value throws ConfigError naming `filter-sweep.<key>`, prefixed by the file when there is one).
FilterSweepParams LoadFilterSweepParams(const std::string& path,
                                        const std::vector<std::string>& assignments);

/// `params` as the JSON settings object.
std::string FilterSweepParamsJson(const FilterSweepParams& params);

}  // namespace pipewall
