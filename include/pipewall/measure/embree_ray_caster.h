#pragma once

#include <memory>

#include "pipewall/measure/ray_caster.h"
#include "pipewall/types.h"

namespace pipewall {

/// How rays are handed to the Embree BVH. Every variant returns the same hits; they differ only
/// in speed (benchmarks/raycast_bench.cpp measures them).
enum class RayTraversal {
    kSingle,    ///< one ray at a time (rtcIntersect1)
    kPacket4,   ///< packets of 4 neighbouring θ columns of one row (rtcIntersect4)
    kPacket8,   ///< packets of 4 columns × 2 rows (rtcIntersect8)
    kPacket16,  ///< packets of 4 columns × 4 rows (rtcIntersect16)
};

/// Tuning of the Embree caster; the defaults are the fastest configuration measured by
/// benchmarks/raycast_bench.cpp (AVX-512 host, Embree 3.13.5).
struct EmbreeRayCasterParams {
    /// Ray or packet interface used for traversal. A packet is a tile of the grid: 4 neighbouring
    /// θ columns of 1 (kPacket4), 2 or 4 (kPacket16) neighbouring rows, so its rays are coherent
    /// at any grid spacing; every variant gives the same hits.
    RayTraversal traversal = RayTraversal::kPacket16;
    /// Spread rays over TBB worker threads. Small grids (under a few thousand rays) always run on
    /// the calling thread, where the task overhead would dominate.
    bool parallel = true;
    /// Cast packets with RTC_INTERSECT_CONTEXT_FLAG_COHERENT. Off only to measure what the flag
    /// buys (benchmarks/raycast_bench.cpp); results do not depend on it.
    bool coherent_packets = true;
};

/// Exact ray casting against triangle meshes with Embree 3 (paper §4.2, the default mode).
///
/// Both factories take meshes in the pipe frame (axis = x, mm). Embree works in float32, so the
/// meshes are shifted along x by the centre of their x extent before the BVH is built and ray
/// origins are shifted by the same amount (computed in double): a scan far from its origin keeps
/// full float precision in the rays. The scene is RTC_SCENE_FLAG_ROBUST, so rays through shared
/// edges and vertices are not lost; its high build quality is only a hint that Embree 3 does not
/// follow for robust triangle scenes (issue 12). Packets are cast as coherent
/// (RTC_INTERSECT_CONTEXT_FLAG_COHERENT): their rays start within a few grid steps of each other
/// with nearly one direction.
///
/// Every surface crossing along the whole ray is collected (not only the first). Crossings of
/// the same mesh closer than 1e-3 mm are one crossing: a ray through an edge or vertex meets
/// every triangle sharing it, and no real wall is a micrometre thick. `RadialHit::hit_count`
/// counts the crossings of both walls; the 16 nearest are used to pick the walls, which only
/// matters on meshes folded over themselves many times.
///
/// Two-mesh mode: the inner / outer hit is the first place where the ray passes from a crossing
/// of `inner_wall` straight to a crossing of `outer_wall` (no other crossing in between), i.e.
/// where it enters the wall from the bore. Small spurious pieces of either mesh inside the bore
/// or outside the pipe therefore do not move the walls. When no such transition exists the inner
/// hit is the first crossing of `inner_wall`, and the outer hit is the first crossing of
/// `outer_wall` only if `inner_wall` was not crossed at all (a hole in the inner mesh); otherwise
/// it stays +inf, so no thickness is made from walls in the wrong order.
///
/// Throws InputError when a mesh has no triangles, a non-finite vertex or an index out of range,
/// and pipewall::Error when Embree reports a failure (device creation, BVH build).
std::unique_ptr<RayCaster> MakeEmbreeRayCaster(const TriangleMesh& inner_wall,
                                               const TriangleMesh& outer_wall,
                                               const EmbreeRayCasterParams& params = {});

/// Single-mesh mode: `both_walls` holds the inner and the outer wall together (e.g. one marching
/// cubes surface). Along each ray the first crossing is the inner wall and the second the outer
/// wall; further crossings are counted in `RadialHit::hit_count` and otherwise ignored. Same
/// re-centring, robustness, deduplication and errors as the two-mesh factory.
std::unique_ptr<RayCaster> MakeEmbreeRayCaster(const TriangleMesh& both_walls,
                                               const EmbreeRayCasterParams& params = {});

}  // namespace pipewall
