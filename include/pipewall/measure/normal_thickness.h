#pragma once

#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/types.h"

namespace pipewall {

/// The normal (minimum) wall thickness beside the radial one: for every pixel whose ray met both
/// walls, the distance from its inner-wall point (x, r_in cos θ, r_in sin θ) to the nearest point
/// of `outer_wall` (the least over its triangles of a double-precision closest-point distance;
/// a degenerate triangle that yields none is left to its neighbours), found through a grid of the
/// triangles over (x, θ) that keeps each cell's range of radius, the search bounded by the pixel's
/// radial thickness (the outer hit is on the mesh, so nothing nearer can lie beyond it). Where the
/// walls are parallel and tilted by α to the ray it is the radial thickness × cos α; at a pit's
/// flank it is the shorter way through the metal that an ultrasonic probe would measure. Returns
/// a grid-sized layer, NaN where the radial thickness is; the same on any number of threads. The
/// mesh is in the pipe frame (mm). Throws InputError when the map has no radius layers or the
/// mesh is empty or broken.
std::vector<float> NormalThickness(const ThicknessMap& map, const TriangleMesh& outer_wall);

}  // namespace pipewall
