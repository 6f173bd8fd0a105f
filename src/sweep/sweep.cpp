#include "pipewall/sweep/sweep.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <tuple>
#include <utility>

#include "core/timing.h"
#include "pipewall/error.h"
#include "pipewall/map/crop_map.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/measure/embree_ray_caster.h"
#include "pipewall/measure/thickness.h"
#include "pipewall/recon/coverage.h"
#include "pipewall/recon/rimls.h"
#include "pipewall/recon/upsampling.h"

namespace pipewall {
namespace {

using Clock = std::chrono::steady_clock;

std::string Num(double value) {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "%.15g", value);
    return buffer;
}

constexpr double kDeg = M_PI / 180.0;

double MeshArea(const TriangleMesh& mesh) {
    double area = 0.0;
    for (const Eigen::Vector3i& t : mesh.triangles) {
        const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
        const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
        const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
        area += 0.5 * (b - a).cross(c - a).norm();
    }
    return area;
}

// Truth errors are about scanned wall: pixels in the truth's holes are left out.
ThicknessMap TruthOnGrid(const ThicknessMap& truth, const MapGrid& grid) {
    ThicknessMap resampled = ResampleMap(truth, grid);
    if (!resampled.hole_mask.empty()) {
        for (std::size_t p = 0; p < resampled.thickness.size(); ++p) {
            if (resampled.hole_mask[p]) resampled.thickness[p] = NAN;
        }
    }
    return resampled;
}

double Coverage(const ThicknessMap& map) {
    std::size_t finite = 0;
    for (const float v : map.thickness) finite += std::isfinite(v) ? 1 : 0;
    return map.thickness.empty() ? 0.0 : static_cast<double>(finite) / map.thickness.size();
}

}  // namespace

const char* SweepCloudName(SweepCloud cloud) {
    return cloud == SweepCloud::kRaw ? "raw" : "upsampled";
}

void SweepParams::Validate() const {
    if (voxel_resolutions.empty()) {
        throw ConfigError("sweep: voxel_resolutions must list at least one value, got none");
    }
    for (std::size_t k = 0; k < voxel_resolutions.size(); ++k) {
        const double v = voxel_resolutions[k];
        if (!(v > 0.0) || !std::isfinite(v)) {
            throw ConfigError("sweep: voxel_resolutions must be > 0 and finite, got " + Num(v));
        }
        for (std::size_t m = 0; m < k; ++m) {
            if (voxel_resolutions[m] == v) {
                throw ConfigError("sweep: voxel_resolutions must be distinct, got " + Num(v) +
                                  " twice");
            }
        }
    }
    if (nyquist_grid) {
        if (!std::isnan(map_dx) || !std::isnan(map_dtheta_deg)) {
            throw ConfigError(
                "sweep: map_dx / map_dtheta_deg fix the grid, which nyquist_grid "
                "derives from v; turn nyquist_grid off to use them, got map_dx " +
                Num(map_dx) + ", map_dtheta_deg " + Num(map_dtheta_deg));
        }
    } else {
        if (!(map_dx > 0.0) || !std::isfinite(map_dx)) {
            throw ConfigError("sweep: map_dx must be > 0 without nyquist_grid, got " + Num(map_dx));
        }
        if (!(map_dtheta_deg > 0.0) || !(map_dtheta_deg <= 90.0)) {
            throw ConfigError(
                "sweep: map_dtheta_deg must be in (0, 90] without nyquist_grid, got " +
                Num(map_dtheta_deg));
        }
    }
    for (const double x : {x_min, x_max, crop_x_min, crop_x_max}) {
        if (!std::isnan(x) && !std::isfinite(x)) {
            throw ConfigError("sweep: x limits must be finite or NaN, got " + Num(x));
        }
    }
    if (!std::isnan(x_min) && !std::isnan(x_max) && !(x_min < x_max)) {
        throw ConfigError("sweep: x_min must be below x_max, got [" + Num(x_min) + ", " +
                          Num(x_max) + "]");
    }
    if (!std::isnan(outer_radius) && !(outer_radius > 0.0 && std::isfinite(outer_radius))) {
        throw ConfigError("sweep: outer_radius must be > 0, got " + Num(outer_radius));
    }
    if (!std::isnan(crop_x_min) && !std::isnan(crop_x_max) && !(crop_x_min < crop_x_max)) {
        throw ConfigError("sweep: crop_x_min must be below crop_x_max, got [" + Num(crop_x_min) +
                          ", " + Num(crop_x_max) + "]");
    }
    if (!(crop_theta_min_deg >= 0.0) || !(crop_theta_max_deg <= 360.0) ||
        !(crop_theta_min_deg < crop_theta_max_deg)) {
        throw ConfigError(
            "sweep: crop window needs 0 <= crop_theta_min_deg < crop_theta_max_deg "
            "<= 360, got [" +
            Num(crop_theta_min_deg) + ", " + Num(crop_theta_max_deg) + "]");
    }
    upsampling.Validate();
    rimls.Validate();
}

ThicknessMap ResampleMap(const ThicknessMap& source, const MapGrid& grid) {
    ValidateGrid(grid, "resample");
    const MapGrid& s = source.grid;
    ValidateGrid(s, "resample: source");
    if (source.thickness.size() != s.size()) {
        throw InputError("resample: source thickness has " +
                         std::to_string(source.thickness.size()) + " values but its grid " +
                         std::to_string(s.size()) + " pixels");
    }
    const bool holes = source.hole_mask.size() == s.size();
    ThicknessMap out = ThicknessMap::Empty(grid, false);
    out.metadata = source.metadata;
    if (holes) out.hole_mask.assign(grid.size(), 0);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            BilinearTaps taps;
            // Outside the source rows' x range the whole target row stays no data.
            if (!BilinearTapsAt(s, grid.X(i), grid.Theta(j), taps)) break;
            double value = 0.0;
            bool finite = true;
            bool in_hole = false;
            for (int t = 0; t < 4; ++t) {
                if (taps.weight[t] == 0.0) continue;
                const float v = source.thickness[taps.index[t]];
                finite = finite && std::isfinite(v);
                value += taps.weight[t] * v;
                in_hole = in_hole || (holes && source.hole_mask[taps.index[t]]);
            }
            const std::size_t p = grid.Index(i, j);
            if (finite) out.thickness[p] = static_cast<float>(value);
            if (holes) out.hole_mask[p] = in_hole ? 1 : 0;
        }
    }
    return out;
}

SweepResult RunSweep(const PreparedWalls& walls, const SweepParams& params,
                     const ProgressCallback& progress) {
    params.Validate();
    const bool single_mesh = !walls.both.empty();
    if (!single_mesh && (walls.inner.empty() || walls.outer.empty())) {
        throw InputError("sweep: " + walls.source +
                         ": needs the wall meshes (inner and outer, or one mesh), got none");
    }
    SweepResult result;
    result.params = params;
    result.source = walls.source;

    const Aabb bounds = WallAxialBounds(walls);
    result.x_min = std::isnan(params.x_min) ? double(bounds.min.x()) : params.x_min;
    result.x_max = std::isnan(params.x_max) ? double(bounds.max.x()) : params.x_max;
    if (!(result.x_min < result.x_max)) {
        throw InputError("sweep: " + walls.source +
                         ": the walls do not overlap along the pipe axis (x), got x range [" +
                         Num(result.x_min) + ", " + Num(result.x_max) + "]");
    }
    result.outer_radius = std::isnan(params.outer_radius)
                              ? MedianRadius(single_mesh ? walls.both : walls.outer)
                              : params.outer_radius;
    result.crop_x_min = std::isnan(params.crop_x_min) ? result.x_min : params.crop_x_min;
    result.crop_x_max = std::isnan(params.crop_x_max) ? result.x_max : params.crop_x_max;

    for (const TriangleMesh* mesh : {&walls.both, &walls.inner, &walls.outer}) {
        result.mesh_area += MeshArea(*mesh);
    }
    PointCloud raw;
    raw.points = walls.filtered.points;
    result.raw_points = raw.size();

    const WallReconstruction& recon = walls.reconstruction;
    result.upsampled_on_field = walls.from_points && !single_mesh &&
                                recon.inner_points.has_normals() &&
                                recon.outer_points.has_normals();
    std::unique_ptr<const RimlsField> inner_field, outer_field;
    if (result.upsampled_on_field) {
        inner_field = std::make_unique<const RimlsField>(recon.inner_points, params.rimls);
        outer_field = std::make_unique<const RimlsField>(recon.outer_points, params.rimls);
    }
    const bool spacing_fixed =
        !std::isnan(params.upsampling.spacing) || params.upsampling.grid_resolution > 0;
    // Both walls' points at the lattice spacing for v, inner wall first.
    const auto upsample = [&](double v) {
        UpsamplingParams up = params.upsampling;
        if (!spacing_fixed) up.spacing = OctreeCloudSpacing(v);
        if (!std::isnan(params.x_min)) up.x_min = params.x_min - v;
        if (!std::isnan(params.x_max)) up.x_max = params.x_max + v;
        std::array<UpsampledWall, 2> dense =
            inner_field ? std::array<UpsampledWall, 2>{UpsampleWall(walls.inner, inner_field.get(),
                                                                    MaterialSide(Wall::kInner), up),
                                                       UpsampleWall(walls.outer, outer_field.get(),
                                                                    MaterialSide(Wall::kOuter), up)}
                        : UpsampleMeshWalls(walls.inner, walls.outer, walls.both, up);
        PointCloud cloud = std::move(dense[0].points);
        cloud.points.insert(cloud.points.end(), dense[1].points.points.begin(),
                            dense[1].points.points.end());
        cloud.normals.clear();  // the octree reads positions only
        return std::make_pair(std::move(cloud), dense[0].report.spacing);
    };

    ThicknessMap truth;
    result.has_truth = !params.truth_map.empty();
    if (result.has_truth) truth = ReadThicknessExr(params.truth_map);

    const bool mask_coverage = params.mask_mesh_coverage && walls.from_points &&
                               !walls.reconstruction.inner_points.empty() &&
                               !walls.reconstruction.outer_points.empty();
    CoverageParams coverage = params.coverage;
    if (mask_coverage && coverage.point_spacing <= 0.0) {
        coverage.point_spacing = std::max(walls.reconstruction.inner_report.mean_spacing,
                                          walls.reconstruction.outer_report.mean_spacing);
    }

    EmbreeRayCasterParams embree;
    embree.parallel = params.parallel;
    const std::unique_ptr<RayCaster> mesh_caster =
        single_mesh ? MakeEmbreeRayCaster(walls.both, embree)
                    : MakeEmbreeRayCaster(walls.inner, walls.outer, embree);

    PointCloud upsampled;
    double upsampled_spacing = 0.0;
    std::vector<std::pair<SweepCloud, const PointCloud*>> clouds;
    if (walls.from_points && !raw.empty()) clouds.emplace_back(SweepCloud::kRaw, &raw);
    clouds.emplace_back(SweepCloud::kUpsampled, &upsampled);

    const double theta_min = params.crop_theta_min_deg * kDeg;
    const double theta_max = params.crop_theta_max_deg * kDeg;
    const std::size_t total = params.voxel_resolutions.size() * (1 + clouds.size());
    std::size_t done = 0;
    const auto report = [&]() {
        if (progress) progress("sweep", static_cast<double>(done) / total);
    };
    report();
    for (const double v : params.voxel_resolutions) {
        const MapGrid grid =
            params.nyquist_grid
                ? NyquistGridForVoxel(result.x_min, result.x_max, v, result.outer_radius)
                : GridCovering(result.x_min, result.x_max, params.map_dx, params.map_dtheta_deg);
        ThicknessMap truth_here;
        if (result.has_truth) truth_here = TruthOnGrid(truth, grid);

        SweepMeshRow mesh_row;
        mesh_row.voxel_resolution = v;
        mesh_row.grid = grid;
        MeasureReport mesh_report;
        ThicknessMap mesh_map = MeasureThickness(*mesh_caster, grid, &mesh_report);
        mesh_row.cast_seconds = mesh_report.seconds;
        if (mask_coverage) {
            MaskUncoveredPixels(mesh_map, walls.reconstruction.inner_points,
                                walls.reconstruction.outer_points, coverage);
        }
        mesh_row.coverage = Coverage(mesh_map);
        if (result.has_truth) mesh_row.vs_truth = CompareMaps(truth_here, mesh_map).stats;
        mesh_row.crop = CropMap(grid, mesh_map.thickness, result.crop_x_min, result.crop_x_max,
                                theta_min, theta_max);
        ++done;
        report();

        double upsampling_seconds = 0.0;
        if (!spacing_fixed || upsampled_spacing == 0.0) {
            const auto t = Clock::now();
            std::tie(upsampled, upsampled_spacing) = upsample(v);
            upsampling_seconds = detail::SecondsSince(t);
        }
        for (const auto& [kind, cloud] : clouds) {
            SweepRow row;
            row.voxel_resolution = v;
            row.cloud = kind;
            row.cloud_points = cloud->size();
            if (kind == SweepCloud::kUpsampled) {
                row.upsampling_spacing = upsampled_spacing;
                row.upsampling_seconds = upsampling_seconds;
            }
            row.grid = grid;
            OctreeParams octree_params;
            octree_params.voxel_resolution = v;
            octree_params.parallel = params.parallel;
            auto t = Clock::now();
            const OctreeRayCaster caster(*cloud, octree_params);
            row.build_seconds = detail::SecondsSince(t);
            t = Clock::now();
            std::vector<RadialHit> hits = caster.CastRadial(grid);
            row.cast_seconds = detail::SecondsSince(t);
            row.rays_per_second =
                row.cast_seconds > 0.0 ? static_cast<double>(hits.size()) / row.cast_seconds : 0.0;
            row.octree = ComputeOctreeStats(caster, hits);
            // One cast feeds both the octree statistics and the map.
            const ThicknessMap map = ThicknessFromHits(grid, hits, caster.name());
            row.coverage = Coverage(map);
            row.vs_mesh = CompareMaps(mesh_map, map).stats;
            if (result.has_truth) row.vs_truth = CompareMaps(truth_here, map).stats;
            row.crop = CropMap(grid, map.thickness, result.crop_x_min, result.crop_x_max, theta_min,
                               theta_max);
            result.rows.push_back(std::move(row));
            ++done;
            report();
        }
        result.mesh.push_back(std::move(mesh_row));
    }
    return result;
}

}  // namespace pipewall
