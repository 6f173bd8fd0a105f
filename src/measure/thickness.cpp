#include "pipewall/measure/thickness.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {

ThicknessMap MeasureThickness(const RayCaster& caster, const MapGrid& grid, MeasureReport* report) {
    ValidateGrid(grid, "measure");
    const auto start = std::chrono::steady_clock::now();
    const std::vector<RadialHit> hits = caster.CastRadial(grid);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ThicknessMap map = ThicknessFromHits(grid, hits, caster.name(), report);
    if (report) {
        report->seconds = seconds;
        report->rays_per_second = seconds > 0.0 ? static_cast<double>(report->rays) / seconds : 0.0;
    }
    return map;
}

ThicknessMap ThicknessFromHits(const MapGrid& grid, const std::vector<RadialHit>& hits,
                               const std::string& mode, MeasureReport* report) {
    if (hits.size() != grid.size()) {
        throw Error("measure: caster " + mode + " returned the wrong number of rays, got " +
                    std::to_string(hits.size()) + " for a grid of " + std::to_string(grid.size()));
    }
    ThicknessMap map = ThicknessMap::Empty(grid, /*with_radii=*/true);
    map.metadata["mode"] = mode;
    MeasureReport counts;
    counts.rays = hits.size();
    for (std::size_t k = 0; k < hits.size(); ++k) {
        const RadialHit& hit = hits[k];
        // Rays start on the axis with unit direction, so the hit distance is the wall radius.
        if (std::isfinite(hit.inner)) map.inner_radius[k] = hit.inner;
        if (std::isfinite(hit.outer)) map.outer_radius[k] = hit.outer;
        if (std::isfinite(hit.inner) && std::isfinite(hit.outer)) {
            map.thickness[k] = hit.outer - hit.inner;
        }
        switch (hit.hit_count) {
            case 0: ++counts.rays_no_hit; break;
            case 1: ++counts.rays_one_hit; break;
            case 2: ++counts.rays_two_hits; break;
            default: ++counts.rays_extra_hits; break;
        }
    }
    if (report) *report = counts;
    return map;
}

double MedianRadius(const TriangleMesh& mesh) {
    if (mesh.vertices.empty()) {
        throw InputError("measure: MedianRadius needs a mesh with vertices, got 0");
    }
    std::vector<double> radii;
    radii.reserve(mesh.vertices.size());
    for (const auto& v : mesh.vertices) radii.push_back(std::hypot(double{v.y()}, double{v.z()}));
    const std::size_t mid = radii.size() / 2;
    std::nth_element(radii.begin(), radii.begin() + mid, radii.end());
    if (radii.size() % 2 == 1) return radii[mid];
    const double upper = radii[mid];
    const double lower = *std::max_element(radii.begin(), radii.begin() + mid);
    return 0.5 * (lower + upper);
}

}  // namespace pipewall
