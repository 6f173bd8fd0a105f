#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "json/report_json.h"
#include "pipewall/synth/synth_pipe.h"
#include "pipewall/version.h"
#include "synth/detail/params_json.h"

namespace pipewall {
namespace {

using nlohmann::json;

const char* WallName(Wall wall) { return wall == Wall::kOuter ? "outer" : "inner"; }

const char* ClusterKindName(ClusterKind kind) {
    switch (kind) {
        case ClusterKind::kBeyondEnd:
            return "beyond_end";
        case ClusterKind::kOffOuterWall:
            return "off_outer_wall";
        case ClusterKind::kOffInnerWall:
            return "off_inner_wall";
    }
    return "unknown";
}

json MatrixJson(const Eigen::Matrix4d& m) {
    json rows = json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
    return rows;
}

json Vec(const Eigen::Vector3f& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

std::string SynthReportJson(const SynthPipe& pipe) {
    const PipeModel& model = pipe.model;
    json pits = json::array();
    for (const SynthPit& pit : model.pits()) {
        pits.push_back({{"wall", WallName(pit.wall)},
                        {"x", pit.x},
                        {"theta", pit.theta},
                        {"theta_deg", pit.theta * 180.0 / M_PI},
                        {"depth", pit.depth},
                        {"width", pit.width}});
    }
    json holes = json::array();
    for (const SynthHole& hole : model.holes()) {
        holes.push_back({{"wall", WallName(hole.wall)},
                         {"x", hole.x},
                         {"theta", hole.theta},
                         {"theta_deg", hole.theta * 180.0 / M_PI},
                         {"radius", hole.radius},
                         {"diameter", 2.0 * hole.radius}});
    }
    json clusters = json::array();
    for (const SynthCluster& c : pipe.scan.clusters) {
        clusters.push_back({{"kind", ClusterKindName(c.kind)},
                            {"centre", {c.centre.x(), c.centre.y(), c.centre.z()}},
                            {"sigma", c.sigma},
                            {"count", c.count}});
    }
    const SynthScan& scan = pipe.scan;
    const MapStats stats = ComputeMapStats(pipe.truth);
    std::size_t hole_pixels = 0;
    for (std::uint8_t h : pipe.truth.hole_mask) hole_pixels += h;
    json truth = detail::MapGridToJson(pipe.truth.grid);
    truth["thickness_min"] = stats.min;
    truth["thickness_mean"] = stats.mean;
    truth["thickness_max"] = stats.max;
    truth["hole_pixels"] = hole_pixels;
    const json report = {
        {"pipewall_version", kVersion},
        {"units", "mm"},
        {"model",
         "R_o = (R_o0 - P_o)(1 + ovality cos 2theta), R_i = (R_i0 + P_i)(1 + ovality cos 2theta);"
         " pit = depth (1 - (s/h)^2)^3, h = width/2, s = surface distance on the nominal radius"},
        {"params", detail::SynthParamsToJson(pipe.params)},
        {"pits", pits},
        {"holes", holes},
        {"clusters", clusters},
        {"counts",
         {{"total_points", scan.cloud.size()},
          {"outer_points", scan.outer_points},
          {"inner_points", scan.inner_points},
          {"cluster_points", scan.cluster_points},
          {"sparse_points", scan.sparse_points},
          {"outer_triangles", pipe.outer_wall.triangles.size()},
          {"inner_triangles", pipe.inner_wall.triangles.size()},
          {"wall_triangles", pipe.walls.triangles.size()},
          {"wall_vertices", pipe.walls.vertices.size()}}},
        {"point_order", {"outer_points", "inner_points", "cluster_points", "sparse_points"}},
        {"scan_pose",
         {{"units", UnitName(pipe.params.units)},
          {"pipe_to_scan", MatrixJson(pipe.params.PoseMatrix())},
          {"scan_to_pipe", MatrixJson(pipe.params.PoseMatrix().inverse())},
          {"note", "scan.ply (and bore.ply, outside.ply) = pipe_to_scan * pipe frame; walls.ply, "
                   "truth.exr and every length here are in the pipe frame, mm"}}},
        {"sparse_box", {{"min", Vec(scan.sparse_box.min)}, {"max", Vec(scan.sparse_box.max)}}},
        {"truth", truth}};
    return report.dump(2) + "\n";
}

}  // namespace pipewall
