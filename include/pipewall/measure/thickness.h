#pragma once

#include <cstddef>

#include "pipewall/map/thickness_map.h"
#include "pipewall/measure/ray_caster.h"
#include "pipewall/types.h"

namespace pipewall {

/// Ray statistics of one MeasureThickness call. The hit classes count surface crossings along the
/// whole ray (`RadialHit::hit_count`); `rays_two_hits` is the paper's "Voxel[2]" figure (one
/// inner, one outer crossing) and the four classes add up to `rays`.
struct MeasureReport {
    std::size_t rays = 0;
    std::size_t rays_two_hits = 0;
    std::size_t rays_no_hit = 0;
    std::size_t rays_one_hit = 0;
    /// Rays with three or more crossings (spurious sheets, folds, debris in the bore).
    std::size_t rays_extra_hits = 0;
    /// Wall-clock time of the ray casting alone, s.
    double seconds = 0.0;
    double rays_per_second = 0.0;
};

/// Casts the radial ray pattern of `grid` with `caster` and builds the thickness map (paper §4.2):
/// `inner_radius` / `outer_radius` are the distances from the axis to each wall (NaN where that
/// wall was missed) and `thickness` = outer − inner where both were hit, NaN elsewhere.
/// metadata["mode"] is `caster.name()`. Fills `report` when given. Throws ConfigError for an
/// invalid grid.
ThicknessMap MeasureThickness(const RayCaster& caster, const MapGrid& grid,
                              MeasureReport* report = nullptr);

/// The map MeasureThickness makes from hits already cast on `grid` (e.g. hits that also feed the
/// octree statistics), with `mode` as the map's "mode" metadata. `report` gets the ray counts;
/// its timing fields stay 0. Throws Error when there is not one hit per grid cell.
ThicknessMap ThicknessFromHits(const MapGrid& grid, const std::vector<RadialHit>& hits,
                               const std::string& mode, MeasureReport* report = nullptr);

/// Median distance of the mesh vertices from the pipe axis, sqrt(y² + z²), mm: a robust wall
/// radius for choosing map defaults (e.g. the angular step from the outer arc length). Throws
/// InputError when the mesh has no vertices.
double MedianRadius(const TriangleMesh& mesh);

}  // namespace pipewall
