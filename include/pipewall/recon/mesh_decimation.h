#pragma once

#include <cstddef>

#include "pipewall/types.h"

namespace pipewall {

/// What DecimateWithinTolerance did.
struct MeshDecimationReport {
    /// The bound asked for, mm.
    double tolerance = 0.0;
    std::size_t triangles_in = 0;
    std::size_t triangles_out = 0;
    std::size_t vertices_in = 0;
    std::size_t vertices_out = 0;
    /// Triangles a half-edge structure cannot hold (a third face on an edge, two fans meeting at
    /// a vertex, a repeated corner): written as they are, their corners kept, never decimated
    /// (0 when nothing was decimated).
    std::size_t kept_non_manifold_triangles = 0;
    /// Edge collapses made.
    std::size_t collapses = 0;
    double seconds = 0.0;
};

/// Output of DecimateWithinTolerance.
struct MeshDecimationResult {
    TriangleMesh mesh;
    MeshDecimationReport report;
};

/// A smaller mesh within `tolerance` (mm) of `mesh` both ways: every point of the input surface
/// lies within `tolerance` of the output surface and every point of the output within `tolerance`
/// of the input (two-sided Hausdorff distance <= tolerance). The bound holds by construction, not
/// by sampling: each collapse is certified against the input triangles before it is made (in
/// double from the float vertices, so up to rounding of about 1e-12 mm).
///
/// Half-edge collapses in quadric-error order (Garland and Heckbert 1997, OpenMesh's Decimater)
/// until no collapse passes the certificate; the output's vertices are input vertices (relative
/// order kept), its triangles keep the input's winding. Boundary vertices (open ends, holes), the
/// corners of degenerate triangles and of triangles a half-edge structure cannot hold are never
/// removed, so every boundary loop is kept edge for edge and non-manifold parts are written as
/// they came. Unreferenced vertices are dropped. One thread: on R = 2400 marching-cubes walls
/// about 30-55 µs CPU per input triangle (more at larger tolerances, where more of them go) and
/// about 380 bytes per input triangle at the peak (benchmarks/results/mesh_decimation.md).
///
/// `tolerance` 0 returns `mesh` unchanged. Throws ConfigError (`recon.mesh_decimation: tolerance
/// must be a finite number >= 0, got <value>`) for a negative, NaN or infinite tolerance, and
/// InputError for a triangle indexing a missing vertex.
MeshDecimationResult DecimateWithinTolerance(const TriangleMesh& mesh, double tolerance);

}  // namespace pipewall
