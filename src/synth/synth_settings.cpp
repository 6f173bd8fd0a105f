#include "pipewall/synth/synth_settings.h"

#include "json/settings.h"
#include "synth/detail/params_json.h"

namespace pipewall {
namespace detail {

// Outside an unnamed namespace: the settings visitors find Visit through their own namespace.
template <typename V>
void Visit(V& v, SynthParams& p) {
    v.Field("length", p.length, "Pipe length along x");
    v.Field("outer_radius", p.outer_radius, "Nominal outer radius");
    v.Field("wall", p.wall, "Nominal wall thickness");
    v.Field("outer_pits", p.outer_pits, "Corrosion pits on the outer wall");
    v.Field("inner_pits", p.inner_pits, "Corrosion pits on the inner wall");
    v.Field("pit_depth_min", p.pit_depth_min, "Smallest pit depth");
    v.Field("pit_depth_max", p.pit_depth_max, "Largest pit depth (clamped)");
    v.Field("pit_width_min", p.pit_width_min, "Smallest pit width (support diameter)");
    v.Field("pit_width_max", p.pit_width_max, "Largest pit width");
    v.Field("min_wall_fraction", p.min_wall_fraction,
            "Thinnest wall as a fraction of the nominal wall");
    v.Field("pit_min_curvature_radius", p.pit_min_curvature_radius,
            "Smallest radius of curvature of a pit bottom (clamps depth; 0 = off)");
    v.Field("ovality", p.ovality, "Ovality: radii scale by (1 + ovality cos 2theta)");
    v.Field("noise", p.noise, "Scan noise sigma along the surface normal");
    v.Field("points", p.points, "Total scan points, outliers included");
    v.Field("density_ratio", p.density_ratio, "Max / min point density on the walls");
    v.Field("end_outlier_clusters", p.end_outlier_clusters, "Outlier clusters near the pipe ends");
    v.Field("cluster_points_min", p.cluster_points_min, "Fewest points of a cluster");
    v.Field("cluster_points_max", p.cluster_points_max, "Most points of a cluster");
    v.Field("cluster_sigma_min", p.cluster_sigma_min, "Smallest cluster blob sigma");
    v.Field("cluster_sigma_max", p.cluster_sigma_max, "Largest cluster blob sigma");
    v.Field("cluster_wall_distance_min", p.cluster_wall_distance_min,
            "Smallest distance of an off-wall cluster's centre from its wall");
    v.Field("cluster_wall_distance_max", p.cluster_wall_distance_max,
            "Largest distance of an off-wall cluster's centre from its wall");
    v.Field("cluster_end_distance_min", p.cluster_end_distance_min,
            "Smallest distance of a beyond-end cluster's centre beyond the end");
    v.Field("cluster_end_distance_max", p.cluster_end_distance_max,
            "Largest distance of a beyond-end cluster's centre beyond the end");
    v.Field("sparse_outliers", p.sparse_outliers,
            "Fraction of points that are uniform outliers in the padded bounding box");
    v.Field("holes", p.holes, "Holes (no data), alternating outer and inner wall");
    v.Field("hole_radius_min", p.hole_radius_min, "Smallest hole radius");
    v.Field("hole_radius_max", p.hole_radius_max, "Largest hole radius");
    v.Field("seed", p.seed, "Random seed");
    v.Field("mesh_dx", p.mesh_dx, "Wall mesh axial step");
    v.Field("mesh_dtheta_deg", p.mesh_dtheta_deg, "Wall mesh angular step, degrees");
    v.Field("map_dx", p.map_dx, "Truth map axial step");
    v.Field("map_dtheta_deg", p.map_dtheta_deg, "Truth map angular step, degrees");
    v.Field("pose_axis", p.pose_axis, "Scan pose: rotation axis ax,ay,az");
    v.Field("pose_angle_deg", p.pose_angle_deg, "Scan pose: rotation angle, degrees");
    v.Field("pose_translation", p.pose_translation,
            "Scan pose: translation tx,ty,tz in mm, applied after the rotation");
    v.Field("units", p.units, "Length unit of the scan files: mm, cm, m or in");
    v.Field("split_walls", p.split_walls,
            "Also write the bore and the outside as separate scans (bore.ply, outside.ply)");
}

nlohmann::json SynthParamsToJson(const SynthParams& params) { return SettingsToJson(params); }

}  // namespace detail

std::vector<SettingInfo> SynthSettings() { return detail::DescribeSettings(SynthParams{}); }

SynthParams LoadSynthParams(const std::string& path, const std::vector<std::string>& assignments) {
    const SynthParams params = detail::ReadSettings<SynthParams>("synth", path, assignments);
    detail::ValidateSettings(path, [&] { params.Validate(); });
    return params;
}

std::string SynthParamsJson(const SynthParams& params) {
    return detail::SynthParamsToJson(params).dump(2);
}

}  // namespace pipewall
