#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/types.h"
#include "pipewall/units.h"

namespace pipewall {

// Synthetic exhumed pipes with analytic ground truth: the basis of every accuracy test.
//
// Model (all lengths mm, angles radians, pipe frame of DESIGN §3):
// - The pipe runs along x from 0 to `length`; θ = atan2(z, y).
// - Each wall is a star-shaped surface r(x, θ) seen from the axis, so a radial ray meets it once:
//     R_o(x, θ) = (R_o0 − P_o(x, θ)) · (1 + ε cos 2θ)
//     R_i(x, θ) = (R_i0 + P_i(x, θ)) · (1 + ε cos 2θ)
//   with R_o0 = `outer_radius`, R_i0 = R_o0 − `wall`, ε = `ovality` (it scales both walls, so the
//   thickness scales with it too) and P_o, P_i the sums of the corrosion pits on that wall.
// - A pit of depth d and width w centred at (x_c, θ_c) is the C² compact bump
//     d · (1 − (s / h)²)³ for s < h = w / 2, else 0,
//   where s = √(Δx² + (R_nom·Δθ)²) is the surface distance on the wall's nominal radius R_nom
//   (Δθ wrapped to (−π, π]). Its deepest point, at the centre, is exactly d deep. Pit supports
//   never overlap one another (on either wall), and d is clamped so the thinnest wall is at least
//   `min_wall_fraction` of the nominal wall.
// - Thickness along a ray = R_o − R_i (exact, radial).
// - A hole is a disk of surface radius ρ on one wall (same surface distance as pits) where the
//   scanner saw nothing: no scan points, no mesh triangles, hole_mask = 1 in the truth map.
//
// The scan: points sampled on both walls (outside holes) with probability proportional to
// area × a smooth density field (max/min = `density_ratio`, a few low-frequency sinusoids with
// random phases, like a hand-held scanner moving at uneven speed), displaced by Gaussian noise of
// σ = `noise` along the surface normal; then clusters of outliers near the pipe ends and sparse
// outliers uniform in the padded bounding box. Deterministic for a seed, independent of the number
// of threads.

/// Every parameter of a synthetic pipe. Field names equal the `synth.json` keys and the CLI flags
/// (with '-' for '_').
struct SynthParams {
    /// Pipe length along x, mm, > 0.
    double length = 200.0;
    /// Nominal outer radius R_o0, mm, > wall.
    double outer_radius = 275.0;
    /// Nominal wall thickness, mm, > 0; R_i0 = outer_radius − wall.
    double wall = 12.0;
    /// Number of corrosion pits on the outer / inner wall, >= 0.
    int outer_pits = 6;
    int inner_pits = 4;
    /// Pit depth range, mm, 0 < min <= max (depths are clamped, see min_wall_fraction).
    double pit_depth_min = 0.5;
    double pit_depth_max = 4.0;
    /// Pit width (support diameter) range, mm, 0 < min <= max.
    double pit_width_min = 5.0;
    double pit_width_max = 30.0;
    /// The wall is never thinner than this fraction of `wall` (pit depths are clamped), in (0, 1).
    double min_wall_fraction = 0.2;
    /// Corrosion pits are smooth: a pit's depth is also clamped so that its bottom's radius of
    /// curvature, (width/2)² / (6·depth), is at least this, mm (>= 0; 0 = no clamp). Narrow pits
    /// are therefore shallow; 8 mm keeps every pit resolvable at the ~1.7 mm support radius of a
    /// 1 mm voxel-filtered scan.
    double pit_min_curvature_radius = 8.0;
    /// Ovality ε: both radii scale by (1 + ε cos 2θ); |ε| < 0.5.
    double ovality = 0.0;
    /// Standard deviation of the scan noise along the surface normal, mm, >= 0.
    double noise = 0.05;
    /// Total number of scan points (wall points + cluster outliers + sparse outliers), >= 1.
    std::int64_t points = 2000000;
    /// Ratio of the highest to the lowest point density on the walls, in [1, 10].
    double density_ratio = 3.0;
    /// Number of outlier clusters near the pipe ends, >= 0. Cluster k is of kind k mod 3: beyond
    /// an end, off the outer wall, off the inner wall (in the bore); off-wall clusters lie 1-10 mm
    /// from an end.
    int end_outlier_clusters = 6;
    /// Points of each cluster, uniform in [min, max], 1 <= min <= max.
    std::int64_t cluster_points_min = 20;
    std::int64_t cluster_points_max = 300;
    /// Standard deviation of each cluster's Gaussian blob, mm, uniform in [min, max], 0 < min <= max.
    double cluster_sigma_min = 0.3;
    double cluster_sigma_max = 1.0;
    /// Distance of an off-wall cluster's centre from its wall, mm, uniform in [min, max],
    /// 0 < min <= max.
    double cluster_wall_distance_min = 3.0;
    double cluster_wall_distance_max = 8.0;
    /// Distance of a beyond-end cluster's centre beyond the end, mm, uniform in [min, max],
    /// 0 < min <= max.
    double cluster_end_distance_min = 3.0;
    double cluster_end_distance_max = 15.0;
    /// Fraction of `points` that are sparse outliers uniform in the padded bounding box, [0, 0.5].
    double sparse_outliers = 0.001;
    /// Number of holes (alternating outer, inner, outer, ... wall), >= 0.
    int holes = 3;
    /// Hole radius range, mm, 0 < min <= max, 2·max < length. Radii are stratified by index
    /// (hole k draws from the k-th of `holes` equal sub-ranges), so with the defaults hole 0 has a
    /// diameter below 10 mm (fillable by paper §5.1 hole filling) and the others do not.
    double hole_radius_min = 2.0;
    double hole_radius_max = 11.0;
    /// Random seed; the same seed gives the same pipe, scan and files.
    std::uint64_t seed = 1;
    /// Wall mesh tessellation: axial step (mm, > 0) and angular step (degrees, > 0); both are
    /// adjusted down to divide the length and the full turn.
    double mesh_dx = 0.5;
    double mesh_dtheta_deg = 0.1;
    /// Truth map grid: GridCovering(0, length, map_dx, map_dtheta_deg).
    double map_dx = 0.5;
    double map_dtheta_deg = 0.25;
    /// The scan files' pose: pipe-frame points p are written as (R p + t) / unit, R the rotation by
    /// `pose_angle_deg` about `pose_axis` (any non-zero vector), t = `pose_translation` (mm). The
    /// default writes the pipe frame itself; walls.ply and truth.exr stay in the pipe frame.
    Eigen::Vector3d pose_axis = Eigen::Vector3d::UnitZ();
    double pose_angle_deg = 0.0;
    Eigen::Vector3d pose_translation = Eigen::Vector3d::Zero();
    /// Length unit of the scan files (the truth stays in mm).
    LengthUnit units = LengthUnit::kMillimetre;
    /// Also write the bore and the outside as separate scans (bore.ply, outside.ply): each wall's
    /// points with the clusters and sparse outliers on its side of the mid-wall radius.
    bool split_walls = false;

    /// Throws ConfigError `synth: <key> must be ..., got <value>` on the first invalid field.
    void Validate() const;
    /// The pose as a 4x4 transform from the pipe frame (mm) into the scan files' coordinates.
    Eigen::Matrix4d PoseMatrix() const;
    /// True when the scan files are not plain pipe-frame millimetres.
    bool Posed() const;
};

/// One corrosion pit (see the model above).
struct SynthPit {
    Wall wall = Wall::kOuter;
    /// Centre, mm and radians in [0, 2π).
    double x = 0.0;
    double theta = 0.0;
    /// Depth at the centre after clamping, mm (> 0).
    double depth = 0.0;
    /// Support diameter, mm (> 0).
    double width = 0.0;
};

/// One hole: a disk of surface radius `radius` around (x, θ) on `wall` with no scan data.
struct SynthHole {
    Wall wall = Wall::kOuter;
    double x = 0.0;
    double theta = 0.0;
    double radius = 0.0;
};

/// The analytic pipe: radii, thickness and holes as exact functions of (x, θ).
class PipeModel {
   public:
    /// Throws ConfigError when the radii, wall or ovality are out of range (as SynthParams).
    /// Pits are taken as given (no clamping, overlap allowed: the sums are still exact).
    PipeModel(double length, double outer_radius, double wall, double ovality,
              std::vector<SynthPit> pits, std::vector<SynthHole> holes);

    /// Wall radius along the ray (x, θ), mm; θ in radians, any value (periodic).
    double OuterRadius(double x, double theta) const { return Radius(Wall::kOuter, x, theta); }
    double InnerRadius(double x, double theta) const { return Radius(Wall::kInner, x, theta); }
    double Radius(Wall wall, double x, double theta) const;
    /// Radius and its partial derivatives ∂r/∂x and ∂r/∂θ (mm, mm/mm, mm/rad).
    Eigen::Vector3d RadiusAndGradient(Wall wall, double x, double theta) const;
    /// OuterRadius − InnerRadius, mm.
    double Thickness(double x, double theta) const {
        return OuterRadius(x, theta) - InnerRadius(x, theta);
    }
    /// True when the wall point on ray (x, θ) lies inside a hole of that wall.
    bool InHole(double x, double theta, Wall wall) const;
    /// The wall point on ray (x, θ) in the pipe frame, mm.
    Eigen::Vector3d SurfacePoint(Wall wall, double x, double theta) const;
    /// Unit surface normal at the wall point on ray (x, θ): away from the axis on the outer
    /// wall, toward it on the inner wall.
    Eigen::Vector3d SurfaceNormal(Wall wall, double x, double theta) const;
    /// Depth of the pits of `wall` at (x, θ) before ovality, mm (P_o or P_i above).
    double PitDepth(Wall wall, double x, double theta) const;

    double length() const { return length_; }
    double ovality() const { return ovality_; }
    /// Nominal radius of a wall (R_o0 or R_i0), mm.
    double NominalRadius(Wall wall) const {
        return wall == Wall::kOuter ? outer_radius_ : inner_radius_;
    }
    const std::vector<SynthPit>& pits() const { return pits_; }
    const std::vector<SynthHole>& holes() const { return holes_; }

   private:
    double length_;
    double outer_radius_;
    double inner_radius_;
    double ovality_;
    std::vector<SynthPit> pits_;
    std::vector<SynthHole> holes_;
};

/// Draws the pits and holes of `params` (validated first) from its seed: pit centres uniform on
/// the pipe surface with non-overlapping supports, depths uniform in the range then clamped,
/// widths uniform; holes fully inside [0, length] and not overlapping one another. Throws
/// ConfigError when the features cannot be placed without overlap (too many or too large).
PipeModel MakePipeModel(const SynthParams& params);

/// The scan point density over the walls: ρ(x, θ) in [1, ratio] (relative units), smooth,
/// 2π-periodic in θ, the same function on both walls.
class DensityField {
   public:
    /// A field of max/min `ratio` (>= 1) over [0, length] × [0, 2π) with phases drawn from `seed`.
    DensityField(double length, double ratio, std::uint64_t seed);
    /// Relative density at (x, θ), in [1, ratio].
    double operator()(double x, double theta) const;
    double ratio() const { return ratio_; }

   private:
    struct Term {
        double kx;  ///< axial angular frequency, rad/mm
        int ktheta;
        double phase;
        double amplitude;
    };
    std::vector<Term> terms_;
    double ratio_;
    double g_min_ = 0.0;
    double g_max_ = 1.0;
    double Raw(double x, double theta) const;
};

/// What kind of outlier cluster (see SynthCluster).
enum class ClusterKind { kBeyondEnd, kOffOuterWall, kOffInnerWall };

/// An isotropic Gaussian blob of outlier points near one pipe end.
struct SynthCluster {
    ClusterKind kind = ClusterKind::kBeyondEnd;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    /// Standard deviation of the blob, mm.
    double sigma = 0.0;
    std::int64_t count = 0;
};

/// The scan and how its points split. Points are stored in this order: outer-wall points,
/// inner-wall points, cluster points (cluster by cluster), sparse outliers.
struct SynthScan {
    PointCloud cloud;
    std::vector<SynthCluster> clusters;
    std::int64_t outer_points = 0;
    std::int64_t inner_points = 0;
    std::int64_t cluster_points = 0;
    std::int64_t sparse_points = 0;
    /// Box the sparse outliers are drawn from: the pipe's bounds padded by 10 mm.
    Aabb sparse_box;
};

/// Samples the scan of `model` as described above: `params.points` points in total, of which
/// round(sparse_outliers · points) sparse outliers, the cluster points, and the rest on the walls
/// (split between the walls by their area × density). Parallel in fixed-size chunks, each with its
/// own seeded generator, so the result depends on the seed only. Throws ConfigError when the
/// outliers leave no points for the walls.
SynthScan SampleScan(const PipeModel& model, const DensityField& density,
                     const SynthParams& params);

/// Tessellates one wall on a regular (x, θ) vertex grid (steps adjusted down to divide
/// [0, length] and the full turn), every vertex exactly on the analytic surface (up to float32
/// rounding). Two triangles a cell, wound so normals point away from the axis on the outer wall
/// and toward it on the inner wall. Triangles whose (x, θ) centroid lies in a hole of that wall
/// are removed (with their unused vertices) so the mesh shows what was scanned.
/// Throws ConfigError when dx or dtheta_deg is not > 0.
TriangleMesh TessellateWall(const PipeModel& model, Wall wall, double dx, double dtheta_deg);

/// The truth map on `grid`: thickness, inner_radius and outer_radius from the model at every
/// pixel centre (also inside holes), hole_mask = 1 where either wall point of the ray is in a
/// hole. Metadata: units, source.
ThicknessMap TruthMap(const PipeModel& model, const MapGrid& grid);

/// Everything `pipewall synth` produces.
struct SynthPipe {
    SynthParams params;
    PipeModel model;
    DensityField density;
    SynthScan scan;
    /// Both walls in one mesh (outer wall's vertices and triangles first).
    TriangleMesh walls;
    TriangleMesh inner_wall;
    TriangleMesh outer_wall;
    ThicknessMap truth;
};

/// Which points of a scan a posed copy takes.
enum class ScanPart { kAll, kBore, kOutside };

/// The scan's points of `part` in the files' pose and units (SynthParams::PoseMatrix), computed in
/// double: the origin is the first point, so kilometre translations keep full precision. kBore:
/// inner-wall points, off-inner-wall clusters and the other clusters and sparse outliers inside
/// the mid-wall radius; kOutside: the rest.
PlacedPointCloud PosedScan(const SynthPipe& pipe, ScanPart part);

/// Validates `params` and generates the model, scan, wall meshes and truth map.
SynthPipe GenerateSynthPipe(const SynthParams& params);

/// The `synth.json` content: every parameter, the pits, holes and clusters generated, the point
/// and triangle counts and the truth map's grid and thickness range.
std::string SynthReportJson(const SynthPipe& pipe);

/// Writes `scan.ply`, `walls.ply`, `truth.exr`, `truth.png` and `synth.json` (and, with
/// split_walls, `bore.ply` and `outside.ply`) into `out_dir` (created if missing) as one
/// transaction: either all appear or none. Scans in a pose or other units are written with double
/// coordinates. Throws IoError on failure.
void WriteSynthOutputs(const SynthPipe& pipe, const std::string& out_dir);

}  // namespace pipewall
