#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/types.h"

namespace pipewall {

/// What one radial ray from the axis found. Distances are from the ray origin (x, 0, 0), mm;
/// +inf means that wall was not hit.
struct RadialHit {
    float inner = std::numeric_limits<float>::infinity();
    float outer = std::numeric_limits<float>::infinity();
    /// Every surface crossing along the ray, both walls together (2 on a clean pipe).
    std::uint32_t hit_count = 0;
};

/// Casts the radial ray pattern of paper §4.2: for every grid cell (i, j) one ray from
/// (x_i, 0, 0) along (0, cos θ_j, sin θ_j). Implementations: EmbreeRayCaster (exact mesh hits)
/// and the octree caster (paper baseline). Results are row-major in grid order.
class RayCaster {
   public:
    virtual ~RayCaster() = default;
    virtual std::vector<RadialHit> CastRadial(const MapGrid& grid) const = 0;
    virtual std::string name() const = 0;
};

}  // namespace pipewall
