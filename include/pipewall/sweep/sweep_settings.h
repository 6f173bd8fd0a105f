#pragma once

#include <string>
#include <vector>

#include "pipewall/settings.h"
#include "pipewall/sweep/sweep.h"

// `pipewall sweep`'s own settings in the grammar every command shares: the SweepParams fields its
// flags set (`--voxels`, `--truth`, `--crop-x`, `--crop-theta-deg`, `--map-dx`,
// `--map-dtheta-deg`), a settings file of them (`--sweep-config`, what `pipewall config sweep`
// prints) and `--set sweep.<key>=value` (SplitAssignments). The other fields (slice bounds, coverage, upsampling,
// RIMLS) come from the pipeline config, whose `--config` and `--set section.key=value` the
// command takes as `run` does.
namespace pipewall {

/// Every sweep setting (key, help, default), in the order of the struct.
std::vector<SettingInfo> SweepSettings();

/// The defaults, patched by the settings file at `path` (none when empty) and then by each
/// `key=value` of `assignments` in order (keys without `sweep.`); strict (an unknown key, a wrong
/// type or an invalid value throws ConfigError naming `sweep.<key>`, prefixed by the file when
/// there is one). The fields that are not settings keep their defaults.
SweepParams LoadSweepParams(const std::string& path, const std::vector<std::string>& assignments);

/// The settings of `params` as a JSON object (every key of SweepSettings()).
std::string SweepParamsJson(const SweepParams& params);

}  // namespace pipewall
