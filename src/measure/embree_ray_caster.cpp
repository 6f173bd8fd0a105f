#include "pipewall/measure/embree_ray_caster.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "measure/detail/embree_scene.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr char kWhere[] = "measure.embree";
/// Crossings of one mesh closer than this along a ray are one crossing (edge/vertex hits, and
/// triangles that a spatial-split BVH references from several leaves), mm.
constexpr float kDuplicateCrossing = 1e-3f;
constexpr int kMaxCrossings = 16;
/// Below this many rays a grid is cast on the calling thread: TBB's task overhead would dominate.
constexpr std::size_t kSerialRays = 4096;
constexpr std::size_t kGrainRays = 1024;
constexpr std::uint8_t kInnerWall = 0;
constexpr std::uint8_t kOuterWall = 1;

/// The crossings of one ray so far, nearest first; filled by the filter in traversal order.
struct Crossings {
    float t[kMaxCrossings];
    std::uint8_t wall[kMaxCrossings];
    int stored = 0;
    std::uint32_t count = 0;

    void Add(float hit_t, std::uint8_t hit_wall) {
        for (int k = 0; k < stored; ++k) {
            if (wall[k] == hit_wall && std::abs(t[k] - hit_t) < kDuplicateCrossing) return;
        }
        ++count;
        int pos = stored;
        while (pos > 0 && t[pos - 1] > hit_t) --pos;
        if (pos == kMaxCrossings) return;
        for (int k = std::min(stored, kMaxCrossings - 1); k > pos; --k) {
            t[k] = t[k - 1];
            wall[k] = wall[k - 1];
        }
        t[pos] = hit_t;
        wall[pos] = hit_wall;
        stored = std::min(stored + 1, kMaxCrossings);
    }
};

/// Embree hands the filter back the context pointer we pass in, so the per-ray crossing lists
/// travel behind it (the layout trick of Embree's tutorials; `rtc` must stay the first member).
struct CastContext {
    RTCIntersectContext rtc;
    Crossings* crossings;
};

// One traversal per ray collects every crossing: rejecting each hit leaves tfar at +inf, so
// Embree goes on through the whole BVH along the ray. Re-casting from t + eps after each hit would
// traverse once per crossing (three times on a clean pipe) and needs an epsilon that can skip a
// real surface; the filter costs one indirect call per crossing.
void CollectCrossing(const RTCFilterFunctionNArguments* args) {
    const auto* context = reinterpret_cast<const CastContext*>(args->context);
    for (unsigned lane = 0; lane < args->N; ++lane) {
        if (args->valid[lane] != -1) continue;
        args->valid[lane] = 0;
        // The ray id, not the lane, names the list: in hybrid packet traversal Embree may call
        // the filter with a different N than the packet width.
        const unsigned ray = RTCRayN_id(args->ray, args->N, lane);
        const auto wall = static_cast<std::uint8_t>(RTCHitN_geomID(args->hit, args->N, lane));
        context->crossings[ray].Add(RTCRayN_tfar(args->ray, args->N, lane), wall);
    }
}

RadialHit ResolveWalls(const Crossings& c, bool two_meshes) {
    RadialHit hit;
    hit.hit_count = c.count;
    if (!two_meshes) {
        if (c.stored > 0) hit.inner = c.t[0];
        if (c.stored > 1) hit.outer = c.t[1];
        return hit;
    }
    for (int k = 0; k + 1 < c.stored; ++k) {
        if (c.wall[k] == kInnerWall && c.wall[k + 1] == kOuterWall) {
            hit.inner = c.t[k];
            hit.outer = c.t[k + 1];
            return hit;
        }
    }
    const std::uint8_t* first_inner = std::find(c.wall, c.wall + c.stored, kInnerWall);
    if (first_inner != c.wall + c.stored) {
        hit.inner = c.t[first_inner - c.wall];
    } else if (c.stored > 0) {
        hit.outer = c.t[0];
    }
    return hit;
}

/// The radial rays of a grid in the re-centred frame: row origins and column directions.
struct RayFan {
    std::vector<float> origin_x;
    std::vector<float> dir_y;
    std::vector<float> dir_z;
    std::size_t n_theta = 0;

    RayFan(const MapGrid& grid, double x_offset) : n_theta(grid.n_theta) {
        for (int i = 0; i < grid.n_x; ++i) {
            origin_x.push_back(static_cast<float>(grid.X(i) - x_offset));
        }
        for (int j = 0; j < grid.n_theta; ++j) {
            dir_y.push_back(static_cast<float>(std::cos(grid.Theta(j))));
            dir_z.push_back(static_cast<float>(std::sin(grid.Theta(j))));
        }
    }
};

template <int W>
struct Packet;
template <>
struct Packet<4> {
    using RayHit = RTCRayHit4;
    static void Intersect(const int* valid, RTCScene scene, RTCIntersectContext* ctx, RayHit* rh) {
        rtcIntersect4(valid, scene, ctx, rh);
    }
};
template <>
struct Packet<8> {
    using RayHit = RTCRayHit8;
    static void Intersect(const int* valid, RTCScene scene, RTCIntersectContext* ctx, RayHit* rh) {
        rtcIntersect8(valid, scene, ctx, rh);
    }
};
template <>
struct Packet<16> {
    using RayHit = RTCRayHit16;
    static void Intersect(const int* valid, RTCScene scene, RTCIntersectContext* ctx, RayHit* rh) {
        rtcIntersect16(valid, scene, ctx, rh);
    }
};

void CastSingle(RTCScene scene, const RayFan& fan, bool two_meshes, std::size_t begin,
                std::size_t end, RadialHit* out) {
    Crossings crossings;
    CastContext context;
    rtcInitIntersectContext(&context.rtc);
    context.crossings = &crossings;
    for (std::size_t k = begin; k < end; ++k) {
        const std::size_t j = k % fan.n_theta;
        RTCRayHit rh;
        rh.ray.org_x = fan.origin_x[k / fan.n_theta];
        rh.ray.org_y = 0.0f;
        rh.ray.org_z = 0.0f;
        rh.ray.dir_x = 0.0f;
        rh.ray.dir_y = fan.dir_y[j];
        rh.ray.dir_z = fan.dir_z[j];
        rh.ray.tnear = 0.0f;
        rh.ray.tfar = std::numeric_limits<float>::infinity();
        rh.ray.time = 0.0f;
        rh.ray.mask = 0xFFFFFFFFu;  // Debian's Embree has masks on: mask 0 would hit nothing
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        crossings = Crossings{};
        rtcIntersect1(scene, &context.rtc, &rh);
        out[k] = ResolveWalls(crossings, two_meshes);
    }
}

/// Packets are tiles of rays: kTileColumns neighbouring θ columns of W / kTileColumns
/// neighbouring rows. A strip of 16 columns along one row spans 16 column steps of arc (24 mm at
/// the paper's coarsest v = 3 mm), a 4 × 4 tile a quarter of that each way, so its rays share more
/// of the BVH's nodes.
constexpr int kTileColumns = 4;

struct TileGrid {
    std::size_t rows_of_tiles = 0;
    std::size_t tiles_per_row = 0;
    std::size_t size() const { return rows_of_tiles * tiles_per_row; }
};

template <int W>
TileGrid TilesOf(std::size_t n_x, std::size_t n_theta) {
    constexpr std::size_t rows = W / kTileColumns;
    return {(n_x + rows - 1) / rows, (n_theta + kTileColumns - 1) / kTileColumns};
}

template <int W>
void CastPackets(RTCScene scene, const RayFan& fan, bool two_meshes, bool coherent,
                 const TileGrid& tiles, std::size_t begin, std::size_t end, RadialHit* out) {
    constexpr int kTileRows = W / kTileColumns;
    const std::size_t n_x = fan.origin_x.size();
    Crossings crossings[W];
    CastContext context;
    rtcInitIntersectContext(&context.rtc);
    // A tile's rays start a fraction of a mm apart with directions a fraction of a degree apart.
    // Without the flag Embree treats them as incoherent and traverses ray by ray.
    if (coherent) context.rtc.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    context.crossings = crossings;
    alignas(64) typename Packet<W>::RayHit rh;
    alignas(64) int valid[W];
    std::size_t ray_of_lane[W];
    for (std::size_t tile = begin; tile < end; ++tile) {
        const std::size_t i0 = (tile / tiles.tiles_per_row) * kTileRows;
        const std::size_t j0 = (tile % tiles.tiles_per_row) * kTileColumns;
        for (int lane = 0; lane < W; ++lane) {
            const std::size_t i = i0 + lane / kTileColumns, j = j0 + lane % kTileColumns;
            const bool inside = i < n_x && j < fan.n_theta;
            // Lanes past the grid's edge repeat its last ray, masked off.
            const std::size_t ci = std::min(i, n_x - 1), cj = std::min(j, fan.n_theta - 1);
            valid[lane] = inside ? -1 : 0;
            ray_of_lane[lane] = inside ? i * fan.n_theta + j : 0;
            rh.ray.org_x[lane] = fan.origin_x[ci];
            rh.ray.org_y[lane] = 0.0f;
            rh.ray.org_z[lane] = 0.0f;
            rh.ray.dir_x[lane] = 0.0f;
            rh.ray.dir_y[lane] = fan.dir_y[cj];
            rh.ray.dir_z[lane] = fan.dir_z[cj];
            rh.ray.tnear[lane] = 0.0f;
            rh.ray.tfar[lane] = std::numeric_limits<float>::infinity();
            rh.ray.time[lane] = 0.0f;
            rh.ray.mask[lane] = 0xFFFFFFFFu;  // see CastSingle
            rh.ray.id[lane] = static_cast<unsigned>(lane);
            rh.ray.flags[lane] = 0;
            rh.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
            crossings[lane] = Crossings{};
        }
        Packet<W>::Intersect(valid, scene, &context.rtc, &rh);
        for (int lane = 0; lane < W; ++lane) {
            if (valid[lane]) out[ray_of_lane[lane]] = ResolveWalls(crossings[lane], two_meshes);
        }
    }
}

// Casts the work units [begin, end): rays for single-ray traversal, tiles (TilesOf) for packets.
void CastRange(const EmbreeRayCasterParams& params, RTCScene scene, const RayFan& fan,
               bool two_meshes, std::size_t begin, std::size_t end, RadialHit* out) {
    const bool coherent = params.coherent_packets;
    const std::size_t n_x = fan.origin_x.size(), n_theta = fan.n_theta;
    switch (params.traversal) {
        case RayTraversal::kSingle:
            return CastSingle(scene, fan, two_meshes, begin, end, out);
        case RayTraversal::kPacket4:
            return CastPackets<4>(scene, fan, two_meshes, coherent, TilesOf<4>(n_x, n_theta), begin, end, out);
        case RayTraversal::kPacket8:
            return CastPackets<8>(scene, fan, two_meshes, coherent, TilesOf<8>(n_x, n_theta), begin, end, out);
        case RayTraversal::kPacket16:
            return CastPackets<16>(scene, fan, two_meshes, coherent, TilesOf<16>(n_x, n_theta), begin, end, out);
    }
}

std::size_t WorkUnits(RayTraversal traversal, std::size_t n_x, std::size_t n_theta) {
    switch (traversal) {
        case RayTraversal::kSingle: return n_x * n_theta;
        case RayTraversal::kPacket4: return TilesOf<4>(n_x, n_theta).size();
        case RayTraversal::kPacket8: return TilesOf<8>(n_x, n_theta).size();
        case RayTraversal::kPacket16: return TilesOf<16>(n_x, n_theta).size();
    }
    return 0;
}

class EmbreeRayCaster final : public RayCaster {
   public:
    EmbreeRayCaster(const std::vector<const TriangleMesh*>& walls,
                    const std::vector<std::string>& names, const EmbreeRayCasterParams& params)
        : params_(params), two_meshes_(walls.size() == 2), scene_(walls, names, kWhere, CollectCrossing) {
        scene_.Commit();
    }

    std::vector<RadialHit> CastRadial(const MapGrid& grid) const override {
        ValidateGrid(grid, kWhere);
        const RayFan fan(grid, scene_.x_offset());
        std::vector<RadialHit> hits(grid.size());
        RTCScene scene = scene_.scene();
        const std::size_t units = WorkUnits(params_.traversal, grid.n_x, grid.n_theta);
        if (!params_.parallel || hits.size() < kSerialRays) {
            CastRange(params_, scene, fan, two_meshes_, 0, units, hits.data());
        } else {
            const std::size_t grain = std::max<std::size_t>(1, kGrainRays * units / hits.size());
            tbb::parallel_for(tbb::blocked_range<std::size_t>(0, units, grain),
                              [&](const tbb::blocked_range<std::size_t>& r) {
                                  CastRange(params_, scene, fan, two_meshes_, r.begin(), r.end(),
                                            hits.data());
                              });
        }
        scene_.ThrowOnError("ray casting");
        return hits;
    }

    std::string name() const override { return "embree"; }

   private:
    EmbreeRayCasterParams params_;
    bool two_meshes_;
    detail::EmbreeScene scene_;
};

}  // namespace

std::unique_ptr<RayCaster> MakeEmbreeRayCaster(const TriangleMesh& inner_wall,
                                               const TriangleMesh& outer_wall,
                                               const EmbreeRayCasterParams& params) {
    return std::make_unique<EmbreeRayCaster>(std::vector<const TriangleMesh*>{&inner_wall, &outer_wall},
                                             std::vector<std::string>{"inner_wall", "outer_wall"},
                                             params);
}

std::unique_ptr<RayCaster> MakeEmbreeRayCaster(const TriangleMesh& both_walls,
                                               const EmbreeRayCasterParams& params) {
    return std::make_unique<EmbreeRayCaster>(std::vector<const TriangleMesh*>{&both_walls},
                                             std::vector<std::string>{"both_walls"}, params);
}

}  // namespace pipewall
