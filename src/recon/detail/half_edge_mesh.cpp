#include "recon/detail/half_edge_mesh.h"

#include <OpenMesh/Core/System/omstream.hh>
#include <vector>

namespace pipewall::detail {

HalfEdgeImport ToHalfEdgeMesh(const TriangleMesh& mesh) {
    HalfEdgeImport out;
    std::vector<HalfEdgeMesh::VertexHandle> handles;
    handles.reserve(mesh.vertices.size());
    for (const Eigen::Vector3f& v : mesh.vertices) {
        handles.push_back(out.mesh.add_vertex(HalfEdgeMesh::Point(v.x(), v.y(), v.z())));
    }
    // A refused face is listed here; OpenMesh would also print a line per face to stderr. Its
    // error stream is switched off once (a thread-safe static), never toggled around a call.
    static const bool silenced = (omerr().disable(), true);
    static_cast<void>(silenced);
    for (std::size_t k = 0; k < mesh.triangles.size(); ++k) {
        const Eigen::Vector3i& t = mesh.triangles[k];
        const auto face = out.mesh.add_face(handles[t[0]], handles[t[1]], handles[t[2]]);
        if (!face.is_valid()) out.refused_triangles.push_back(k);
    }
    return out;
}

TriangleMesh ToTriangleMesh(const HalfEdgeMesh& mesh) {
    TriangleMesh out;
    out.vertices.reserve(mesh.n_vertices());
    for (const auto v : mesh.vertices()) {
        const HalfEdgeMesh::Point& p = mesh.point(v);
        out.vertices.emplace_back(p[0], p[1], p[2]);
    }
    out.triangles.reserve(mesh.n_faces());
    for (const auto f : mesh.faces()) {
        Eigen::Vector3i t;
        int corner = 0;
        for (const auto v : mesh.fv_range(f)) t[corner++] = v.idx();
        out.triangles.push_back(t);
    }
    return out;
}

std::size_t CountBoundaryLoops(const HalfEdgeMesh& mesh) {
    std::vector<bool> walked(mesh.n_halfedges(), false);
    std::size_t loops = 0;
    for (const auto start : mesh.halfedges()) {
        if (!mesh.is_boundary(start) || walked[start.idx()]) continue;
        ++loops;
        auto h = start;
        do {
            walked[h.idx()] = true;
            h = mesh.next_halfedge_handle(h);
        } while (h != start);
    }
    return loops;
}

}  // namespace pipewall::detail
