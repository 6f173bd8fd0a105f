#include "pipewall/recon/mesh_cleanup.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/radix_sort.h"
#include "pipewall/error.h"
#include "recon/detail/half_edge_mesh.h"
#include "recon/detail/mesh_indices.h"

namespace pipewall {

namespace {

constexpr const char* kWhere = "recon.mesh_cleanup";

class UnionFind {
   public:
    explicit UnionFind(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
    std::uint32_t Find(std::uint32_t x) {
        while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
        return x;
    }
    void Unite(std::uint32_t a, std::uint32_t b) {
        a = Find(a);
        b = Find(b);
        if (a != b) parent_[std::max(a, b)] = std::min(a, b);
    }

   private:
    std::vector<std::uint32_t> parent_;
};

// Component id (0, 1, ... in order of first triangle) of every triangle; returns the count.
std::size_t LabelComponents(const TriangleMesh& mesh, std::vector<std::uint32_t>& label) {
    UnionFind sets(mesh.vertices.size());
    for (const auto& t : mesh.triangles) {
        sets.Unite(static_cast<std::uint32_t>(t[0]), static_cast<std::uint32_t>(t[1]));
        sets.Unite(static_cast<std::uint32_t>(t[1]), static_cast<std::uint32_t>(t[2]));
    }
    std::vector<std::uint32_t> id_of_root(mesh.vertices.size(), UINT32_MAX);
    label.resize(mesh.triangles.size());
    std::uint32_t count = 0;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        const std::uint32_t root = sets.Find(static_cast<std::uint32_t>(mesh.triangles[t][0]));
        if (id_of_root[root] == UINT32_MAX) id_of_root[root] = count++;
        label[t] = id_of_root[root];
    }
    return count;
}

// Counts of the mesh's undirected edges by use (edges, boundary, non-manifold, misoriented).
MeshTopology CountEdgeUses(const TriangleMesh& mesh) {
    // Each directed edge a -> b as the undirected key min × n + max and its direction.
    struct DirectedEdge {
        std::uint64_t key;
        bool from_larger;
    };
    const std::uint64_t n = mesh.vertices.size();
    detail::UninitializedVector<DirectedEdge> edges(mesh.triangles.size() * 3);
    tbb::parallel_for(std::size_t{0}, mesh.triangles.size(), [&](std::size_t t) {
        for (int e = 0; e < 3; ++e) {
            const auto a = static_cast<std::uint32_t>(mesh.triangles[t][e]);
            const auto b = static_cast<std::uint32_t>(mesh.triangles[t][(e + 1) % 3]);
            edges[3 * t + e] = {std::min(a, b) * n + std::max(a, b), a > b};
        }
    });
    detail::RadixSortByKey(edges, n == 0 ? 0 : n * n - 1,
                           [](const DirectedEdge& e) { return e.key; });
    MeshTopology topo;
    for (std::size_t i = 0; i < edges.size();) {
        std::size_t j = i;
        while (j < edges.size() && edges[j].key == edges[i].key) ++j;
        ++topo.edges;
        const std::size_t uses = j - i;
        if (uses == 1) ++topo.boundary_edges;
        if (uses > 2) ++topo.non_manifold_edges;
        if (uses == 2 && edges[i].from_larger == edges[i + 1].from_larger) ++topo.misoriented_edges;
        i = j;
    }
    return topo;
}

// The triangles around every vertex: those of vertex v are corner[first[v]] to
// corner[first[v + 1]], each as 3 × triangle + the vertex's corner in it.
struct VertexTriangles {
    std::vector<std::uint32_t> first;
    std::vector<std::uint32_t> corner;
};

VertexTriangles TrianglesAroundVertices(const TriangleMesh& mesh) {
    VertexTriangles around;
    around.first.assign(mesh.vertices.size() + 1, 0);
    for (const auto& t : mesh.triangles)
        for (int e = 0; e < 3; ++e) ++around.first[t[e] + 1];
    std::partial_sum(around.first.begin(), around.first.end(), around.first.begin());
    around.corner.resize(mesh.triangles.size() * 3);
    std::vector<std::uint32_t> next(around.first.begin(), around.first.end() - 1);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
        for (int e = 0; e < 3; ++e)
            around.corner[next[mesh.triangles[t][e]]++] = static_cast<std::uint32_t>(3 * t + e);
    return around;
}

constexpr std::uint32_t kNoVertex = std::numeric_limits<std::uint32_t>::max();

// The far end of one vertex's fan from its link (triangle (v, b, c) gives the arc b -> c; no two
// arcs share a tail or a head): the head of the path's last arc, kNoVertex when the fan is
// closed, nullopt when the arcs make more than one fan.
std::optional<std::uint32_t> FanEnd(
    const std::vector<std::pair<std::uint32_t, std::uint32_t>>& arcs) {
    const auto arc_from = [&](std::uint32_t from) {
        return std::find_if(arcs.begin(), arcs.end(),
                            [from](const auto& arc) { return arc.first == from; });
    };
    // A path starts at the arc whose tail no arc leads to; a closed fan anywhere.
    auto at = std::find_if(arcs.begin(), arcs.end(), [&](const auto& arc) {
        return std::none_of(arcs.begin(), arcs.end(),
                            [&](const auto& other) { return other.second == arc.first; });
    });
    const bool closed = at == arcs.end();
    if (closed) at = arcs.begin();
    const std::uint32_t start = at->first;
    std::uint32_t end = at->second;
    std::size_t walked = 1;
    for (auto step = arc_from(end); step != arcs.end() && end != start; step = arc_from(end)) {
        end = step->second;
        ++walked;
    }
    if (walked != arcs.size()) return std::nullopt;
    return closed ? kNoVertex : end;
}

// Where every edge has at most two uses in opposite directions (checked by the caller) and every
// vertex's triangles make one fan, OpenMesh holds the whole mesh, and each boundary vertex has
// one outgoing boundary half-edge, to the far end of its fan: the boundary loops are the cycles
// of that map. The half-edge import took 3/4 of AnalyzeTopology's time on a wall mesh; a
// degenerate triangle or a vertex where fans meet (nullopt) still goes through it.
std::optional<std::size_t> ManifoldBoundaryLoops(const TriangleMesh& mesh) {
    for (const auto& t : mesh.triangles)
        if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) return std::nullopt;
    const VertexTriangles around = TrianglesAroundVertices(mesh);
    const std::size_t n = mesh.vertices.size();
    std::vector<std::uint32_t> boundary_next(n, kNoVertex);
    std::atomic<bool> one_fan_each{true};
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& range) {
        std::vector<std::pair<std::uint32_t, std::uint32_t>> arcs;
        for (std::size_t v = range.begin(); v != range.end() && one_fan_each; ++v) {
            arcs.clear();
            for (std::uint32_t k = around.first[v]; k < around.first[v + 1]; ++k) {
                const Eigen::Vector3i& t = mesh.triangles[around.corner[k] / 3];
                const int corner = static_cast<int>(around.corner[k] % 3);
                arcs.emplace_back(t[(corner + 1) % 3], t[(corner + 2) % 3]);
            }
            if (arcs.empty()) continue;
            const std::optional<std::uint32_t> end = FanEnd(arcs);
            if (end)
                boundary_next[v] = *end;
            else
                one_fan_each = false;
        }
    });
    if (!one_fan_each) return std::nullopt;
    std::size_t loops = 0;
    std::vector<char> walked(n, 0);
    for (std::size_t v = 0; v < n; ++v) {
        if (boundary_next[v] == kNoVertex || walked[v]) continue;
        ++loops;
        for (auto u = static_cast<std::uint32_t>(v); u != kNoVertex && !walked[u];
             u = boundary_next[u])
            walked[u] = 1;
    }
    return loops;
}

// Maps every vertex to the first vertex with the bit-identical position.
std::size_t MergeDuplicates(TriangleMesh& mesh) {
    const std::size_t n = mesh.vertices.size();
    std::vector<std::uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0);
    const auto less = [&](std::uint32_t a, std::uint32_t b) {
        const auto& p = mesh.vertices[a];
        const auto& q = mesh.vertices[b];
        if (p.x() != q.x()) return p.x() < q.x();
        if (p.y() != q.y()) return p.y() < q.y();
        if (p.z() != q.z()) return p.z() < q.z();
        return a < b;
    };
    tbb::parallel_sort(order.begin(), order.end(), less);
    std::vector<int> target(n);
    std::size_t merged = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const bool same = i > 0 && mesh.vertices[order[i]] == mesh.vertices[order[i - 1]];
        target[order[i]] = same ? target[order[i - 1]] : static_cast<int>(order[i]);
        merged += same;
    }
    if (merged == 0) return 0;
    for (auto& t : mesh.triangles)
        for (int e = 0; e < 3; ++e) t[e] = target[t[e]];
    return merged;
}

}  // namespace

void MeshCleanupParams::Validate() const {
    if (!(min_component_fraction >= 0.0 && min_component_fraction <= 1.0)) {
        throw ConfigError(std::string(kWhere) + ": min_component_fraction must be in [0, 1], got " +
                          std::to_string(min_component_fraction));
    }
    if (!(min_component_area >= 0.0) || !std::isfinite(min_component_area)) {
        throw ConfigError(std::string(kWhere) + ": min_component_area must be >= 0, got " +
                          std::to_string(min_component_area));
    }
}

MeshCleanupReport CleanMesh(TriangleMesh& mesh, const MeshCleanupParams& params) {
    params.Validate();
    detail::CheckTriangleIndices(mesh, kWhere);
    MeshCleanupReport report;
    report.merged_vertices = MergeDuplicates(mesh);

    const auto degenerate = [](const Eigen::Vector3i& t) {
        return t[0] == t[1] || t[1] == t[2] || t[2] == t[0];
    };
    const auto old_size = mesh.triangles.size();
    mesh.triangles.erase(std::remove_if(mesh.triangles.begin(), mesh.triangles.end(), degenerate),
                         mesh.triangles.end());
    report.degenerate_triangles = old_size - mesh.triangles.size();

    std::vector<std::uint32_t> label;
    const std::size_t components = LabelComponents(mesh, label);
    report.components_before = components;
    std::vector<RemovedComponent> info(components);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        const Eigen::Vector3i& tri = mesh.triangles[t];
        const Eigen::Vector3d a = mesh.vertices[tri[0]].cast<double>();
        const Eigen::Vector3d b = mesh.vertices[tri[1]].cast<double>();
        const Eigen::Vector3d c = mesh.vertices[tri[2]].cast<double>();
        const double area = 0.5 * (b - a).cross(c - a).norm();
        RemovedComponent& comp = info[label[t]];
        ++comp.faces;
        comp.area += area;
        comp.centroid += area * (a + b + c) / 3.0;
    }
    for (const auto& comp : info)
        report.largest_component_faces = std::max(report.largest_component_faces, comp.faces);
    const double min_faces =
        params.min_component_fraction * static_cast<double>(report.largest_component_faces);
    std::vector<bool> remove(components, false);
    for (std::size_t c = 0; c < components; ++c) {
        RemovedComponent& comp = info[c];
        if (static_cast<double>(comp.faces) >= min_faces || comp.area >= params.min_component_area)
            continue;
        remove[c] = true;
        if (comp.area > 0.0) comp.centroid /= comp.area;
        report.removed_component_faces += comp.faces;
        report.removed_components.push_back(comp);
    }
    report.components_after = components - report.removed_components.size();
    if (!report.removed_components.empty()) {
        std::size_t out = 0;
        for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
            if (!remove[label[t]]) mesh.triangles[out++] = mesh.triangles[t];
        mesh.triangles.resize(out);
    }

    std::vector<int> new_index(mesh.vertices.size(), -1);
    for (const auto& t : mesh.triangles)
        for (int e = 0; e < 3; ++e) new_index[t[e]] = 0;
    int next = 0;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        if (new_index[v] < 0) continue;
        new_index[v] = next;
        mesh.vertices[next++] = mesh.vertices[v];
    }
    report.unreferenced_vertices = mesh.vertices.size() - static_cast<std::size_t>(next);
    mesh.vertices.resize(next);
    for (auto& t : mesh.triangles)
        for (int e = 0; e < 3; ++e) t[e] = new_index[t[e]];
    return report;
}

MeshTopology AnalyzeTopology(const TriangleMesh& mesh) {
    detail::CheckTriangleIndices(mesh, kWhere);
    MeshTopology topo = CountEdgeUses(mesh);
    std::vector<std::uint32_t> label;
    topo.components = LabelComponents(mesh, label);
    const std::optional<std::size_t> loops =
        topo.non_manifold_edges == 0 && topo.misoriented_edges == 0 ? ManifoldBoundaryLoops(mesh)
                                                                    : std::nullopt;
    if (loops) {
        topo.boundary_loops = *loops;
        return topo;
    }
    const detail::HalfEdgeImport half_edges = detail::ToHalfEdgeMesh(mesh);
    topo.boundary_loops = detail::CountBoundaryLoops(half_edges.mesh);
    topo.non_manifold_triangles = half_edges.refused_triangles.size();
    return topo;
}

}  // namespace pipewall
