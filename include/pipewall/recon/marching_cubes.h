#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>

#include "pipewall/recon/implicit_field.h"
#include "pipewall/types.h"

namespace pipewall {

/// Settings of the sparse narrow-band marching cubes (RIMLS.md §3, §5).
///
/// The grid covers the bounding box of the field's support balls plus one cell; only blocks of
/// `block_size`³ cells that a support ball touches are visited, and inside them only corners that
/// lie in a ball are evaluated.
///
/// Validity rule: a cell is polygonised when at least `min_valid_corners` of its 8 corners have a
/// defined field value. Its undefined corners then get a value extrapolated to first order from
/// every defined corner d of their 3×3×3 neighbourhood, f(c) ≈ mean(f(d) + ∇f(d)·(c − d)). The
/// extrapolated value depends only on the corner (never on the cell or block asking), so cells
/// stay consistent and the mesh stays closed. With 1 (the default) a cell coarser than the field's
/// domain still meshes: every grid edge the surface crosses has an end within Δ/2 + s/√2 of a
/// sample, i.e. within the support radius ρ ≈ 2.2 s for Δ ≤ 2.5 s. 8 reproduces MeshLab's rule
/// (no extrapolation; it shreds the surface once Δ > 1.2 s).
struct MarchingCubesParams {
    /// Cells along the largest side of the support balls' bounding box, >= 1; used when
    /// `cell_size` is 0 (paper: 1800-2400).
    int grid_resolution = 256;
    /// Cell edge length, mm, >= 0; a positive value overrides `grid_resolution`.
    double cell_size = 0.0;
    /// Cells along each side of a block, the unit of sparsity and of parallel work, 4..128.
    int block_size = 32;
    /// Minimum number of defined corners for a cell to be polygonised, 1..8 (see above).
    int min_valid_corners = 1;
    /// Move every vertex onto the zero set with ImplicitField::Project.
    bool project_vertices = true;
    /// A projection that moves a vertex farther than this many cells is rejected (the vertex keeps
    /// its marching-cubes position and counts as a failed projection), > 0.
    double max_projection_shift_cells = 2.0;
    /// Width of the evaluated band: corners are evaluated inside balls of this fraction of each
    /// support radius (never less than one cell diagonal, never more than the support), in (0, 1].
    /// The zero set lies within noise of the samples, so the outer part of a support ball only
    /// costs evaluations; 1 evaluates the whole domain.
    double band_fraction = 1.0;

    /// Throws ConfigError (`recon.marching_cubes: <what>, got <value>`) when out of range.
    void Validate() const;
};

/// What one extraction did.
struct MarchingCubesReport {
    /// Cell edge length used, mm.
    double cell_size = 0.0;
    /// Grid origin (corner (0,0,0)), mm, and cells per axis (a multiple of the block size).
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    Eigen::Matrix<std::int64_t, 3, 1> cells = Eigen::Matrix<std::int64_t, 3, 1>::Zero();
    /// Blocks touched by a support ball, out of all blocks of the grid.
    std::size_t active_blocks = 0;
    std::size_t total_blocks = 0;
    /// Field evaluations at grid corners (corners on shared block faces count once per block).
    std::size_t evaluated_corners = 0;
    /// Evaluated corners where the field was defined (finite value).
    std::size_t defined_corners = 0;
    /// Undefined corners that received an extrapolated value (counted once per block).
    std::size_t extrapolated_corners = 0;
    /// Evaluate() returned true with a non-finite value or gradient (treated as undefined).
    std::size_t non_finite_values = 0;
    /// Output vertices and triangles.
    std::size_t vertices = 0;
    std::size_t triangles = 0;
    /// Vertices whose projection failed or was rejected; they keep their marching-cubes position.
    std::size_t projection_failures = 0;
    /// Wall-clock seconds: corner evaluation and polygonisation, welding, projection, total.
    double extract_seconds = 0.0;
    double weld_seconds = 0.0;
    double project_seconds = 0.0;
    double seconds = 0.0;
};

/// Output of ExtractIsoSurface.
struct MarchingCubesResult {
    /// Triangles wound counter-clockwise seen from the side of positive f.
    TriangleMesh mesh;
    MarchingCubesReport report;
};

/// Receives the fraction of blocks done, in [0, 1], non-decreasing. Called from worker threads,
/// one call at a time.
using MarchingCubesProgress = std::function<void(double fraction)>;

/// Extracts the zero set of `field` inside its support balls. Deterministic: the same field and
/// params give the same mesh, bit for bit, whatever the number of threads. Every output
/// coordinate is finite. Throws ConfigError for bad params or a grid whose corner ids would not
/// fit in 64 bits, InputError when the field has no support balls or a non-finite ball.
MarchingCubesResult ExtractIsoSurface(const ImplicitField& field,
                                      const MarchingCubesParams& params = {},
                                      const MarchingCubesProgress& progress = {});

}  // namespace pipewall
