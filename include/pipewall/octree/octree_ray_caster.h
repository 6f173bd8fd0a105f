#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/measure/ray_caster.h"
#include "pipewall/measure/thickness.h"
#include "pipewall/types.h"

namespace pipewall {

/// Where a ray's walls are placed inside their wall voxels (see OctreeRayCaster).
enum class OctreeHit {
    kVoxelCentre,  ///< at the voxel's centre: the paper's rule, quantised to the lattice
    kSurface,      ///< where the ray meets the surface the voxel's points describe (sub-voxel)
};

/// Parameters of the octree caster (paper §4, the "octree" mode).
struct OctreeParams {
    /// Edge length v of the smallest (leaf) voxel, mm, > 0. The paper sweeps 3.0 down to 0.6.
    double voxel_resolution = 1.0;
    /// Only voxels whose centre lies at most this far along the ray count, mm, > 0. The default
    /// (+inf) lets every ray run to the edge of the octree's bounding cube, as in paper §4.2.
    double max_range = std::numeric_limits<double>::infinity();
    /// Where the inner and outer wall are placed inside the voxel that gives each (the rule in
    /// OctreeRayCaster); the paper's voxel centre by default.
    OctreeHit hit = OctreeHit::kVoxelCentre;
    /// Spread rays over TBB worker threads; the result does not depend on it.
    bool parallel = true;

    /// Throws ConfigError unless voxel_resolution > 0 (finite), max_range > 0 and hit is one of
    /// the OctreeHit values.
    void Validate() const;
};

/// The paper's baseline: radial rays cast through a voxelised point cloud with PCL's
/// `OctreePointCloudSearch::getIntersectedVoxelCenters` (paper §4.2; traversal after Revelles et
/// al. 2000). The cloud is either the filtered scan or the upsampled one (reconstructed mesh
/// vertices, paper §3).
///
/// Voxel lattice: leaf voxels are cubes of edge v whose centres sit at integer multiples of v in
/// the pipe frame, so the axis (y = z = 0) is a line of voxel centres and a ray at θ = k·90° runs
/// along a row of centres rather than along voxel faces. The octree's bounding cube starts at the
/// lowest occupied voxel on each axis and has the smallest power-of-two edge that holds the cloud.
/// (PCL's default anchors the lattice on the first point added; fixing it makes the result
/// independent of point order.) Internally the cloud
/// is shifted along x by a multiple of v near the centre of its x extent, computed in double, so
/// a scan far from the origin keeps float precision; the shift is invisible in the results.
///
/// Counting and thickness rule, per ray from (x_i, 0, 0) along d = (0, cos θ_j, sin θ_j):
/// - The intersected voxels are the occupied leaf voxels PCL reports for the ray, restricted to
///   those whose centre c has t = (c − origin)·d in (0, max_range]. PCL's traversal treats the
///   ray as a half-line (nodes left behind the origin are pruned) but keeps a voxel that contains
///   the origin; the t > 0 rule drops that one too.
/// - `RadialHit::hit_count` = the number of intersected voxels (not surface crossings). 0 is the
///   paper's "zero voxel intersection"; 2 is "Voxel[2]" (one inner and one outer wall voxel).
/// - The voxels are ordered by t and split into clusters wherever consecutive t differ by more
///   than √3·v: voxels that touch (even at a corner) have centres at most √3·v apart, so a larger
///   step means empty space between them.
/// - Two or more clusters: inner = t of the first voxel of the first cluster, outer = t of the
///   last voxel of the last cluster; clusters in between (debris, spurious sheets) are ignored.
/// - One cluster whose span (last t − first t) exceeds 2·v: a wall too thin to leave a gap;
///   inner = first t, outer = last t. A single surface seen along a near-normal ray spans at most
///   about √3·v, so a narrower cluster is one wall only: inner = first t, outer = +inf (no
///   thickness, as it cannot be told whether that wall was the inner or the outer one).
/// - No voxel: inner = outer = +inf.
/// With `hit` = kVoxelCentre, inner and outer are these voxel-centre t values: distances are
/// quantised to voxel centres (the paper's behaviour), so the thickness error is of the order of
/// v and shrinks with it, whatever the cloud.
///
/// With `hit` = kSurface the voxels, clusters and hit_count are the same, and so is which walls a
/// ray finds; only the two distances change. The voxel that gave inner (the first of the first
/// cluster) and the one that gave outer (the last of the last cluster) are each replaced by an
/// estimate from the cloud points inside that voxel (the octree leaf's points):
/// - cloud with normals (`has_normals()`): the point nearest the ray's line (ties: the
///   lexicographically smallest position) and the ray's intersection with its tangent plane,
///   t = n·(p − origin) / (n·d). When the plane is near-parallel to the ray (|n·d| < 0.2) or the
///   intersection lies more than v/2 outside the voxel (any axis), that point's projection
///   t = (p − origin)·d instead. Normals need not be oriented.
/// - cloud without normals: the mean of (p − origin)·d over the voxel's points.
/// The first keeps the sub-voxel position of a surface seen obliquely; the mean is unbiased for a
/// surface normal to the ray and averages the scan noise. Either way the result does not depend
/// on the order of the points. What it costs: the caster keeps a copy of the normals (12 bytes a
/// point), and each ray with a wall makes one or two extra leaf look-ups (tree depth) plus a
/// pass over the points of those voxels.
///
/// Thread-safe: CastRadial only reads the octree.
class OctreeRayCaster : public RayCaster {
   public:
    /// Builds the octree over `cloud` (pipe frame, mm); its normals are read only for
    /// `hit` = kSurface. Throws ConfigError for invalid `params`,
    /// InputError when the cloud is empty or has a non-finite coordinate (PCL would skip such
    /// points silently), and InputError when it is so large in v units that the octree would
    /// exceed PCL's maximum depth.
    explicit OctreeRayCaster(const PointCloud& cloud, const OctreeParams& params = {});
    ~OctreeRayCaster() override;
    /// Movable, not copyable; a moved-from caster may only be destroyed or assigned to.
    OctreeRayCaster(OctreeRayCaster&&) noexcept;
    OctreeRayCaster& operator=(OctreeRayCaster&&) noexcept;

    /// One RadialHit per grid cell, row-major, following the rule above. Throws ConfigError for
    /// an invalid grid.
    std::vector<RadialHit> CastRadial(const MapGrid& grid) const override;
    /// "octree".
    std::string name() const override;

    /// The parameters the octree was built with.
    const OctreeParams& params() const;
    /// Occupied leaf voxels (octree leaf nodes).
    std::size_t leaf_count() const;
    /// Branch (inner) nodes of the octree, root included.
    std::size_t branch_count() const;
    /// Levels below the root; the bounding cube has edge 2^depth · v.
    int tree_depth() const;

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// The octree figures the paper plots against v (Figures 6–8) for one CastRadial result.
struct OctreeStats {
    /// Occupied voxels (leaf nodes), Figure 6.
    std::size_t leaf_count = 0;
    /// Branch nodes, a measure of the octree's size.
    std::size_t branch_count = 0;
    /// The paper's upper bound on ray-casting intersections (§4.2: "the number of occupied voxels
    /// ... determine[s] an upper bound on the maximum number of ray casting intersections"), i.e.
    /// equal to leaf_count; kept as its own figure to match the paper's reporting.
    std::size_t max_possible_intersections = 0;
    /// Rays cast; = voxel2_count + zero_count + other_count.
    std::size_t rays = 0;
    /// Rays with exactly two intersected voxels, "Voxel[2]" (Figure 7).
    std::size_t voxel2_count = 0;
    /// Rays with no intersected voxel (Figure 8).
    std::size_t zero_count = 0;
    /// Rays with one or with three or more intersected voxels.
    std::size_t other_count = 0;
    /// Sum of hit_count over all rays.
    std::size_t total_intersections = 0;
};

/// Combines the caster's octree size with the classification of `hits` (a result of
/// `caster.CastRadial`) by `RadialHit::hit_count`.
OctreeStats ComputeOctreeStats(const OctreeRayCaster& caster, const std::vector<RadialHit>& hits);

/// One octree measurement of `cloud` on `grid`: the map, the paper's octree figures of the same
/// cast, and the time of each part. `run` and `sweep` both measure through it.
struct OctreeMeasurement {
    ThicknessMap map;
    OctreeStats stats;
    MeasureReport report;  ///< ray classes; seconds and rays_per_second of the cast alone
    double build_seconds = 0.0;  ///< voxelising the cloud
};

/// Builds the octree of `cloud` (OctreeRayCaster), casts the radial rays of `grid` once and
/// derives both the map (ThicknessFromHits) and OctreeStats from that one cast. Throws as the
/// caster does.
OctreeMeasurement MeasureWithOctree(const PointCloud& cloud, const MapGrid& grid,
                                    const OctreeParams& params);

/// Lattice spacing of an upsampled cloud (UpsampleWall) dense enough for voxels of edge v: v / 3.
/// A radial ray meets a wall in the voxel where it crosses it; that voxel holds a lattice point
/// unless the wall only clips one of its edges there, which at s = v/3 leaves well under 1 % of
/// the rays without a voxel (benchmarks/results/paper_sweep.md), while each halving of s costs 4×
/// the points. Throws ConfigError unless v > 0.
double OctreeCloudSpacing(double voxel_resolution);

/// The paper's ray pattern for voxel size v (§4.2): Δx = v/2 and an angular step whose arc on the
/// outer wall, outer_radius·Δθ, is v/2 (Nyquist), rows covering [x_min, x_max] as GridCovering
/// does. Throws ConfigError when v <= 0, outer_radius <= 0 or the range is shorter than v/2.
MapGrid NyquistGridForVoxel(double x_min, double x_max, double voxel_resolution,
                            double outer_radius);

}  // namespace pipewall
