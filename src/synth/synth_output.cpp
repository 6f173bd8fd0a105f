#include <filesystem>

#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall {

void WriteSynthOutputs(const SynthPipe& pipe, const std::string& out_dir) {
    std::error_code error;
    std::filesystem::create_directories(out_dir, error);
    if (error) throw IoError(out_dir + ": cannot create output directory: " + error.message());
    const auto path = [&](const char* name) {
        return (std::filesystem::path(out_dir) / name).string();
    };
    OutputTransaction transaction;
    transaction.Stage(path("scan.ply"),
                      [&](const std::string& tmp) { WritePointCloud(tmp, pipe.scan.cloud); });
    transaction.Stage(path("walls.ply"),
                      [&](const std::string& tmp) { WriteMesh(tmp, pipe.walls); });
    transaction.Stage(path("truth.exr"),
                      [&](const std::string& tmp) { WriteThicknessExr(tmp, pipe.truth); });
    transaction.Stage(path("truth.png"), [&](const std::string& tmp) {
        MapImageOptions options;
        options.label = "true thickness [mm]";
        WriteMapPng(tmp, pipe.truth.grid, pipe.truth.thickness, {}, options);
    });
    transaction.StageText(path("synth.json"), SynthReportJson(pipe));
    transaction.Commit();
}

}  // namespace pipewall
