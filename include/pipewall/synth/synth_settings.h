#pragma once

#include <string>
#include <vector>

#include "pipewall/settings.h"
#include "pipewall/synth/synth_pipe.h"

// `pipewall synth`'s settings in the grammar every command shares: a JSON object whose keys are
// the SynthParams field names (the `params` of synth.json), `--set key=value`, and one command-line
// flag per key (`--pit-depth-min` for `pit_depth_min`).
namespace pipewall {

/// Every SynthParams field as a setting (key, help, default), in the order of the struct.
std::vector<SettingInfo> SynthSettings();

/// The defaults, patched by the settings file at `path` (none when empty) and then by each
/// `key=value` of `assignments` in order; strict (an unknown key, a wrong type or an invalid
/// value throws ConfigError naming `synth.<key>`, prefixed by the file when there is one).
SynthParams LoadSynthParams(const std::string& path, const std::vector<std::string>& assignments);

/// `params` as the JSON settings object (every key; what synth.json records as `params`).
std::string SynthParamsJson(const SynthParams& params);

}  // namespace pipewall
