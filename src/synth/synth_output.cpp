#include <cmath>
#include <filesystem>

#include "pipewall/io/atomic_file.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall {
namespace {

// Each point's side of the pipe: bore (true) or outside, by the point order of SynthScan.
std::vector<bool> BoreSide(const SynthPipe& pipe) {
    const SynthScan& scan = pipe.scan;
    const double mid_radius =
        0.5 * (pipe.model.NominalRadius(Wall::kInner) + pipe.model.NominalRadius(Wall::kOuter));
    std::vector<bool> bore(scan.cloud.size(), false);
    std::size_t i = std::size_t(scan.outer_points);
    for (; i < std::size_t(scan.outer_points + scan.inner_points); ++i) bore[i] = true;
    for (const SynthCluster& cluster : scan.clusters) {
        const double r = std::hypot(cluster.centre.y(), cluster.centre.z());
        const bool inside = cluster.kind == ClusterKind::kOffInnerWall ||
                            (cluster.kind == ClusterKind::kBeyondEnd && r < mid_radius);
        for (std::int64_t k = 0; k < cluster.count; ++k, ++i) bore[i] = inside;
    }
    for (; i < bore.size(); ++i) {
        const Eigen::Vector3f& p = scan.cloud.points[i];
        bore[i] = std::hypot(p.y(), p.z()) < mid_radius;
    }
    return bore;
}

}  // namespace

PlacedPointCloud PosedScan(const SynthPipe& pipe, ScanPart part) {
    const Eigen::Matrix4d pose = pipe.params.PoseMatrix();
    const std::vector<bool> bore = part == ScanPart::kAll ? std::vector<bool>{} : BoreSide(pipe);
    PlacedPointCloud placed;
    bool first = true;
    for (std::size_t i = 0; i < pipe.scan.cloud.size(); ++i) {
        if (part != ScanPart::kAll && bore[i] != (part == ScanPart::kBore)) continue;
        const Eigen::Vector3d p =
            pose.topLeftCorner<3, 3>() * pipe.scan.cloud.points[i].cast<double>() +
            pose.topRightCorner<3, 1>();
        if (first) placed.origin = p;
        first = false;
        placed.cloud.points.push_back((p - placed.origin).cast<float>());
    }
    return placed;
}

void WriteSynthOutputs(const SynthPipe& pipe, const std::string& out_dir) {
    CreateOutputDirectory(out_dir);
    const auto path = [&](const char* name) {
        return (std::filesystem::path(out_dir) / name).string();
    };
    OutputTransaction transaction;
    const auto stage_scan = [&](const char* name, ScanPart part) {
        transaction.Stage(path(name), [&, part](const std::string& tmp) {
            if (pipe.params.Posed() || part != ScanPart::kAll) {
                WritePlacedPointCloud(tmp, PosedScan(pipe, part));
            } else {
                WritePointCloud(tmp, pipe.scan.cloud);
            }
        });
    };
    stage_scan("scan.ply", ScanPart::kAll);
    if (pipe.params.split_walls) {
        stage_scan("bore.ply", ScanPart::kBore);
        stage_scan("outside.ply", ScanPart::kOutside);
    }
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
