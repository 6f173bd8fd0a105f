#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/error.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/sweep/sweep.h"
#include "progress.h"

namespace pipewall::cli {

Action AddSweepCommand(CLI::App& app) {
    struct Options {
        std::vector<std::string> inputs;
        std::string output_dir;
        std::string config_path;
        std::vector<std::string> overrides;
        std::vector<double> voxels;
        std::string truth;
        std::vector<double> crop_x;
        std::vector<double> crop_theta_deg;
        double map_dx = 0.0;
        double map_dtheta_deg = 0.0;
    };
    auto options = std::make_shared<Options>();
    CLI::App* sweep = app.add_subcommand(
        "sweep",
        "Octree voxel-resolution sweep of the paper (Figs. 6-8, 10): raw and upsampled clouds "
        "against the exact mesh map (sweep.csv/.json, figures)");
    sweep
        ->add_option("inputs", options->inputs,
                     "One point cloud (raw and upsampled sweeps), one mesh holding both walls, "
                     "or two meshes (inner outer; upsampled sweep only)")
        ->required()
        ->expected(1, 2)
        ->check(CLI::ExistingFile);
    sweep->add_option("-o,--output", options->output_dir, "Output directory")->required();
    sweep->add_option("--config", options->config_path, "Pipeline JSON (filters, reconstruction)")
        ->check(CLI::ExistingFile);
    sweep->add_option("--set", options->overrides, "Override a config key: key=value (repeatable)");
    sweep->add_option("--voxels", options->voxels, "Voxel resolutions, mm (default 3,2.5,...,0.6)")
        ->delimiter(',');
    sweep
        ->add_option("--truth", options->truth, "Truth thickness map (truth.exr of pipewall synth)")
        ->check(CLI::ExistingFile);
    sweep->add_option("--crop-x", options->crop_x, "Fig. 10 window along x: min,max in mm")
        ->delimiter(',')
        ->expected(2);
    sweep
        ->add_option("--crop-theta-deg", options->crop_theta_deg,
                     "Fig. 10 window in theta: min,max in degrees (default 126,234)")
        ->delimiter(',')
        ->expected(2);
    CLI::Option* dx = sweep->add_option("--map-dx", options->map_dx,
                                        "Fixed axial map step, mm (instead of v/2 for each v)");
    CLI::Option* dtheta = sweep->add_option("--map-dtheta-deg", options->map_dtheta_deg,
                                            "Fixed angular map step, degrees");
    dx->needs(dtheta);
    dtheta->needs(dx);

    return [options]() -> int {
        const PipelineConfig config = LoadPipelineConfig(options->config_path, options->overrides);
        SweepParams params;
        if (!options->voxels.empty()) params.voxel_resolutions = options->voxels;
        params.truth_map = options->truth;
        if (options->crop_x.size() == 2) {
            params.crop_x_min = options->crop_x[0];
            params.crop_x_max = options->crop_x[1];
        }
        if (options->crop_theta_deg.size() == 2) {
            params.crop_theta_min_deg = options->crop_theta_deg[0];
            params.crop_theta_max_deg = options->crop_theta_deg[1];
        }
        if (options->map_dx > 0.0 || options->map_dtheta_deg > 0.0) {
            params.nyquist_grid = false;
            params.map_dx = options->map_dx;
            params.map_dtheta_deg = options->map_dtheta_deg;
        }
        params.x_min = config.map.x_min;
        params.x_max = config.map.x_max;
        params.coverage = config.coverage.params;
        params.mask_mesh_coverage = config.coverage.enabled;
        params.upsampling = config.upsampling;
        params.rimls = config.reconstruction.rimls;
        params.Validate();  // before the long wall preparation

        SweepResult result;
        {
            TerminalProgress progress;
            const auto report = [&progress](const std::string& stage, double fraction) {
                progress(stage, fraction);
            };
            const PreparedWalls walls = PrepareWalls(config, options->inputs, report);
            result = RunSweep(walls, params, report);
        }
        const SweepOutputs files = WriteSweepOutputs(result, options->output_dir);

        std::printf("%6s  %-9s %10s %10s %10s %10s %9s %9s %9s\n", "v [mm]", "cloud", "rays",
                    "leaves", "Voxel[2]", "zero", "coverage",
                    result.has_truth ? "rmse-tr" : "rmse-mesh", "mesh-tr");
        for (const SweepRow& row : result.rows) {
            double mesh_truth = NAN;
            for (const SweepMeshRow& m : result.mesh) {
                if (m.voxel_resolution == row.voxel_resolution) mesh_truth = m.vs_truth.rmse;
            }
            std::printf("%6.2f  %-9s %10zu %10zu %10zu %10zu %8.1f%% %9.3f %9.3f\n",
                        row.voxel_resolution, SweepCloudName(row.cloud), row.octree.rays,
                        row.octree.leaf_count, row.octree.voxel2_count, row.octree.zero_count,
                        row.coverage * 100.0,
                        result.has_truth ? row.vs_truth.rmse : row.vs_mesh.rmse,
                        result.has_truth ? mesh_truth : NAN);
        }
        std::cout << "table:   " << files.csv << "\nsummary: " << files.json << "\nfigures:";
        for (const std::string& figure : files.figures) std::cout << "\n  " << figure;
        std::cout << "\n";
        return 0;
    };
}

}  // namespace pipewall::cli
