#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>

#include "pipewall/recon/rimls.h"
#include "pipewall/types.h"

namespace pipewall {

/// Settings of the MLS upsampling (paper §3: "an accurately upsampled point cloud that retains the
/// fine details"): a dense, uniform point set on a wall's RIMLS surface.
///
/// The points sit on a lattice in the wall's own (x, θ) parameters: rows x_k = (k + 1/4)·s and
/// columns θ_l = (l + 1/4)·Δθ with r̄·Δθ ≈ s (r̄ the wall mesh's mean radius, Δθ dividing the full
/// turn), so the radial rays of a thickness map or an octree find the same density everywhere. The
/// quarter offsets keep lattice points off the faces of voxels whose edge is a whole multiple of s
/// (the octree's lattice of faces sits at odd multiples of v/2).
///
/// The lattice spacing s, in order of precedence: `grid_resolution` R > 0 makes s the cell of the
/// paper's marching-cubes grid, the wall's largest bounding-box side / R; else a set `spacing`;
/// else s = sqrt(wall mesh area / (`factor` × wall points)), so that the wall gets about `factor`
/// lattice points per scan point whatever the scan's density.
struct UpsamplingParams {
    /// Lattice spacing s, mm, >= 0.01; NaN = derived (see above).
    double spacing = std::numeric_limits<double>::quiet_NaN();
    /// R: s = the wall's largest bounding-box side / R (paper: 1800–2400); 0 = not used,
    /// in [0, 100000].
    int grid_resolution = 0;
    /// Lattice points per wall point when s is derived, > 0. 5 puts about five points where the
    /// voxel-filtered scan has one, the paper's ×2–×3 and more: enough for octree voxels down to
    /// about 3 × s.
    double factor = 5.0;
    /// A lattice point is kept only where its nearest wall sample lies within this many of that
    /// sample's h_i (h ≈ 1.1 × the data's local spacing, more at a hole's rim), > 0. The RIMLS
    /// surface runs about F·h past the data, curls away from it at hole rims and bridges small
    /// holes: points there would be invented wall. Between the samples of a voxel-filtered scan a
    /// lattice point is within 0.9 h of one (all but 0.02 % on the 2 M point synth pipe), so 1 h
    /// trims only past the data: about 1.5 spacings into a hole, like the map's coverage mask.
    double max_sample_distance = 1.0;
    /// Most lattice nodes a wall may have, >= 1: a spacing that would exceed it is refused (naming
    /// the key that set it) before anything is allocated. 10^8 nodes hold up to 2.4 GB of points.
    std::int64_t max_points = 100000000;
    /// Axial window of the lattice, mm; NaN = the axial extent of the field's samples (of the
    /// mesh without a field): past the scan's ends there is no wall to sample, only the surface's
    /// overshoot. A caller that needs points only along part of the pipe (the sweep's map window)
    /// narrows it here; not a config key.
    double x_min = std::numeric_limits<double>::quiet_NaN();
    double x_max = std::numeric_limits<double>::quiet_NaN();

    /// Throws ConfigError (`upsampling.<key>: <what>, got <value>`) when out of range.
    void Validate() const;
};

/// What one wall's upsampling did.
struct UpsamplingReport {
    /// Lattice spacing s along x, mm, and the angular step, degrees.
    double spacing = 0.0;
    double dtheta_deg = 0.0;
    /// Which key set s: "grid_resolution", "spacing" or "factor".
    const char* spacing_from = "";
    /// Wall samples (the RIMLS field's points; the mesh's vertices without a field).
    std::size_t points_in = 0;
    /// Lattice nodes in the window, and how many of them the wall mesh covers (seeds).
    std::size_t lattice_nodes = 0;
    std::size_t seeds = 0;
    /// Seeds dropped: farther than max_sample_distance from the data, or where the field is
    /// undefined or its projection fails.
    std::size_t uncovered = 0;
    std::size_t projection_failures = 0;
    /// Seeds whose first Newton step left them more than 2 % of h off the surface, so that the
    /// field's full projection ran.
    std::size_t refined = 0;
    /// Output points.
    std::size_t points_out = 0;
    double seconds = 0.0;

    double factor() const {
        return points_in > 0 ? static_cast<double>(points_out) / points_in : 0.0;
    }
};

/// One wall's upsampled points (with unit normals, oriented as the field's: toward positive f) and
/// what was done.
struct UpsampledWall {
    PointCloud points;
    UpsamplingReport report;
};

/// Receives the fraction of lattice rows done, in [0, 1], non-decreasing; one call at a time.
using UpsamplingProgress = std::function<void(double fraction)>;

/// Where several mesh pieces lie over one lattice node (a fold, a debris sheet, or both walls in
/// one mesh), which one gives the node its point: the one nearest the axis there, or the one
/// farthest from it. A wall's own mesh takes the piece toward the material (the inner wall its
/// outermost, the outer wall its innermost), as the thickness rays do; a mesh holding both walls
/// gives the inner wall its innermost and the outer wall its outermost piece.
enum class RadialLayer { kInnermost, kOutermost };

/// The layer of a wall's own mesh: toward the material.
inline RadialLayer MaterialSide(Wall wall) {
    return wall == Wall::kInner ? RadialLayer::kOutermost : RadialLayer::kInnermost;
}

/// Places the lattice of `params` on `wall_mesh` (pipe frame, mm: the wall around the x axis) and,
/// with a `field`, moves every seed onto the field's zero set by a Newton step (the field's full
/// Project where the step leaves it off the surface), takes the unit gradient as its normal and
/// drops seeds away from the field's samples (max_sample_distance). Without a field the mesh is
/// taken as the surface: its points and triangle normals. A lattice node takes its seed from the
/// mesh triangle over it in (x, θ) of the `layer` (ties to the lowest-numbered triangle), so the
/// output has at most one point per node, row by row in x then θ; deterministic whatever the
/// number of threads. Throws ConfigError for bad params or a lattice above max_points (naming the
/// key that set the spacing), InputError when the mesh has no triangles or a non-finite vertex,
/// or lies on the axis.
UpsampledWall UpsampleWall(const TriangleMesh& wall_mesh, const RimlsField* field,
                           RadialLayer layer, const UpsamplingParams& params,
                           const UpsamplingProgress& progress = {});

/// The walls of given meshes (no scan, so no field: the meshes are the surface), inner wall
/// first: from separate `inner` and `outer` meshes, each from the side toward the material; from
/// one mesh `both` holding the two walls (when it is not empty), the inner wall from its innermost
/// and the outer wall from its outermost piece, so a node where one wall has a hole gives the
/// other wall's point to both. Same errors as UpsampleWall.
std::array<UpsampledWall, 2> UpsampleMeshWalls(const TriangleMesh& inner, const TriangleMesh& outer,
                                               const TriangleMesh& both,
                                               const UpsamplingParams& params);

}  // namespace pipewall
