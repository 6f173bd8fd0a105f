#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/error.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/sweep/sweep.h"
#include "pipewall/sweep/sweep_settings.h"
#include "progress.h"
#include "setting_flags.h"

namespace pipewall::cli {

namespace {

// One line per octree row, then where the files went.
void PrintSweepTable(const SweepResult& result, const SweepOutputs& files) {
    std::printf("%6s  %-9s %10s %10s %10s %10s %9s %9s %9s\n", "v [mm]", "cloud", "rays", "leaves",
                "Voxel[2]", "zero", "coverage", result.has_truth ? "rmse-tr" : "rmse-mesh",
                "mesh-tr");
    for (const SweepRow& row : result.rows) {
        double mesh_truth = NAN;
        for (const SweepMeshRow& m : result.mesh) {
            if (m.voxel_resolution == row.voxel_resolution) mesh_truth = m.vs_truth.rmse;
        }
        std::printf("%6.2f  %-9s %10zu %10zu %10zu %10zu %8.1f%% %9.3f %9.3f\n",
                    row.voxel_resolution, SweepCloudName(row.cloud), row.octree.rays,
                    row.octree.leaf_count, row.octree.voxel2_count, row.octree.zero_count,
                    row.coverage * 100.0, result.has_truth ? row.vs_truth.rmse : row.vs_mesh.rmse,
                    result.has_truth ? mesh_truth : NAN);
    }
    std::cout << "table:   " << files.csv << "\nsummary: " << files.json << "\nfigures:";
    for (const std::string& figure : files.figures) std::cout << "\n  " << figure;
    std::cout << "\n";
}

}  // namespace

Action AddSweepCommand(CLI::App& app) {
    struct Options {
        std::vector<std::string> inputs;
        std::string output_dir;
        std::string config_path;
        std::string sweep_config_path;
        std::vector<std::string> overrides;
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
    sweep
        ->add_option("--sweep-config", options->sweep_config_path,
                     "Sweep settings JSON (the keys `pipewall config sweep` prints; flags and "
                     "--set sweep.<key>=value apply on top)")
        ->check(CLI::ExistingFile);
    sweep->add_option("--set", options->overrides,
                      "Set a key: section.key=value of the pipeline config, or sweep.<key>=value "
                      "of the sweep's (repeatable; sweep keys after the flags)");
    auto flags = std::make_shared<SettingFlags>(*sweep, SweepSettings());
    flags->Option("truth")->check(CLI::ExistingFile);

    return [options, flags]() -> int {
        const SplitSettingAssignments set = SplitAssignments(options->overrides, "sweep.");
        const PipelineConfig config = LoadPipelineConfig(options->config_path, set.others);
        std::vector<std::string> assignments = flags->Assignments();
        assignments.insert(assignments.end(), set.own.begin(), set.own.end());
        SweepParams params = LoadSweepParams(options->sweep_config_path, assignments);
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
        PrintSweepTable(result, files);
        return 0;
    };
}

}  // namespace pipewall::cli
