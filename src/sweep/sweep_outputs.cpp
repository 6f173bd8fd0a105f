#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "json/report_json.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/plot/line_plot.h"
#include "pipewall/plot/mosaic.h"
#include "pipewall/sweep/sweep.h"

namespace pipewall {
namespace {

using nlohmann::json;

// CSV cell: 9 significant digits; NaN (a figure that does not apply) is an empty cell.
std::string Cell(double value) {
    if (!std::isfinite(value)) return "";
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "%.9g", value);
    return buffer;
}

std::string Cell(std::size_t value) { return std::to_string(value); }

std::string VoxelCaption(double v) {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "v = %.3g mm", v);
    return buffer;
}

// Error figures of a comparison that found no common pixel (or was not made) are NaN.
struct ErrorFigures {
    double rmse = NAN;
    double bias = NAN;
    double p99 = NAN;
    double max = NAN;
};

ErrorFigures Figures(const CompareStats& s, bool made) {
    ErrorFigures f;
    if (!made || s.pixels == 0) return f;
    f.rmse = s.rmse;
    f.bias = s.bias;
    f.p99 = s.p99_abs;
    f.max = s.max_abs;
    return f;
}

const SweepMeshRow& MeshRowFor(const SweepResult& result, double v) {
    for (const SweepMeshRow& m : result.mesh) {
        if (m.voxel_resolution == v) return m;
    }
    throw Error("sweep: no mesh row for v = " + Cell(v));  // internal invariant
}

std::string SweepCsv(const SweepResult& result) {
    std::ostringstream out;
    out << "v,cloud,cloud_points,upsampling_spacing,n_x,n_theta,dx,dtheta_deg,leaf_count,branch_count,"
           "max_possible_intersections,rays,voxel2_count,zero_count,other_count,"
           "total_intersections,coverage,mesh_coverage,octree_vs_mesh_rmse,octree_vs_mesh_bias,"
           "octree_vs_mesh_p99,octree_vs_mesh_max,octree_vs_truth_rmse,octree_vs_truth_bias,"
           "octree_vs_truth_p99,octree_vs_truth_max,mesh_vs_truth_rmse,mesh_vs_truth_bias,"
           "mesh_vs_truth_p99,mesh_vs_truth_max,build_seconds,cast_seconds,rays_per_second,"
           "mesh_cast_seconds,upsampling_seconds,surface_coverage,surface_vs_mesh_rmse,"
           "surface_vs_mesh_bias,surface_vs_mesh_p99,surface_vs_mesh_max,surface_vs_truth_rmse,"
           "surface_vs_truth_bias,surface_vs_truth_p99,surface_vs_truth_max,surface_seconds\n";
    for (const SweepRow& row : result.rows) {
        const SweepMeshRow& mesh = MeshRowFor(result, row.voxel_resolution);
        const OctreeStats& o = row.octree;
        const ErrorFigures vs_mesh = Figures(row.vs_mesh, true);
        const ErrorFigures vs_truth = Figures(row.vs_truth, result.has_truth);
        const ErrorFigures mesh_truth = Figures(mesh.vs_truth, result.has_truth);
        const ErrorFigures surface_mesh = Figures(row.surface_vs_mesh, true);
        const ErrorFigures surface_truth = Figures(row.surface_vs_truth, result.has_truth);
        out << Cell(row.voxel_resolution) << ',' << SweepCloudName(row.cloud) << ','
            << Cell(row.cloud_points) << ','
            << (row.cloud == SweepCloud::kUpsampled ? Cell(row.upsampling_spacing) : "") << ','
            << row.grid.n_x << ',' << row.grid.n_theta << ','
            << Cell(row.grid.dx) << ',' << Cell(360.0 / row.grid.n_theta) << ','
            << Cell(o.leaf_count) << ',' << Cell(o.branch_count) << ','
            << Cell(o.max_possible_intersections) << ',' << Cell(o.rays) << ','
            << Cell(o.voxel2_count) << ',' << Cell(o.zero_count) << ',' << Cell(o.other_count)
            << ',' << Cell(o.total_intersections) << ',' << Cell(row.coverage) << ','
            << Cell(mesh.coverage);
        for (const ErrorFigures* f : {&vs_mesh, &vs_truth, &mesh_truth}) {
            out << ',' << Cell(f->rmse) << ',' << Cell(f->bias) << ',' << Cell(f->p99) << ','
                << Cell(f->max);
        }
        out << ',' << Cell(row.build_seconds) << ',' << Cell(row.cast_seconds) << ','
            << Cell(row.rays_per_second) << ',' << Cell(mesh.cast_seconds) << ','
            << (row.cloud == SweepCloud::kUpsampled ? Cell(row.upsampling_seconds) : "") << ','
            << Cell(row.surface_coverage);
        for (const ErrorFigures* f : {&surface_mesh, &surface_truth}) {
            out << ',' << Cell(f->rmse) << ',' << Cell(f->bias) << ',' << Cell(f->p99) << ','
                << Cell(f->max);
        }
        out << ',' << Cell(row.surface_seconds) << '\n';
    }
    return out.str();
}

std::string SweepJson(const SweepResult& result, const SweepOutputs& files) {
    const SweepParams& p = result.params;
    json mesh = json::array();
    for (const SweepMeshRow& m : result.mesh) {
        json row = {{"v", m.voxel_resolution},
                    {"grid", detail::MapGridToJson(m.grid)},
                    {"coverage", m.coverage},
                    {"cast_seconds", m.cast_seconds}};
        if (result.has_truth) row["vs_truth"] = detail::CompareStatsToJson(m.vs_truth);
        mesh.push_back(row);
    }
    json rows = json::array();
    for (const SweepRow& r : result.rows) {
        json row = {{"v", r.voxel_resolution},
                    {"cloud", SweepCloudName(r.cloud)},
                    {"cloud_points", r.cloud_points},
                    {"upsampling_spacing", r.upsampling_spacing},
                    {"upsampling_seconds", r.upsampling_seconds},
                    {"grid", detail::MapGridToJson(r.grid)},
                    {"octree", detail::OctreeStatsToJson(r.octree)},
                    {"coverage", r.coverage},
                    {"vs_mesh", detail::CompareStatsToJson(r.vs_mesh)},
                    {"build_seconds", r.build_seconds},
                    {"cast_seconds", r.cast_seconds},
                    {"rays_per_second", r.rays_per_second}};
        if (result.has_truth) row["vs_truth"] = detail::CompareStatsToJson(r.vs_truth);
        json surface = {{"coverage", r.surface_coverage},
                        {"vs_mesh", detail::CompareStatsToJson(r.surface_vs_mesh)},
                        {"seconds", r.surface_seconds}};
        if (result.has_truth) surface["vs_truth"] = detail::CompareStatsToJson(r.surface_vs_truth);
        row["surface"] = surface;
        rows.push_back(row);
    }
    const json report = {
        {"source", result.source},
        {"units", "mm"},
        {"difference", "octree - mesh, octree - truth, mesh - truth"},
        {"params",
         {{"voxel_resolutions", p.voxels},
          {"nyquist_grid", p.NyquistGrid()},
          {"map_dx", p.map_dx},
          {"map_dtheta_deg", p.map_dtheta_deg},
          {"truth_map", p.truth},
          {"mask_mesh_coverage", p.mask_mesh_coverage},
          {"crop_theta_min_deg", p.crop_theta_deg[0]},
          {"crop_theta_max_deg", p.crop_theta_deg[1]}}},
        {"x_min", result.x_min},
        {"x_max", result.x_max},
        {"outer_radius", result.outer_radius},
        {"raw_points", result.raw_points},
        {"upsampled_on_field", result.upsampled_on_field},
        {"mesh_area", result.mesh_area},
        {"has_truth", result.has_truth},
        {"crop", {{"x_min", result.crop_x_min}, {"x_max", result.crop_x_max}}},
        {"truth_resampling", "bilinear in (x, theta), theta wrapping; truth holes left out"},
        {"files", {{"csv", files.csv}, {"figures", files.figures}}},
        {"mesh", mesh},
        {"rows", rows}};
    return report.dump(2) + "\n";
}

// The v values, and one figure per v for `cloud` (NaN where that cloud was not swept).
std::vector<double> Voxels(const SweepResult& result) { return result.params.voxels; }

template <typename Figure>
std::vector<double> PerVoxel(const SweepResult& result, SweepCloud cloud, Figure figure) {
    std::vector<double> y;
    for (const double v : result.params.voxels) {
        double value = NAN;
        for (const SweepRow& row : result.rows) {
            if (row.voxel_resolution == v && row.cloud == cloud) value = figure(row);
        }
        y.push_back(value);
    }
    return y;
}

bool HasCloud(const SweepResult& result, SweepCloud cloud) {
    return std::any_of(result.rows.begin(), result.rows.end(),
                       [&](const SweepRow& r) { return r.cloud == cloud; });
}

std::vector<SweepCloud> Clouds(const SweepResult& result) {
    std::vector<SweepCloud> clouds;
    for (const SweepCloud c : {SweepCloud::kRaw, SweepCloud::kUpsampled}) {
        if (HasCloud(result, c)) clouds.push_back(c);
    }
    return clouds;
}

std::string CloudLabel(SweepCloud cloud) {
    return cloud == SweepCloud::kRaw ? "raw (filtered scan)" : "upsampled (spacing v/3 or as set)";
}

LinePlotOptions ChartOptions(const std::string& title, const std::string& y_label) {
    LinePlotOptions o;
    o.title = title;
    o.x_label = "voxel resolution v [mm] (coarse to fine)";
    o.y_label = y_label;
    o.reverse_x = true;
    o.width_px = 1100;
    o.height_px = 600;
    return o;
}

std::vector<double> RaysCast(const SweepResult& result) {
    std::vector<double> y;
    for (const double v : result.params.voxels) {
        y.push_back(static_cast<double>(MeshRowFor(result, v).grid.size()));
    }
    return y;
}

std::vector<PlotSeries> Fig6Series(const SweepResult& result) {
    std::vector<PlotSeries> series;
    for (const SweepCloud c : Clouds(result)) {
        series.push_back({CloudLabel(c), Voxels(result), PerVoxel(result, c, [](const SweepRow& r) {
                              return static_cast<double>(r.octree.leaf_count);
                          })});
    }
    PlotSeries surface{"full walls (4/pi) A/v/v", Voxels(result), {}, LineStyle::kDashed, false};
    for (const double v : result.params.voxels) {
        surface.y.push_back(4.0 / M_PI * result.mesh_area / (v * v));
    }
    series.push_back(surface);
    for (const SweepCloud c : Clouds(result)) {
        series.push_back({std::string(SweepCloudName(c)) + " points (bound)", Voxels(result),
                          PerVoxel(result, c,
                                   [](const SweepRow& r) {
                                       return static_cast<double>(r.cloud_points);
                                   }),
                          LineStyle::kDashed, false});
    }
    return series;
}

std::vector<PlotSeries> CountSeries(const SweepResult& result, std::size_t OctreeStats::*count) {
    std::vector<PlotSeries> series;
    for (const SweepCloud c : Clouds(result)) {
        series.push_back(
            {CloudLabel(c), Voxels(result), PerVoxel(result, c, [&](const SweepRow& r) {
                 return static_cast<double>(r.octree.*count);
             })});
    }
    series.push_back({"rays cast", Voxels(result), RaysCast(result), LineStyle::kDashed, false});
    return series;
}

std::vector<PlotSeries> ErrorSeries(const SweepResult& result) {
    std::vector<PlotSeries> series;
    const std::string against = result.has_truth ? " - truth" : " - mesh";
    for (const SweepCloud c : Clouds(result)) {
        series.push_back({"octree " + std::string(SweepCloudName(c)) + against, Voxels(result),
                          PerVoxel(result, c, [&](const SweepRow& r) {
                              return Figures(result.has_truth ? r.vs_truth : r.vs_mesh, true).rmse;
                          })});
        series.push_back({"octree " + std::string(SweepCloudName(c)) + " surface" + against,
                          Voxels(result),
                          PerVoxel(result, c,
                                   [&](const SweepRow& r) {
                                       return Figures(result.has_truth ? r.surface_vs_truth
                                                                       : r.surface_vs_mesh,
                                                      true)
                                           .rmse;
                                   }),
                          LineStyle::kDashed, true});
    }
    if (result.has_truth) {
        PlotSeries mesh{"mesh (Embree) - truth", Voxels(result), {}, LineStyle::kDashed, true};
        for (const SweepMeshRow& m : result.mesh) mesh.y.push_back(Figures(m.vs_truth, true).rmse);
        series.push_back(mesh);
    }
    return series;
}

// Shared colour range of the mosaic: the 1st and 99th percentiles of every panel's finite values,
// so the octree's quantisation (thickness steps of the order of v) shows against the mesh row
// while a few stray voxels do not wash out the scale. NaN when no panel has a finite value.
void PanelColourRange(const std::vector<std::vector<MapPatch>>& panels, double& lo, double& hi) {
    std::vector<float> values;
    for (const auto& row : panels) {
        for (const MapPatch& patch : row) {
            for (const float v : patch.values) {
                if (std::isfinite(v)) values.push_back(v);
            }
        }
    }
    lo = hi = NAN;
    if (values.empty()) return;
    const auto at = [&](double q) {
        auto k = values.begin() + static_cast<std::ptrdiff_t>(q * (values.size() - 1));
        std::nth_element(values.begin(), k, values.end());
        return static_cast<double>(*k);
    };
    lo = at(0.01);
    hi = at(0.99);
}

MosaicOptions MosaicOf(const SweepResult& result, std::vector<std::vector<MapPatch>>& panels) {
    MosaicOptions options;
    for (const SweepCloud c : Clouds(result)) {
        std::vector<MapPatch> row;
        for (const double v : result.params.voxels) {
            for (const SweepRow& r : result.rows) {
                if (r.voxel_resolution == v && r.cloud == c) row.push_back(r.crop);
            }
        }
        panels.push_back(row);
        options.row_captions.push_back(std::string("octree ") + SweepCloudName(c));
    }
    std::vector<MapPatch> mesh_row;
    for (const SweepMeshRow& m : result.mesh) mesh_row.push_back(m.crop);
    panels.push_back(mesh_row);
    options.row_captions.push_back("mesh (Embree)");
    for (const double v : result.params.voxels) {
        options.column_captions.push_back(VoxelCaption(v));
    }
    // Panels keep the window's shape: arc length on the outer wall across, x down.
    const double arc = result.outer_radius *
                       (result.params.crop_theta_deg[1] - result.params.crop_theta_deg[0]) * M_PI /
                       180.0;
    const double length = result.crop_x_max - result.crop_x_min;
    const int long_side = 220;
    if (arc >= length) {
        options.panel_width_px = long_side;
        options.panel_height_px =
            std::max(40, static_cast<int>(std::lround(long_side * length / arc)));
    } else {
        options.panel_height_px = long_side;
        options.panel_width_px =
            std::max(40, static_cast<int>(std::lround(long_side * arc / length)));
    }
    PanelColourRange(panels, options.value_min, options.value_max);
    options.title = "Fig. 10: octree thickness maps against voxel resolution (paper: A-F)";
    char footnote[256];
    std::snprintf(footnote, sizeof footnote,
                  "x %.1f - %.1f mm down, theta %.1f - %.1f deg across, colours clipped to the "
                  "1-99 %% range of all panels",
                  result.crop_x_min, result.crop_x_max, result.params.crop_theta_deg[0],
                  result.params.crop_theta_deg[1]);
    options.footnote = footnote;
    return options;
}

}  // namespace

SweepOutputs WriteSweepOutputs(const SweepResult& result, const std::string& dir) {
    namespace fs = std::filesystem;
    if (result.rows.empty() || result.mesh.empty()) {
        throw InputError("sweep: nothing to write to " + dir + ": the sweep has no rows");
    }
    CreateOutputDirectory(dir);
    const auto file = [&](const std::string& name) { return (fs::path(dir) / name).string(); };

    SweepOutputs files;
    files.csv = file("sweep.csv");
    files.json = file("sweep.json");
    OutputTransaction outputs;
    outputs.StageText(files.csv, SweepCsv(result));

    constexpr FigureFormat kFormats[] = {FigureFormat::kPng, FigureFormat::kSvg,
                                         FigureFormat::kPdf};
    const auto chart = [&](const std::string& name, const std::vector<PlotSeries>& series,
                           LinePlotOptions options) {
        for (const FigureFormat format : kFormats) {
            const std::string path = file(name + FigureExtension(format));
            options.format = format;
            outputs.Stage(path, [&](const std::string& temporary) {
                WriteLinePlot(temporary, series, options);
            });
            files.figures.push_back(path);
        }
    };
    chart("fig6_occupied_voxels", Fig6Series(result),
          ChartOptions("Fig. 6: occupied voxels (octree leaf nodes)", "leaf count"));
    chart("fig7_voxel2", CountSeries(result, &OctreeStats::voxel2_count),
          ChartOptions("Fig. 7: rays with exactly two intersected voxels (Voxel[2])", "rays"));
    LinePlotOptions fig8 = ChartOptions("Fig. 8: rays with zero intersected voxels", "rays");
    fig8.y_scale = AxisScale::kLog10;
    chart("fig8_zero_intersections", CountSeries(result, &OctreeStats::zero_count), fig8);
    std::vector<std::vector<MapPatch>> panels;
    MosaicOptions mosaic = MosaicOf(result, panels);
    for (const FigureFormat format : kFormats) {
        const std::string path = file("fig10_mosaic" + FigureExtension(format));
        mosaic.format = format;
        outputs.Stage(path, [&](const std::string& temporary) {
            WriteMosaic(temporary, panels, mosaic);
        });
        files.figures.push_back(path);
    }
    chart("error_vs_v", ErrorSeries(result),
          ChartOptions(result.has_truth ? "Thickness error against the analytic truth"
                                        : "Octree thickness against the exact mesh map",
                       "RMSE [mm]"));
    outputs.StageText(files.json, SweepJson(result, files));
    outputs.Commit();
    return files;
}

}  // namespace pipewall
