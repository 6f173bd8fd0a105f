#include "pipewall/sweep/sweep_settings.h"

#include "json/settings.h"

namespace pipewall {
namespace detail {

// Outside an unnamed namespace: the settings visitors find Visit through their own namespace.
template <typename V>
void Visit(V& v, SweepParams& p) {
    v.Field("voxels", p.voxels, "Voxel resolutions v, mm, swept in this order");
    v.Field("truth", p.truth, "Truth thickness map (truth.exr of pipewall synth); empty = none");
    v.Optional("crop_x", p.crop_x,
               "Fig. 10 window along x: min,max in mm (default: the whole map)");
    v.Field("crop_theta_deg", p.crop_theta_deg, "Fig. 10 window in theta: min,max in degrees");
    v.Optional("map_dx", p.map_dx,
               "Fixed axial map step, mm, with map_dtheta_deg (default: v/2 for each v)");
    v.Optional("map_dtheta_deg", p.map_dtheta_deg, "Fixed angular map step, degrees, with map_dx");
}

}  // namespace detail

std::vector<SettingInfo> SweepSettings() { return detail::DescribeSettings(SweepParams{}); }

SweepParams LoadSweepParams(const std::string& path, const std::vector<std::string>& assignments) {
    const SweepParams params = detail::ReadSettings<SweepParams>("sweep", path, assignments);
    detail::ValidateSettings(path, [&] { params.Validate(); });
    return params;
}

std::string SweepParamsJson(const SweepParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

}  // namespace pipewall
