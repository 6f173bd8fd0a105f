#include "pipewall/batch/batch_settings.h"

#include <cmath>

#include "core/format.h"
#include "json/settings.h"
#include "pipewall/batch/batch.h"
#include "pipewall/error.h"

namespace pipewall {
namespace detail {

// Outside an unnamed namespace: the settings visitors find Visit through their own namespace.
template <typename V>
void Visit(V& v, BatchParams& p) {
    v.Field("jobs", p.jobs, "Scans run at once");
    v.Field("memory_gib", p.memory_gib,
            "Memory budget for the running scans' estimated peaks, GiB (0 = 80 % of the "
            "available memory)");
    v.Field("shard", p.shard,
            "Run the scans i, i+n, i+2n ... of the manifest (i/n); default: "
            "SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set");
}

}  // namespace detail

void BatchParams::Validate() const {
    if (jobs < 1) throw ConfigError("batch: jobs must be >= 1, got " + std::to_string(jobs));
    if (!(memory_gib >= 0.0) || !std::isfinite(memory_gib)) {
        throw ConfigError(
            "batch: memory_gib must be finite and >= 0 (0 = 80 % of the available memory), got " +
            detail::FormatNumber(memory_gib));
    }
    if (!shard.empty()) ParseBatchShard(shard);
}

std::vector<SettingInfo> BatchSettings() { return detail::DescribeSettings(BatchParams{}); }

BatchParams LoadBatchParams(const std::string& path, const std::vector<std::string>& assignments) {
    const BatchParams params = detail::ReadSettings<BatchParams>("batch", path, assignments);
    detail::ValidateSettings(path, [&] { params.Validate(); });
    return params;
}

std::string BatchParamsJson(const BatchParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

}  // namespace pipewall
