// `pipewall synth`: a synthetic exhumed pipe with analytic ground truth (scan, wall meshes, truth
// map, parameters) for accuracy tests.
#include <chrono>
#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/synth/synth_pipe.h"
#include "pipewall/synth/synth_settings.h"
#include "setting_flags.h"

namespace pipewall::cli {

Action AddSynthCommand(CLI::App& app) {
    CLI::App* cmd = app.add_subcommand(
        "synth", "Generate a synthetic pipe scan with analytic ground truth (all lengths mm)");
    auto output = std::make_shared<std::string>();
    cmd->add_option("-o,--output", *output,
                    "Output directory (scan.ply, walls.ply, truth.exr, truth.png, synth.json)")
        ->required();
    auto settings = std::make_shared<CommandSettings>(
        *cmd, SynthSettings(), "Synth settings JSON (the keys of synth.json's params)");

    return [output, settings]() -> int {
        const SynthParams params = LoadSynthParams(settings->file(), settings->Assignments());
        const std::string& out_dir = *output;
        using Clock = std::chrono::steady_clock;
        const auto seconds = [](Clock::time_point a, Clock::time_point b) {
            return std::chrono::duration<double>(b - a).count();
        };
        const Clock::time_point start = Clock::now();
        const SynthPipe pipe = GenerateSynthPipe(params);
        const Clock::time_point generated = Clock::now();
        WriteSynthOutputs(pipe, out_dir);
        const Clock::time_point written = Clock::now();
        std::cout << "synth: " << pipe.scan.cloud.size() << " points (" << pipe.scan.outer_points
                  << " outer, " << pipe.scan.inner_points << " inner, " << pipe.scan.cluster_points
                  << " in " << pipe.scan.clusters.size() << " clusters, " << pipe.scan.sparse_points
                  << " sparse), " << pipe.walls.triangles.size() << " wall triangles, "
                  << pipe.model.pits().size() << " pits, " << pipe.model.holes().size()
                  << " holes -> " << out_dir << "\n"
                  << "synth: generated in " << seconds(start, generated) << " s, written in "
                  << seconds(generated, written) << " s\n";
        return 0;
    };
}

}  // namespace pipewall::cli
