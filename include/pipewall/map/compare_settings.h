#pragma once

#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "pipewall/settings.h"

// `pipewall compare`'s settings in the grammar every command shares: its QA limits as a JSON
// object (`--config`, what `pipewall config compare` prints), `--set key=value` and one flag per
// key (`--max-rmse` for `max_rmse`). Its maps A and B and its output folder stay on its command
// line.
namespace pipewall {

/// The QA limits a map comparison is held to: past one, `compare` exits 3. Unset (NaN, nullopt;
/// null in JSON) = not checked. They apply to two maps, not to a map against a point cloud.
struct CompareParams {
    /// Largest RMSE of B − A, mm (>= 0).
    double max_rmse = std::numeric_limits<double>::quiet_NaN();
    /// Largest |B − A|, mm (>= 0).
    double max_abs = std::numeric_limits<double>::quiet_NaN();
    /// Most pixels measured in A (outside its holes) but missing in B.
    std::optional<std::size_t> max_missing;

    /// Throws ConfigError `compare: <key> ..., got <value>`.
    void Validate() const;
};

/// Every CompareParams field as a setting (key, help, default).
std::vector<SettingInfo> CompareSettings();

/// The defaults, patched by the settings file at `path` (none when empty) and then by each
/// `key=value` of `assignments` in order; strict (an unknown key, a wrong type or an invalid value
/// throws ConfigError naming `compare.<key>`, prefixed by the file when there is one).
CompareParams LoadCompareParams(const std::string& path,
                                const std::vector<std::string>& assignments);

/// `params` as the JSON settings object.
std::string CompareParamsJson(const CompareParams& params);

}  // namespace pipewall
