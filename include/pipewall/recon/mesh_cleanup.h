#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "pipewall/types.h"

namespace pipewall {

/// Settings of CleanMesh. A connected component is removed only when it is small on *both*
/// counts: fewer faces than `min_component_fraction` × the largest component's and less area than
/// `min_component_area`. MeshLab deletes everything below 10 % of the largest component, which
/// silently drops separate wall patches of a pipe scanned in pieces (RIMLS.md pitfall 7); the
/// defaults here only catch the small sheets that flipped normals or outlier clusters grow.
struct MeshCleanupParams {
    /// Relative face-count threshold, in [0, 1]; 0 keeps every component.
    double min_component_fraction = 0.01;
    /// Absolute area threshold, mm², >= 0 (25 mm² = a 5 mm × 5 mm patch).
    double min_component_area = 25.0;

    /// Throws ConfigError (`recon.mesh_cleanup: <what>, got <value>`) when out of range.
    void Validate() const;
};

/// One connected component that CleanMesh removed.
struct RemovedComponent {
    std::size_t faces = 0;
    /// Surface area, mm².
    double area = 0.0;
    /// Area-weighted centroid, mm.
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
};

/// What CleanMesh changed.
struct MeshCleanupReport {
    /// Vertices merged into an earlier vertex with the bit-identical position.
    std::size_t merged_vertices = 0;
    /// Triangles dropped because two of their corners were the same vertex (after merging).
    std::size_t degenerate_triangles = 0;
    /// Connected components (sharing vertices) before and after the removal.
    std::size_t components_before = 0;
    std::size_t components_after = 0;
    /// Faces of the largest component.
    std::size_t largest_component_faces = 0;
    /// The removed components in order of their first triangle, and their total face count.
    std::vector<RemovedComponent> removed_components;
    std::size_t removed_component_faces = 0;
    /// Vertices no longer used by any triangle, dropped at the end.
    std::size_t unreferenced_vertices = 0;
};

/// Merges duplicate vertices, drops degenerate triangles and small components, then compacts the
/// vertex array. Surviving triangles keep their order and winding; surviving vertices keep their
/// relative order. Throws ConfigError for bad params, InputError for an index out of range.
MeshCleanupReport CleanMesh(TriangleMesh& mesh, const MeshCleanupParams& params = {});

/// Edge and component counts of an indexed triangle mesh.
struct MeshTopology {
    /// Distinct undirected edges.
    std::size_t edges = 0;
    /// Edges used by exactly one triangle.
    std::size_t boundary_edges = 0;
    /// Edges used by more than two triangles.
    std::size_t non_manifold_edges = 0;
    /// Edges used by two triangles in the same direction (inconsistent winding).
    std::size_t misoriented_edges = 0;
    /// Connected components of triangles (sharing vertices).
    std::size_t components = 0;
    /// Closed loops of boundary edges in the half-edge structure: one per hole of the surface,
    /// plus one per open end (an open tube has 2).
    std::size_t boundary_loops = 0;
    /// Triangles the half-edge structure cannot hold (a third face on an edge, or two fans
    /// meeting at a vertex); boundary_loops counts the surface without them.
    std::size_t non_manifold_triangles = 0;

    /// Closed, manifold and consistently oriented.
    bool watertight() const {
        return boundary_edges == 0 && non_manifold_edges == 0 && misoriented_edges == 0 &&
               non_manifold_triangles == 0;
    }
};

/// Counts edges by use, components and boundary loops. Throws InputError for an index out of range.
MeshTopology AnalyzeTopology(const TriangleMesh& mesh);

}  // namespace pipewall
