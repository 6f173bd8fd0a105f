#pragma once

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <cstddef>
#include <vector>

#include "pipewall/types.h"

namespace pipewall::detail {

/// OpenMesh's half-edge triangle mesh with float positions, as TriangleMesh holds them.
using HalfEdgeMesh = OpenMesh::TriMesh_ArrayKernelT<>;

/// A half-edge mesh and what it could not hold of the indexed mesh it was built from.
struct HalfEdgeImport {
    HalfEdgeMesh mesh;
    /// Indices (ascending) of the triangles OpenMesh refused: a third face on an edge, a face that
    /// would join two fans at a vertex, or a repeated vertex. They are left out, so any refusal
    /// means the input is not a manifold and the half-edge figures describe only its manifold
    /// part. Face k of `mesh` is the k-th input triangle not refused.
    std::vector<std::size_t> refused_triangles;
};

/// `mesh` as a half-edge mesh, vertex i of the input being vertex i of the output.
HalfEdgeImport ToHalfEdgeMesh(const TriangleMesh& mesh);

/// The faces of `mesh` (garbage-collected) as an indexed mesh.
TriangleMesh ToTriangleMesh(const HalfEdgeMesh& mesh);

/// Closed loops of boundary half-edges: one per hole, plus one per open end of a tube.
std::size_t CountBoundaryLoops(const HalfEdgeMesh& mesh);

}  // namespace pipewall::detail
