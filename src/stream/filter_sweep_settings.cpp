#include "pipewall/stream/filter_sweep_settings.h"

#include "json/settings.h"
#include "pipewall/error.h"

namespace pipewall {
namespace detail {

// Outside an unnamed namespace: the settings visitors find Visit through their own namespace.
template <typename V>
void Visit(V& v, FilterSweepParams& p) {
    v.Field("synthetic", p.synthetic, "Synthetic frames");
    v.Field("repeats", p.repeats, "Timed runs per point (pipewall)");
    v.Field("no_pcl", p.no_pcl, "Skip PCL's implementations");
    v.Field("pcl_frames", p.pcl_frames,
            "Run PCL on the first N frames only (its outlier filters take seconds per frame); "
            "-1 = all");
}

}  // namespace detail

void FilterSweepParams::Validate() const {
    if (repeats < 1) {
        throw ConfigError("filter-sweep: repeats must be >= 1, got " + std::to_string(repeats));
    }
}

std::vector<SettingInfo> FilterSweepSettings() {
    return detail::DescribeSettings(FilterSweepParams{});
}

FilterSweepParams LoadFilterSweepParams(const std::string& path,
                                        const std::vector<std::string>& assignments) {
    const FilterSweepParams params =
        detail::ReadSettings<FilterSweepParams>("filter-sweep", path, assignments);
    detail::ValidateSettings(path, [&] { params.Validate(); });
    return params;
}

std::string FilterSweepParamsJson(const FilterSweepParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

}  // namespace pipewall
