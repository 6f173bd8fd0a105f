#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "pipewall/pipeline/pipeline.h"

namespace pipewall::detail {

/// The config as a JSON tree with every key present (null = derived from the data).
nlohmann::json ToJson(const PipelineConfig& config);

/// Strict parse: unknown keys, renamed keys and wrong types throw ConfigError prefixed with
/// `source`.
PipelineConfig FromJson(const nlohmann::json& root, const std::string& source);

}  // namespace pipewall::detail
