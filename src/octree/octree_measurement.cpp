#include <chrono>

#include "core/timing.h"
#include "pipewall/octree/octree_ray_caster.h"

namespace pipewall {

OctreeMeasurement MeasureWithOctree(const PointCloud& cloud, const MapGrid& grid,
                                    const OctreeParams& params) {
    using Clock = std::chrono::steady_clock;
    OctreeMeasurement m;
    auto start = Clock::now();
    const OctreeRayCaster caster(cloud, params);
    m.build_seconds = detail::SecondsSince(start);
    start = Clock::now();
    const std::vector<RadialHit> hits = caster.CastRadial(grid);
    const double cast_seconds = detail::SecondsSince(start);
    m.stats = ComputeOctreeStats(caster, hits);
    m.map = ThicknessFromHits(grid, hits, caster.name(), &m.report);
    m.report.seconds = cast_seconds;
    m.report.rays_per_second = m.report.seconds > 0.0 ? hits.size() / m.report.seconds : 0.0;
    return m;
}

}  // namespace pipewall
