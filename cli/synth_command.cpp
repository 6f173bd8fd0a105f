// `pipewall synth`: a synthetic exhumed pipe with analytic ground truth (scan, wall meshes, truth
// map, parameters) for accuracy tests.
#include <chrono>
#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall::cli {

Action AddSynthCommand(CLI::App& app) {
    CLI::App* cmd = app.add_subcommand(
        "synth", "Generate a synthetic pipe scan with analytic ground truth (all lengths mm)");
    auto params = std::make_shared<SynthParams>();
    auto out_dir = std::make_shared<std::string>();
    SynthParams& p = *params;
    cmd->add_option("-o,--output", *out_dir,
                    "Output directory (scan.ply, walls.ply, truth.exr, truth.png, synth.json)")
        ->required();
    cmd->add_option("--length", p.length, "Pipe length along x")->capture_default_str();
    cmd->add_option("--outer-radius", p.outer_radius, "Nominal outer radius")
        ->capture_default_str();
    cmd->add_option("--wall", p.wall, "Nominal wall thickness")->capture_default_str();
    cmd->add_option("--outer-pits", p.outer_pits, "Corrosion pits on the outer wall")
        ->capture_default_str();
    cmd->add_option("--inner-pits", p.inner_pits, "Corrosion pits on the inner wall")
        ->capture_default_str();
    cmd->add_option("--pit-depth-min", p.pit_depth_min, "Smallest pit depth")
        ->capture_default_str();
    cmd->add_option("--pit-depth-max", p.pit_depth_max, "Largest pit depth (clamped)")
        ->capture_default_str();
    cmd->add_option("--pit-width-min", p.pit_width_min, "Smallest pit width (support diameter)")
        ->capture_default_str();
    cmd->add_option("--pit-width-max", p.pit_width_max, "Largest pit width")->capture_default_str();
    cmd->add_option("--min-wall-fraction", p.min_wall_fraction,
                    "Thinnest wall as a fraction of the nominal wall")
        ->capture_default_str();
    cmd->add_option("--pit-min-curvature-radius", p.pit_min_curvature_radius,
                    "Smallest radius of curvature of a pit bottom (clamps depth; 0 = off)")
        ->capture_default_str();
    cmd->add_option("--ovality", p.ovality, "Ovality: radii scale by (1 + ovality cos 2theta)")
        ->capture_default_str();
    cmd->add_option("--noise", p.noise, "Scan noise sigma along the surface normal")
        ->capture_default_str();
    cmd->add_option("--points", p.points, "Total scan points, outliers included")
        ->capture_default_str();
    cmd->add_option("--density-ratio", p.density_ratio, "Max / min point density on the walls")
        ->capture_default_str();
    cmd->add_option("--end-outlier-clusters", p.end_outlier_clusters,
                    "Outlier clusters near the pipe ends")
        ->capture_default_str();
    cmd->add_option("--sparse-outliers", p.sparse_outliers,
                    "Fraction of points that are uniform outliers in the padded bounding box")
        ->capture_default_str();
    cmd->add_option("--holes", p.holes, "Holes (no data), alternating outer and inner wall")
        ->capture_default_str();
    cmd->add_option("--hole-radius-min", p.hole_radius_min, "Smallest hole radius")
        ->capture_default_str();
    cmd->add_option("--hole-radius-max", p.hole_radius_max, "Largest hole radius")
        ->capture_default_str();
    cmd->add_option("--seed", p.seed, "Random seed")->capture_default_str();
    cmd->add_option("--mesh-dx", p.mesh_dx, "Wall mesh axial step")->capture_default_str();
    cmd->add_option("--mesh-dtheta-deg", p.mesh_dtheta_deg, "Wall mesh angular step, degrees")
        ->capture_default_str();
    cmd->add_option("--map-dx", p.map_dx, "Truth map axial step")->capture_default_str();
    cmd->add_option("--map-dtheta-deg", p.map_dtheta_deg, "Truth map angular step, degrees")
        ->capture_default_str();
    cmd->add_option("--cluster-points-min", p.cluster_points_min, "Fewest points of a cluster")
        ->capture_default_str();
    cmd->add_option("--cluster-points-max", p.cluster_points_max, "Most points of a cluster")
        ->capture_default_str();
    cmd->add_option("--cluster-sigma-min", p.cluster_sigma_min, "Smallest cluster blob sigma")
        ->capture_default_str();
    cmd->add_option("--cluster-sigma-max", p.cluster_sigma_max, "Largest cluster blob sigma")
        ->capture_default_str();
    cmd->add_option("--cluster-wall-distance-min", p.cluster_wall_distance_min,
                    "Smallest distance of an off-wall cluster's centre from its wall")
        ->capture_default_str();
    cmd->add_option("--cluster-wall-distance-max", p.cluster_wall_distance_max,
                    "Largest distance of an off-wall cluster's centre from its wall")
        ->capture_default_str();
    cmd->add_option("--cluster-end-distance-min", p.cluster_end_distance_min,
                    "Smallest distance of a beyond-end cluster's centre beyond the end")
        ->capture_default_str();
    cmd->add_option("--cluster-end-distance-max", p.cluster_end_distance_max,
                    "Largest distance of a beyond-end cluster's centre beyond the end")
        ->capture_default_str();
    auto pose_axis = std::make_shared<std::vector<double>>();
    auto pose_translation = std::make_shared<std::vector<double>>();
    auto units = std::make_shared<std::string>("mm");
    cmd->add_option("--pose-axis", *pose_axis, "Scan pose: rotation axis ax,ay,az (default 0,0,1)")
        ->expected(3)
        ->delimiter(',');
    cmd->add_option("--pose-angle-deg", p.pose_angle_deg, "Scan pose: rotation angle, degrees")
        ->capture_default_str();
    cmd->add_option("--pose-translation", *pose_translation,
                    "Scan pose: translation tx,ty,tz in mm, applied after the rotation")
        ->expected(3)
        ->delimiter(',');
    cmd->add_option("--units", *units, "Length unit of the scan files: mm, cm, m or in")
        ->check(CLI::IsMember({"mm", "cm", "m", "in"}))
        ->capture_default_str();
    cmd->add_flag("--split-walls", p.split_walls,
                  "Also write the bore and the outside as separate scans (bore.ply, outside.ply)");

    return [params, out_dir, pose_axis, pose_translation, units]() -> int {
        if (!pose_axis->empty()) {
            params->pose_axis = Eigen::Vector3d((*pose_axis)[0], (*pose_axis)[1], (*pose_axis)[2]);
        }
        if (!pose_translation->empty()) {
            params->pose_translation = Eigen::Vector3d(
                (*pose_translation)[0], (*pose_translation)[1], (*pose_translation)[2]);
        }
        params->units = *ParseUnit(*units);
        using Clock = std::chrono::steady_clock;
        const auto seconds = [](Clock::time_point a, Clock::time_point b) {
            return std::chrono::duration<double>(b - a).count();
        };
        const Clock::time_point start = Clock::now();
        const SynthPipe pipe = GenerateSynthPipe(*params);
        const Clock::time_point generated = Clock::now();
        WriteSynthOutputs(pipe, *out_dir);
        const Clock::time_point written = Clock::now();
        std::cout << "synth: " << pipe.scan.cloud.size() << " points (" << pipe.scan.outer_points
                  << " outer, " << pipe.scan.inner_points << " inner, " << pipe.scan.cluster_points
                  << " in " << pipe.scan.clusters.size() << " clusters, " << pipe.scan.sparse_points
                  << " sparse), " << pipe.walls.triangles.size() << " wall triangles, "
                  << pipe.model.pits().size() << " pits, " << pipe.model.holes().size()
                  << " holes -> " << *out_dir << "\n"
                  << "synth: generated in " << seconds(start, generated) << " s, written in "
                  << seconds(generated, written) << " s\n";
        return 0;
    };
}

}  // namespace pipewall::cli
