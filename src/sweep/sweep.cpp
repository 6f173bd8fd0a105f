#include "pipewall/sweep/sweep.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <tuple>
#include <utility>

#include "core/timing.h"
#include "pipewall/error.h"
#include "pipewall/map/crop_map.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/map/resample_map.h"
#include "pipewall/measure/embree_ray_caster.h"
#include "pipewall/measure/thickness.h"
#include "pipewall/map/coverage.h"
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

bool SweepParams::NyquistGrid() const { return std::isnan(map_dx) && std::isnan(map_dtheta_deg); }

void SweepParams::Validate() const {
    if (voxels.empty()) throw ConfigError("sweep: voxels must list at least one value, got none");
    for (std::size_t k = 0; k < voxels.size(); ++k) {
        const double v = voxels[k];
        if (!(v > 0.0) || !std::isfinite(v)) {
            throw ConfigError("sweep: voxels must be > 0 and finite, got " + Num(v));
        }
        for (std::size_t m = 0; m < k; ++m) {
            if (voxels[m] == v) {
                throw ConfigError("sweep: voxels must be distinct, got " + Num(v) + " twice");
            }
        }
    }
    if (std::isnan(map_dx) != std::isnan(map_dtheta_deg)) {
        throw ConfigError(
            "sweep: map_dx and map_dtheta_deg fix the grid together (neither: it "
            "follows v), got map_dx " +
            Num(map_dx) + ", map_dtheta_deg " + Num(map_dtheta_deg));
    }
    if (!NyquistGrid()) {
        if (!(map_dx > 0.0) || !std::isfinite(map_dx)) {
            throw ConfigError("sweep: map_dx must be > 0, got " + Num(map_dx));
        }
        if (!(map_dtheta_deg > 0.0) || !(map_dtheta_deg <= 90.0)) {
            throw ConfigError("sweep: map_dtheta_deg must be in (0, 90], got " +
                              Num(map_dtheta_deg));
        }
    }
    for (const double x : {x_min, x_max, crop_x[0], crop_x[1]}) {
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
    if (!std::isnan(crop_x[0]) && !std::isnan(crop_x[1]) && !(crop_x[0] < crop_x[1])) {
        throw ConfigError("sweep: crop_x must be [min, max] with min < max, got [" +
                          Num(crop_x[0]) + ", " + Num(crop_x[1]) + "]");
    }
    if (!(crop_theta_deg[0] >= 0.0) || !(crop_theta_deg[1] <= 360.0) ||
        !(crop_theta_deg[0] < crop_theta_deg[1])) {
        throw ConfigError(
            "sweep: crop_theta_deg must be [min, max] with 0 <= min < max <= 360, got [" +
            Num(crop_theta_deg[0]) + ", " + Num(crop_theta_deg[1]) + "]");
    }
    upsampling.Validate();
    rimls.Validate();
}

namespace {

// The walls' extent, radius, mosaic window and clouds: what every v of the sweep shares.
SweepResult StartSweep(const PreparedWalls& walls, const SweepParams& params) {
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
    result.crop_x_min = std::isnan(params.crop_x[0]) ? result.x_min : params.crop_x[0];
    result.crop_x_max = std::isnan(params.crop_x[1]) ? result.x_max : params.crop_x[1];
    for (const TriangleMesh* mesh : {&walls.both, &walls.inner, &walls.outer}) {
        result.mesh_area += MeshArea(*mesh);
    }
    result.raw_points = walls.filtered.points.size();
    const WallReconstruction& recon = walls.reconstruction;
    result.upsampled_on_field = walls.from_points && !single_mesh &&
                                recon.inner_points.has_normals() &&
                                recon.outer_points.has_normals();
    result.has_truth = !params.truth.empty();
    return result;
}

// Both walls' points at the lattice spacing for v, inner wall first: on rebuilt RIMLS fields when
// the walls' points have normals, else on the meshes.
class SweepUpsampler {
   public:
    SweepUpsampler(const PreparedWalls& walls, const SweepParams& params, bool on_field)
        : walls_(walls), params_(params) {
        if (!on_field) return;
        inner_field_ = std::make_unique<const RimlsField>(walls.reconstruction.inner_points, params.rimls);
        outer_field_ = std::make_unique<const RimlsField>(walls.reconstruction.outer_points, params.rimls);
    }

    /// Whether one cloud serves every v (the spacing is set rather than derived from v).
    bool spacing_fixed() const {
        return !std::isnan(params_.upsampling.spacing) || params_.upsampling.grid_resolution > 0;
    }

    /// The cloud for v, with its normals (the surface estimate reads them), and its spacing.
    std::pair<PointCloud, double> operator()(double v) const {
        UpsamplingParams up = params_.upsampling;
        if (!spacing_fixed()) up.spacing = OctreeCloudSpacing(v);
        if (!std::isnan(params_.x_min)) up.x_min = params_.x_min - v;
        if (!std::isnan(params_.x_max)) up.x_max = params_.x_max + v;
        std::array<UpsampledWall, 2> dense =
            inner_field_ ? std::array<UpsampledWall, 2>{UpsampleWall(walls_.inner, inner_field_.get(),
                                                                     MaterialSide(Wall::kInner), up),
                                                        UpsampleWall(walls_.outer, outer_field_.get(),
                                                                     MaterialSide(Wall::kOuter), up)}
                         : UpsampleMeshWalls(walls_.inner, walls_.outer, walls_.both, up);
        PointCloud cloud = std::move(dense[0].points);
        cloud.points.insert(cloud.points.end(), dense[1].points.points.begin(),
                            dense[1].points.points.end());
        cloud.normals.insert(cloud.normals.end(), dense[1].points.normals.begin(),
                             dense[1].points.normals.end());
        return {std::move(cloud), dense[0].report.spacing};
    }

   private:
    const PreparedWalls& walls_;
    const SweepParams& params_;
    std::unique_ptr<const RimlsField> inner_field_, outer_field_;
};

// The mesh map's coverage mask of a scan's walls (SweepParams::mask_mesh_coverage).
std::optional<CoverageParams> MeshCoverage(const PreparedWalls& walls, const SweepParams& params) {
    const WallReconstruction& recon = walls.reconstruction;
    if (!params.mask_mesh_coverage || !walls.from_points || recon.inner_points.empty() ||
        recon.outer_points.empty()) {
        return std::nullopt;
    }
    CoverageParams coverage = params.coverage;
    if (coverage.point_spacing <= 0.0) {
        coverage.point_spacing =
            std::max(recon.inner_report.mean_spacing, recon.outer_report.mean_spacing);
    }
    return coverage;
}

// What the rows of one v compare with and crop to.
struct RowTargets {
    const SweepResult& result;
    double theta_min = 0.0, theta_max = 0.0;  ///< the mosaic window, radians
    ThicknessMap truth;                       ///< on this v's grid; empty without a truth map

    MapPatch Crop(const ThicknessMap& map) const {
        return CropMap(map.grid, map.thickness, result.crop_x_min, result.crop_x_max, theta_min,
                       theta_max);
    }
};

SweepMeshRow MeasureMeshRow(const RayCaster& caster, const MapGrid& grid, double v,
                            const PreparedWalls& walls, const std::optional<CoverageParams>& coverage,
                            const RowTargets& targets, ThicknessMap& mesh_map) {
    SweepMeshRow row;
    row.voxel_resolution = v;
    row.grid = grid;
    MeasureReport report;
    mesh_map = MeasureThickness(caster, grid, &report);
    row.cast_seconds = report.seconds;
    if (coverage) {
        MaskUncoveredPixels(mesh_map, walls.reconstruction.inner_points,
                            walls.reconstruction.outer_points, *coverage);
    }
    row.coverage = Coverage(mesh_map);
    if (targets.result.has_truth) row.vs_truth = CompareMaps(targets.truth, mesh_map).stats;
    row.crop = targets.Crop(mesh_map);
    return row;
}

SweepRow MeasureOctreeRow(SweepCloud kind, const PointCloud& cloud, const MapGrid& grid, double v,
                          bool parallel, const ThicknessMap& mesh_map, const RowTargets& targets) {
    SweepRow row;
    row.voxel_resolution = v;
    row.cloud = kind;
    row.cloud_points = cloud.size();
    row.grid = grid;
    OctreeParams octree_params;
    octree_params.voxel_resolution = v;
    octree_params.parallel = parallel;
    const OctreeMeasurement octree = MeasureWithOctree(cloud, grid, octree_params);
    row.build_seconds = octree.build_seconds;
    row.cast_seconds = octree.report.seconds;
    row.rays_per_second = octree.report.rays_per_second;
    row.octree = octree.stats;
    row.coverage = Coverage(octree.map);
    row.vs_mesh = CompareMaps(mesh_map, octree.map).stats;
    if (targets.result.has_truth) row.vs_truth = CompareMaps(targets.truth, octree.map).stats;
    row.crop = targets.Crop(octree.map);

    octree_params.hit = OctreeHit::kSurface;
    const auto start = Clock::now();
    const ThicknessMap surface = MeasureWithOctree(cloud, grid, octree_params).map;
    row.surface_seconds = detail::SecondsSince(start);
    row.surface_coverage = Coverage(surface);
    row.surface_vs_mesh = CompareMaps(mesh_map, surface).stats;
    if (targets.result.has_truth) row.surface_vs_truth = CompareMaps(targets.truth, surface).stats;
    return row;
}

}  // namespace

SweepResult RunSweep(const PreparedWalls& walls, const SweepParams& params,
                     const ProgressCallback& progress) {
    params.Validate();
    SweepResult result = StartSweep(walls, params);
    const SweepUpsampler upsample(walls, params, result.upsampled_on_field);
    const ThicknessMap truth = result.has_truth ? ReadThicknessExr(params.truth) : ThicknessMap{};
    const std::optional<CoverageParams> coverage = MeshCoverage(walls, params);
    EmbreeRayCasterParams embree;
    embree.parallel = params.parallel;
    const std::unique_ptr<RayCaster> mesh_caster =
        walls.both.empty() ? MakeEmbreeRayCaster(walls.inner, walls.outer, embree)
                           : MakeEmbreeRayCaster(walls.both, embree);

    // With the scan's normals, if it had any (the octree's surface estimate reads them).
    const PointCloud& raw = walls.filtered;
    PointCloud upsampled;
    double upsampled_spacing = 0.0;
    std::vector<std::pair<SweepCloud, const PointCloud*>> clouds;
    if (walls.from_points && !raw.empty()) clouds.emplace_back(SweepCloud::kRaw, &raw);
    clouds.emplace_back(SweepCloud::kUpsampled, &upsampled);

    const std::size_t total = params.voxels.size() * (1 + clouds.size());
    std::size_t done = 0;
    const auto report = [&]() {
        if (progress) progress("sweep", static_cast<double>(done) / total);
    };
    report();
    for (const double v : params.voxels) {
        const MapGrid grid =
            params.NyquistGrid()
                ? NyquistGridForVoxel(result.x_min, result.x_max, v, result.outer_radius)
                : GridCovering(result.x_min, result.x_max, params.map_dx, params.map_dtheta_deg);
        RowTargets targets{result, params.crop_theta_deg[0] * kDeg, params.crop_theta_deg[1] * kDeg,
                           result.has_truth ? TruthOnGrid(truth, grid) : ThicknessMap{}};
        ThicknessMap mesh_map;
        result.mesh.push_back(
            MeasureMeshRow(*mesh_caster, grid, v, walls, coverage, targets, mesh_map));
        ++done;
        report();

        double upsampling_seconds = 0.0;
        if (!upsample.spacing_fixed() || upsampled_spacing == 0.0) {
            const auto t = Clock::now();
            std::tie(upsampled, upsampled_spacing) = upsample(v);
            upsampling_seconds = detail::SecondsSince(t);
        }
        for (const auto& [kind, cloud] : clouds) {
            SweepRow row = MeasureOctreeRow(kind, *cloud, grid, v, params.parallel, mesh_map, targets);
            if (kind == SweepCloud::kUpsampled) {
                row.upsampling_spacing = upsampled_spacing;
                row.upsampling_seconds = upsampling_seconds;
            }
            result.rows.push_back(std::move(row));
            ++done;
            report();
        }
    }
    return result;
}

}  // namespace pipewall
