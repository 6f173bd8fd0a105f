#pragma once

#include <nlohmann/json.hpp>

#include "pipewall/synth/synth_pipe.h"

namespace pipewall::detail {

/// `params` as the JSON settings object: every key of SynthSettings().
nlohmann::json SynthParamsToJson(const SynthParams& params);

}  // namespace pipewall::detail
