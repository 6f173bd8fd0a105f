#include "pipewall/recon/mesh_decimation.h"

#include <Eigen/Geometry>
#include <OpenMesh/Tools/Decimater/BaseDecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <OpenMesh/Tools/Utils/HeapT.hh>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/closest_point.h"
#include "core/format.h"
#include "core/timing.h"
#include "pipewall/error.h"
#include "recon/detail/half_edge_mesh.h"
#include "recon/detail/mesh_indices.h"
#include "recon/detail/planar_clip.h"

// How the bound is certified. Everything rests on one fact: the distance to a triangle is a convex
// function of the point, so a convex polygon whose corners all lie within t of one triangle lies
// within t of it everywhere. What remains is to cut each triangle into convex pieces that each
// have one triangle of the other surface near them, and to prove that the pieces cover it.
//
// Splitting a triangle into quarters until every piece has its corners near one triangle does not
// work on a fine mesh: a piece that straddles an edge of the other surface must shrink until its
// corners are within t of that edge, which at t = 0.02 mm and 1 mm triangles is six levels deep,
// along every edge. The pieces here are cut along the other surface's edges instead: projected
// orthogonally onto the plane of the triangle being certified, each triangle of the other surface
// clips it to a convex polygon, checked by its corners against that triangle in 3D.
//
// That the clipped polygons cover the triangle follows from a winding number. Project a patch of
// a consistently oriented mesh onto a plane; the signed count of its triangles over a point y,
// deg(y), equals the winding number of the patch's projected boundary around y, so it is constant
// on any region that boundary does not enter, and where deg != 0 some triangle covers y. Points
// on edges are covered by continuity (the covered set is closed).
//
// - Input → output. Every input triangle T keeps a cover: the current faces whose projections
//   onto T's plane clip T to polygons of positive area, each within t of its face, together
//   covering T (at the start, T itself). A collapse removes vertex v0 and re-fans its ring from
//   v1: the old ring faces and the new fan have the same boundary (the link of v0), so they have
//   the same deg over T's plane. If every old ring face is positively oriented over T, deg >= 1
//   wherever a ring face of T's cover lay, so the new fan covers that part: T's ring faces are
//   replaced by the fan faces that clip it, once each clip's corners are within t. T's other
//   faces are untouched by the collapse.
// - Output → input. A fan face F is certified against the input triangles that the ring's faces
//   cover plus their neighbours, projected onto F's plane: their projected boundary must not
//   enter F, the signed clipped areas must sum to a non-zero multiple of F's area, and every
//   clip's corners must lie within t of its input triangle.
//
// A face never changes after its certificate except by a later collapse, which certifies it again.
// Boundary vertices are never removed, so the output's boundary is the input's edge for edge and
// no certificate needs anything beyond it.
//
// A collapse is certified when it reaches the top of LazyDecimater's queue, on the mesh as it is
// then, and the new covers are committed by postprocess_collapse.

namespace pipewall {
namespace {

using detail::HalfEdgeMesh;
using Face = HalfEdgeMesh::FaceHandle;
using Corners = std::array<Eigen::Vector3d, 3>;

constexpr char kWhere[] = "recon.mesh_decimation";

// The winding argument needs every ring face positively oriented over an input triangle it
// covers; a margin keeps a sign that rounding could flip out of it.
constexpr double kMinFacingCosine = 1e-6;

// The input surface as the certificates read it: the half-edge mesh's triangles before any
// collapse (triangle k = face k), the triangle across each edge and the triangles around each
// vertex.
struct InputSurface {
    std::vector<Eigen::Vector3d> points;
    /// Edge k of a triangle runs from corner k to corner k + 1.
    std::vector<std::array<int, 3>> corners;
    /// The triangle across edge k, -1 on the boundary.
    std::vector<std::array<int, 3>> across;
    /// The triangles around vertex v: around[first_around[v]] .. around[first_around[v + 1] - 1].
    std::vector<std::size_t> first_around;
    std::vector<int> around;
    /// Triangles without a plane (detail::IsDegenerateTriangle).
    std::vector<bool> degenerate;

    Corners TriangleCorners(int triangle) const {
        const std::array<int, 3>& c = corners[std::size_t(triangle)];
        return {points[std::size_t(c[0])], points[std::size_t(c[1])], points[std::size_t(c[2])]};
    }
};

InputSurface DescribeInput(const TriangleMesh& mesh, const HalfEdgeMesh& half_edges) {
    InputSurface surface;
    surface.points.reserve(mesh.vertices.size());
    for (const Eigen::Vector3f& v : mesh.vertices) surface.points.push_back(v.cast<double>());
    surface.corners.resize(half_edges.n_faces());
    surface.across.resize(half_edges.n_faces());
    std::vector<std::size_t> count(mesh.vertices.size() + 1, 0);
    for (const auto f : half_edges.faces()) {
        int k = 0;
        for (const auto h : half_edges.fh_range(f)) {
            const auto opposite = half_edges.opposite_halfedge_handle(h);
            surface.corners[f.idx()][k] = half_edges.from_vertex_handle(h).idx();
            surface.across[f.idx()][k] =
                half_edges.is_boundary(opposite) ? -1 : half_edges.face_handle(opposite).idx();
            ++count[std::size_t(surface.corners[f.idx()][k]) + 1];
            ++k;
        }
    }
    for (std::size_t v = 1; v < count.size(); ++v) count[v] += count[v - 1];
    surface.first_around = count;
    surface.around.resize(count.back());
    for (std::size_t t = 0; t < surface.corners.size(); ++t)
        for (const int v : surface.corners[t]) surface.around[count[std::size_t(v)]++] = int(t);
    surface.degenerate.resize(surface.corners.size());
    for (std::size_t t = 0; t < surface.corners.size(); ++t) {
        const Corners c = surface.TriangleCorners(int(t));
        surface.degenerate[t] = detail::IsDegenerateTriangle(c[0], c[1], c[2]);
    }
    return surface;
}

double DistanceToSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                         const Eigen::Vector3d& b) {
    const Eigen::Vector3d ab = b - a;
    const double length2 = ab.squaredNorm();
    const double s = length2 > 0.0 ? std::clamp((p - a).dot(ab) / length2, 0.0, 1.0) : 0.0;
    return (a + s * ab - p).norm();
}

// For a triangle with a plane.
double DistanceToTriangle(const Eigen::Vector3d& p, const Corners& t) {
    return (detail::ClosestPointOnTriangle(p, t[0], t[1], t[2]) - p).norm();
}

// A degenerate input triangle is measured to its edges, which it consists of (Ericson's regions
// divide by its zero area).
double DistanceToInputTriangle(const Eigen::Vector3d& p, const InputSurface& surface, int triangle,
                               const Corners& t) {
    if (surface.degenerate[std::size_t(triangle)]) {
        return std::min({DistanceToSegment(p, t[0], t[1]), DistanceToSegment(p, t[1], t[2]),
                         DistanceToSegment(p, t[2], t[0])});
    }
    return DistanceToTriangle(p, t);
}

detail::Triangle2 ProjectCorners(const detail::PlaneFrame& frame, const Corners& corners) {
    return {frame.Project(corners[0]), frame.Project(corners[1]), frame.Project(corners[2])};
}

// A face the collapse leaves around v1.
struct FanFace {
    Face handle;
    Corners corners;
    /// Where its corners are in CollapsePlan::fan_points.
    std::array<int, 3> slots;
    detail::PlaneFrame frame;
};

// What one collapse changes.
struct CollapsePlan {
    /// The faces around the removed vertex: each is removed or changed.
    std::vector<Face> ring;
    std::vector<FanFace> fan;
    /// The fan's vertices, each once (projected once per input triangle, not once per face).
    std::vector<int> fan_vertices;
    std::vector<Eigen::Vector3d> fan_points;
    /// Input triangles whose covers use a ring face, and the fan faces that replace those.
    std::vector<int> affected;
    std::vector<std::size_t> first_new_cover;
    std::vector<int> new_cover;
};

using FlipModule = OpenMesh::Decimater::ModNormalFlippingT<HalfEdgeMesh>;

// ModQuadricT's error of an exact collapse can come out a rounding below zero (-1e-11 along a
// cylinder's straight lines), and a negative priority reads as "illegal": such collapses were
// never made. Clamped to zero (the module has no error limit, so it never means "illegal").
class QuadricModule : public OpenMesh::Decimater::ModQuadricT<HalfEdgeMesh> {
   public:
    using Handle = OpenMesh::Decimater::ModHandleT<QuadricModule>;
    using OpenMesh::Decimater::ModQuadricT<HalfEdgeMesh>::ModQuadricT;

    float collapse_priority(const CollapseInfo& ci) override {
        return std::max(ModQuadricT::collapse_priority(ci), 0.0f);
    }
};

class ToleranceModule : public OpenMesh::Decimater::ModBaseT<HalfEdgeMesh> {
   public:
    using Self = ToleranceModule;
    using Handle = OpenMesh::Decimater::ModHandleT<Self>;
    using Base = OpenMesh::Decimater::ModBaseT<HalfEdgeMesh>;

    explicit ToleranceModule(HalfEdgeMesh& mesh) : Base(mesh, true) {}

    const std::string& name() const override {
        static const std::string kName = "TwoSidedTolerance";
        return kName;
    }

    // Every input triangle starts covered by its own face.
    void Start(const InputSurface& surface, double tolerance) {
        surface_ = &surface;
        tolerance_ = tolerance;
        const std::size_t n = surface.corners.size();
        covers_.resize(n);
        certified_.resize(n);
        for (std::size_t t = 0; t < n; ++t) {
            covers_[t] = {int(t)};
            certified_[t] = {int(t)};
        }
        mark_.assign(n, 0);
        vertex_mark_.assign(surface.points.size(), 0);
        vertex_slot_.assign(surface.points.size(), 0);
    }

    float collapse_priority(const CollapseInfo& ci) override {
        planned_ = ci.v0v1;
        return Plan(ci, plan_) && CoverFan(plan_) ? LEGAL_COLLAPSE : ILLEGAL_COLLAPSE;
    }

    // The driver makes a collapse right after asking about it; the plan is that answer's.
    void preprocess_collapse(const CollapseInfo& ci) override {
        if (planned_ != ci.v0v1) {
            throw std::logic_error(std::string(kWhere) + ": a collapse was made uncertified");
        }
    }

    void postprocess_collapse(const CollapseInfo&) override {
        for (const Face f : plan_.ring) certified_[std::size_t(f.idx())].clear();
        for (std::size_t i = 0; i < plan_.affected.size(); ++i) {
            std::vector<int>& cover = covers_[std::size_t(plan_.affected[i])];
            cover.erase(
                std::remove_if(cover.begin(), cover.end(), [&](int f) { return InRing(f); }),
                cover.end());
            for (std::size_t k = plan_.first_new_cover[i]; k < plan_.first_new_cover[i + 1]; ++k) {
                cover.push_back(plan_.new_cover[k]);
                certified_[std::size_t(plan_.new_cover[k])].push_back(plan_.affected[i]);
            }
        }
        planned_ = HalfEdgeMesh::HalfedgeHandle();
    }

   private:
    bool InRing(int face) const {
        return std::any_of(plan_.ring.begin(), plan_.ring.end(),
                           [&](Face f) { return f.idx() == face; });
    }

    bool Plan(const CollapseInfo& ci, CollapsePlan& plan) {
        HalfEdgeMesh& m = mesh();
        plan.ring.clear();
        plan.fan.clear();
        plan.fan_vertices.clear();
        plan.fan_points.clear();
        plan.affected.clear();
        plan.first_new_cover.assign(1, 0);
        plan.new_cover.clear();
        for (const Face f : m.vf_range(ci.v0)) {
            plan.ring.push_back(f);
            if (f == ci.fl || f == ci.fr) continue;
            FanFace face;
            face.handle = f;
            int k = 0;
            for (const auto v : m.fv_range(f)) {
                const int vertex = v == ci.v0 ? ci.v1.idx() : v.idx();
                const auto known =
                    std::find(plan.fan_vertices.begin(), plan.fan_vertices.end(), vertex);
                face.slots[k] = int(known - plan.fan_vertices.begin());
                if (known == plan.fan_vertices.end()) {
                    plan.fan_vertices.push_back(vertex);
                    plan.fan_points.push_back(surface_->points[std::size_t(vertex)]);
                }
                face.corners[k++] = surface_->points[std::size_t(vertex)];
            }
            if (!detail::MakePlaneFrame(face.corners[0], face.corners[1], face.corners[2],
                                        &face.frame)) {
                return false;
            }
            plan.fan.push_back(face);
        }
        // The removed vertex is a point of the input: the cheapest necessary test.
        const Eigen::Vector3d& removed = surface_->points[std::size_t(ci.v0.idx())];
        if (!std::any_of(plan.fan.begin(), plan.fan.end(), [&](const FanFace& face) {
                return DistanceToTriangle(removed, face.corners) <= tolerance_;
            })) {
            return false;
        }
        return CoverAffectedInput(plan);
    }

    bool CoverAffectedInput(CollapsePlan& plan) {
        const std::uint32_t epoch = NextEpoch();
        for (const Face f : plan.ring)
            for (const int t : certified_[std::size_t(f.idx())])
                if (mark_[std::size_t(t)] != epoch) {
                    mark_[std::size_t(t)] = epoch;
                    plan.affected.push_back(t);
                }
        ring_normals_.clear();
        for (const Face f : plan.ring) {
            std::array<Eigen::Vector3d, 3> c;
            int k = 0;
            for (const auto v : mesh().fv_range(f)) c[k++] = surface_->points[std::size_t(v.idx())];
            ring_normals_.push_back((c[1] - c[0]).cross(c[2] - c[0]).normalized());
        }
        for (const int t : plan.affected) {
            if (!CoverInputTriangle(t, plan)) return false;
            plan.first_new_cover.push_back(plan.new_cover.size());
        }
        return true;
    }

    // Input triangle t's new cover among the fan faces, appended to plan.new_cover. A triangle
    // inside one face's projection is covered by that face alone; otherwise every fan face whose
    // projection meets it must hold its clip, and the winding argument makes the positively
    // facing ones a cover.
    bool CoverInputTriangle(int t, CollapsePlan& plan) {
        const Corners corners = surface_->TriangleCorners(t);
        detail::PlaneFrame frame;
        if (!detail::MakePlaneFrame(corners[0], corners[1], corners[2], &frame)) return false;
        for (const Eigen::Vector3d& n : ring_normals_)
            if (!(n.dot(frame.n) >= kMinFacingCosine)) return false;
        const detail::Triangle2 flat = ProjectCorners(frame, corners);
        projected_.clear();
        for (const Eigen::Vector3d& p : plan.fan_points) projected_.push_back(frame.Project(p));
        shadows_.clear();
        for (const FanFace& face : plan.fan) {
            shadows_.push_back(
                {projected_[face.slots[0]], projected_[face.slots[1]], projected_[face.slots[2]]});
        }
        for (std::size_t i = 0; i < plan.fan.size(); ++i) {
            const detail::Triangle2& shadow = shadows_[i];
            if (!(detail::DoubleSignedArea(shadow[0], shadow[1], shadow[2]) > 0.0) ||
                !detail::TriangleContains(shadow, flat[0]) ||
                !detail::TriangleContains(shadow, flat[1]) ||
                !detail::TriangleContains(shadow, flat[2])) {
                continue;
            }
            for (const Eigen::Vector3d& corner : corners)
                if (!(DistanceToTriangle(corner, plan.fan[i].corners) <= tolerance_)) return false;
            plan.new_cover.push_back(plan.fan[i].handle.idx());
            return true;
        }
        const std::size_t kept = plan.new_cover.size();
        for (std::size_t i = 0; i < plan.fan.size(); ++i) {
            const detail::Triangle2& shadow = shadows_[i];
            if (!detail::TrianglesMeet(flat, shadow)) continue;
            const detail::ConvexPolygon piece = detail::ClipTriangle(flat, shadow);
            for (int k = 0; k < piece.size; ++k)
                if (!(DistanceToTriangle(frame.Lift(piece.corners[k]), plan.fan[i].corners) <=
                      tolerance_)) {
                    return false;
                }
            // A face seen from behind covers no point the winding argument needs.
            if (detail::DoubleSignedArea(shadow[0], shadow[1], shadow[2]) > 0.0 &&
                piece.Area() > 0.0) {
                plan.new_cover.push_back(plan.fan[i].handle.idx());
            }
        }
        return plan.new_cover.size() > kept;
    }

    // The affected input triangles and every triangle sharing a vertex with one (the extra ring
    // keeps the patch's boundary away from the fan faces), and their vertices, each once.
    void GatherCandidates(const CollapsePlan& plan) {
        const std::uint32_t epoch = NextEpoch();
        candidates_.clear();
        candidate_vertices_.clear();
        candidate_slots_.clear();
        const auto add = [&](int t) {
            if (mark_[std::size_t(t)] == epoch) return;
            mark_[std::size_t(t)] = epoch;
            candidates_.push_back(t);
            std::array<int, 3> slots;
            for (int k = 0; k < 3; ++k) {
                const std::size_t v = std::size_t(surface_->corners[std::size_t(t)][k]);
                if (vertex_mark_[v] != epoch) {
                    vertex_mark_[v] = epoch;
                    vertex_slot_[v] = int(candidate_vertices_.size());
                    candidate_vertices_.push_back(int(v));
                }
                slots[k] = vertex_slot_[v];
            }
            candidate_slots_.push_back(slots);
        };
        for (const int t : plan.affected) add(t);
        for (const int t : plan.affected)
            for (const int v : surface_->corners[std::size_t(t)])
                for (std::size_t k = surface_->first_around[std::size_t(v)];
                     k < surface_->first_around[std::size_t(v) + 1]; ++k) {
                    add(surface_->around[k]);
                }
    }

    bool CoverFan(const CollapsePlan& plan) {
        GatherCandidates(plan);
        const std::uint32_t in_patch = epoch_;
        for (const FanFace& face : plan.fan) {
            const detail::Triangle2 flat = ProjectCorners(face.frame, face.corners);
            projected_.clear();
            for (const int v : candidate_vertices_) {
                projected_.push_back(face.frame.Project(surface_->points[std::size_t(v)]));
            }
            double signed_area = 0.0;
            for (std::size_t c = 0; c < candidates_.size(); ++c) {
                const int t = candidates_[c];
                const std::array<int, 3>& slots = candidate_slots_[c];
                const detail::Triangle2 shadow = {projected_[slots[0]], projected_[slots[1]],
                                                  projected_[slots[2]]};
                if (!detail::TrianglesMeet(flat, shadow)) continue;
                for (int k = 0; k < 3; ++k) {
                    const int across = surface_->across[std::size_t(t)][k];
                    const bool patch_edge = across < 0 || mark_[std::size_t(across)] != in_patch;
                    if (patch_edge &&
                        detail::SegmentEntersTriangle(shadow[k], shadow[(k + 1) % 3], flat)) {
                        return false;
                    }
                }
                const double orientation =
                    detail::DoubleSignedArea(shadow[0], shadow[1], shadow[2]);
                if (orientation == 0.0) continue;
                const detail::ConvexPolygon piece = detail::ClipTriangle(flat, shadow);
                const Corners corners = surface_->TriangleCorners(t);
                for (int i = 0; i < piece.size; ++i)
                    if (!(DistanceToInputTriangle(face.frame.Lift(piece.corners[i]), *surface_, t,
                                                  corners) <= tolerance_)) {
                        return false;
                    }
                signed_area += orientation > 0.0 ? piece.Area() : -piece.Area();
            }
            // The signed area is deg times the face's; deg is an integer.
            const double face_area = 0.5 * detail::DoubleSignedArea(flat[0], flat[1], flat[2]);
            if (!(std::abs(signed_area) >= 0.5 * face_area)) return false;
        }
        return true;
    }

    std::uint32_t NextEpoch() {
        if (++epoch_ == 0) {
            std::fill(mark_.begin(), mark_.end(), 0);
            std::fill(vertex_mark_.begin(), vertex_mark_.end(), 0);
            epoch_ = 1;
        }
        return epoch_;
    }

    const InputSurface* surface_ = nullptr;
    double tolerance_ = 0.0;
    /// Per input triangle: the faces its cover uses.
    std::vector<std::vector<int>> covers_;
    /// Per face: the input triangles whose covers use it.
    std::vector<std::vector<int>> certified_;
    /// Per input triangle: the epoch of the set it was last put in.
    std::vector<std::uint32_t> mark_;
    std::uint32_t epoch_ = 0;
    std::vector<Eigen::Vector3d> ring_normals_;
    std::vector<detail::Triangle2> shadows_;
    std::vector<int> candidates_;
    std::vector<int> candidate_vertices_;
    std::vector<std::array<int, 3>> candidate_slots_;
    /// Per input vertex: the epoch it was last listed in, and where.
    std::vector<std::uint32_t> vertex_mark_;
    std::vector<int> vertex_slot_;
    std::vector<Eigen::Vector2d> projected_;
    CollapsePlan plan_;
    HalfEdgeMesh::HalfedgeHandle planned_;
};

// OpenMesh's decimater framework (modules, the topological test) with a lazier queue than
// DecimaterT's. DecimaterT asks every module about every collapse out of each vertex whenever the
// vertex's ring changes, keeps the best legal one and makes it when it reaches the top without
// asking again. The certificate costs far more than the rest (about half a millisecond late in
// a decimation), and about seven rings change per collapse made, so here the queue holds each
// vertex's best collapse by quadric error alone and the modules are asked only when it reaches
// the top, on the mesh as it is then: 1.06 certificates per collapse made on the pitted test
// cylinder, where DecimaterT made 25 per collapse on the plain one (one per edge out of each
// re-queued vertex). A collapse refused at the top is not asked about again until its vertex's
// ring changes.
class LazyDecimater : public OpenMesh::Decimater::BaseDecimaterT<HalfEdgeMesh> {
   public:
    explicit LazyDecimater(HalfEdgeMesh& mesh) : BaseDecimaterT(mesh), mesh_(mesh) {}

    // Collapses until none is legal, queued by `order` (the priority module added); returns how
    // many were made.
    std::size_t Decimate(QuadricModule& order) {
        order_ = &order;
        const std::size_t n = mesh_.n_vertices();
        target_.assign(n, HalfEdgeMesh::HalfedgeHandle());
        priority_.assign(n, 0.0f);
        position_.assign(n, -1);
        ring_version_.assign(n, 1);
        refused_at_.assign(mesh_.n_halfedges(), 0);
        Queue queue(QueueOrder{&priority_, &position_});
        queue.reserve(n);
        for (const auto v : mesh_.vertices()) Requeue(queue, v);
        std::size_t collapses = 0;
        std::vector<HalfEdgeMesh::VertexHandle> ring;
        while (!queue.empty()) {
            const HalfEdgeMesh::VertexHandle v(queue.front());
            queue.pop_front();
            const HalfEdgeMesh::HalfedgeHandle h = target_[std::size_t(v.idx())];
            CollapseInfo ci(mesh_, h);
            if (!is_collapse_legal(ci) || collapse_priority(ci) < 0.0f) {
                refused_at_[std::size_t(h.idx())] = ring_version_[std::size_t(v.idx())];
                Requeue(queue, v);
                continue;
            }
            ring.assign(mesh_.vv_range(ci.v0).begin(), mesh_.vv_range(ci.v0).end());
            preprocess_collapse(ci);
            mesh_.collapse(h);
            // The flip test compares with the faces' current normals.
            for (const auto f : mesh_.vf_range(ci.v1))
                mesh_.set_normal(f, mesh_.calc_face_normal(f));
            postprocess_collapse(ci);
            ++collapses;
            for (const auto w : ring) {
                ++ring_version_[std::size_t(w.idx())];
                Requeue(queue, w);
            }
        }
        return collapses;
    }

   private:
    struct QueueOrder {
        std::vector<float>* priority;
        std::vector<int>* position;
        // Ties by vertex index, so the order (and the mesh) does not depend on the heap's layout.
        bool less(int a, int b) const {
            const float pa = (*priority)[std::size_t(a)], pb = (*priority)[std::size_t(b)];
            return pa < pb || (pa == pb && a < b);
        }
        bool greater(int a, int b) const { return less(b, a); }
        int get_heap_position(int v) const { return (*position)[std::size_t(v)]; }
        void set_heap_position(int v, int p) { (*position)[std::size_t(v)] = p; }
    };
    using Queue = OpenMesh::Utils::HeapT<int, QueueOrder>;

    // Puts `v` in the queue at its best collapse by quadric error among those topologically
    // legal and not refused since its ring last changed, or takes it out when there is none.
    // The topological test (is_collapse_ok walks both rings) costs more than the quadric, so it
    // runs only on a collapse that would be the best so far: the same choice, with 60 % fewer
    // is_collapse_ok instructions and 18 % fewer in all (callgrind on two of the tests' meshes,
    // benchmarks/results/mesh_decimation.md).
    void Requeue(Queue& queue, HalfEdgeMesh::VertexHandle v) {
        const std::size_t i = std::size_t(v.idx());
        HalfEdgeMesh::HalfedgeHandle best;
        float best_error = std::numeric_limits<float>::infinity();
        if (!mesh_.status(v).deleted() && !mesh_.status(v).locked()) {
            for (const auto h : mesh_.voh_range(v)) {
                if (refused_at_[std::size_t(h.idx())] == ring_version_[i]) continue;
                CollapseInfo ci(mesh_, h);
                const float error = order_->collapse_priority(ci);
                if (!(error < best_error) || !is_collapse_legal(ci)) continue;
                best_error = error;
                best = h;
            }
        }
        if (!best.is_valid()) {
            if (queue.is_stored(v.idx())) queue.remove(v.idx());
            return;
        }
        target_[i] = best;
        priority_[i] = best_error;
        if (queue.is_stored(v.idx())) {
            queue.update(v.idx());
        } else {
            queue.insert(v.idx());
        }
    }

    HalfEdgeMesh& mesh_;
    QuadricModule* order_ = nullptr;
    std::vector<HalfEdgeMesh::HalfedgeHandle> target_;
    std::vector<float> priority_;
    std::vector<int> position_;
    /// Per vertex: bumped whenever its ring changes.
    std::vector<std::uint32_t> ring_version_;
    /// Per halfedge: the ring version of its start vertex when the modules refused it.
    std::vector<std::uint32_t> refused_at_;
};

// Vertices no collapse may remove: the boundary (kept edge for edge), the corners of triangles
// without a plane to project onto, and the corners of the triangles the half-edge mesh refused,
// which are written as they came and must stay attached.
void LockVertices(const TriangleMesh& mesh, const detail::HalfEdgeImport& import,
                  const InputSurface& surface, HalfEdgeMesh& half_edges) {
    const auto lock = [&](int v) {
        half_edges.status(HalfEdgeMesh::VertexHandle(v)).set_locked(true);
    };
    for (const auto v : half_edges.vertices())
        if (half_edges.is_boundary(v)) half_edges.status(v).set_locked(true);
    for (std::size_t t = 0; t < surface.corners.size(); ++t)
        if (surface.degenerate[t])
            for (const int v : surface.corners[t]) lock(v);
    for (const std::size_t t : import.refused_triangles)
        for (int k = 0; k < 3; ++k) lock(mesh.triangles[t][k]);
}

// The surviving faces and the refused triangles, in input order, over the input vertices they
// use (in input order).
TriangleMesh CollectOutput(const TriangleMesh& mesh, const detail::HalfEdgeImport& import,
                           const HalfEdgeMesh& half_edges) {
    std::vector<Eigen::Vector3i> triangles;
    triangles.reserve(half_edges.n_faces() + import.refused_triangles.size());
    std::size_t refused = 0, face = 0;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        if (refused < import.refused_triangles.size() && import.refused_triangles[refused] == t) {
            triangles.push_back(mesh.triangles[t]);
            ++refused;
            continue;
        }
        const Face f(int(face++));
        if (half_edges.status(f).deleted()) continue;
        Eigen::Vector3i corners;
        int k = 0;
        for (const auto v : half_edges.fv_range(f)) corners[k++] = v.idx();
        triangles.push_back(corners);
    }
    std::vector<int> new_index(mesh.vertices.size(), -1);
    for (const Eigen::Vector3i& t : triangles)
        for (int k = 0; k < 3; ++k) new_index[std::size_t(t[k])] = 0;
    TriangleMesh out;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        if (new_index[v] < 0) continue;
        new_index[v] = int(out.vertices.size());
        out.vertices.push_back(mesh.vertices[v]);
    }
    for (Eigen::Vector3i& t : triangles)
        for (int k = 0; k < 3; ++k) t[k] = new_index[std::size_t(t[k])];
    out.triangles = std::move(triangles);
    return out;
}

}  // namespace

MeshDecimationResult DecimateWithinTolerance(const TriangleMesh& mesh, double tolerance) {
    const auto start = std::chrono::steady_clock::now();
    if (!(std::isfinite(tolerance) && tolerance >= 0.0)) {
        throw ConfigError(std::string(kWhere) + ": tolerance must be a finite number >= 0, got " +
                          detail::FormatNumber(tolerance));
    }
    detail::CheckTriangleIndices(mesh, kWhere);
    MeshDecimationResult result;
    MeshDecimationReport& report = result.report;
    report.tolerance = tolerance;
    report.triangles_in = mesh.triangles.size();
    report.vertices_in = mesh.vertices.size();
    if (tolerance == 0.0 || mesh.triangles.empty()) {
        result.mesh = mesh;
    } else {
        detail::HalfEdgeImport import = detail::ToHalfEdgeMesh(mesh);
        HalfEdgeMesh& half_edges = import.mesh;
        const InputSurface surface = DescribeInput(mesh, half_edges);
        // Normals before the flip module asks: it would print that it computes them itself.
        half_edges.request_face_normals();
        half_edges.update_face_normals();
        FlipModule::Handle no_flips;
        ToleranceModule::Handle within_tolerance;
        QuadricModule::Handle quadric_order;
        LazyDecimater decimater(half_edges);
        // Binary modules are asked in the order added: the cheap flip test first.
        decimater.add(no_flips);
        decimater.add(within_tolerance);
        decimater.add(quadric_order);
        decimater.module(within_tolerance).Start(surface, tolerance);
        if (!decimater.initialize()) {
            throw std::logic_error(std::string(kWhere) +
                                   ": OpenMesh's decimater did not initialize");
        }
        LockVertices(mesh, import, surface, half_edges);
        report.collapses = decimater.Decimate(decimater.module(quadric_order));
        result.mesh = CollectOutput(mesh, import, half_edges);
        report.kept_non_manifold_triangles = import.refused_triangles.size();
    }
    report.triangles_out = result.mesh.triangles.size();
    report.vertices_out = result.mesh.vertices.size();
    report.seconds = detail::SecondsSince(start);
    return result;
}

}  // namespace pipewall
