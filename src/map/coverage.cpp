#include "pipewall/map/coverage.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/map/map_regions.h"
#include "core/knn.h"
#include "core/point_grid.h"

namespace pipewall {

namespace {

constexpr const char* kWhere = "recon.coverage";
// A hit with the covering points around it: the mean of their unit directions from the hit is
// short (0 when evenly around, 2/π ≈ 0.64 along a straight rim). Three points can surround it.
constexpr int kMinBalancedPoints = 3;
constexpr double kMaxImbalance = 0.5;
// The ends' zone, in point spacings, where the rim rule gives way.
constexpr double kEndZoneSpacings = 2.0;

// Squared coverage radius of every point of one wall.
std::vector<float> CoverageRadiiSquared(const PointCloud& cloud, const CoverageParams& params) {
    const std::size_t n = cloud.points.size();
    if (params.max_distance > 0.0 || params.local_neighbors == 0) {
        const double r = params.max_distance > 0.0 ? params.max_distance
                                                    : params.spacing_multiple * params.point_spacing;
        return std::vector<float>(n, static_cast<float>(r * r));
    }
    // The point itself comes first in the neighbour list.
    const detail::KNearest knn = detail::FindKNearest(cloud.points, params.local_neighbors + 1);
    const double low = params.point_spacing, high = params.max_spacing_ratio * params.point_spacing;
    std::vector<float> radii2(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double spacing =
            knn.k > 1 ? std::sqrt(double{knn.sq_dists[i * knn.k + knn.k - 1]}) : high;
        const double r = params.spacing_multiple * std::clamp(spacing, low, high);
        radii2[i] = static_cast<float>(r * r);
    }
    return radii2;
}

// A hit is covered by a scan point whose disc holds it. The RIMLS surface curls away from the
// data past a hole's rim, so where the covering points all lie on one side of the hit (their mean
// direction from it is long: a rim), only the inner `rim_share` of a disc counts. Within a couple
// of spacings of the scan's ends (`at_end`) every hit has its points on one side along the axis,
// so there any covering point counts.
// `points` holds the grid's points in cell order with their squared coverage radii; `cache` is
// the calling thread's.
bool Covered(const detail::PointGrid& grid, const std::vector<Eigen::Vector4f>& points,
             const Eigen::Vector3d& p, double search_radius, double rim_share, bool at_end,
             detail::PointGrid::BoxCache& cache) {
    const double rim2 = rim_share * rim_share;
    // Any disc whose inner share holds the hit settles it, and most hits have one in their own
    // cell: look there first, before the full pass (which starts at the box's corner cell).
    bool near = false;
    grid.ForEachCellInBox(p, p, [&](std::uint32_t begin, std::uint32_t end) {
        for (std::uint32_t k = begin; k < end && !near; ++k)
            near = (points[k].head<3>().cast<double>() - p).squaredNorm() <= rim2 * points[k].w();
    });
    if (near) return true;
    Eigen::Vector3d directions = Eigen::Vector3d::Zero();
    int covering = 0;
    grid.ForEachCellInBox(p.array() - search_radius, p.array() + search_radius, cache,
                          [&](std::uint32_t begin, std::uint32_t end) {
                              for (std::uint32_t k = begin; k < end && !near; ++k) {
                                  const Eigen::Vector3d d = points[k].head<3>().cast<double>() - p;
                                  const double d2 = d.squaredNorm();
                                  const double radius2 = points[k].w();
                                  if (d2 > radius2) continue;
                                  near = d2 <= rim2 * radius2;
                                  directions += d / std::sqrt(std::max(d2, 1e-24));
                                  ++covering;
                              }
                          });
    return near || (at_end && covering > 0) ||
           (covering >= kMinBalancedPoints && directions.norm() <= kMaxImbalance * covering);
}

// The axial extent of one wall's points.
struct AxialEnds {
    double lo = 0.0, hi = 0.0;
    bool Near(double x, double distance) const { return x < lo + distance || x > hi - distance; }
};

AxialEnds AxialEndsOf(const PointCloud& cloud) {
    const Aabb box = BoundsOf(cloud.points);
    return box.valid() ? AxialEnds{box.min.x(), box.max.x()} : AxialEnds{};
}

struct Counts {
    std::size_t checked = 0, inner = 0, outer = 0;
    void Add(const Counts& o) {
        checked += o.checked;
        inner += o.inner;
        outer += o.outer;
    }
};

}  // namespace

void CoverageParams::Validate() const {
    const auto fail = [](const std::string& what, double got) {
        throw ConfigError(std::string(kWhere) + ": " + what + ", got " + std::to_string(got));
    };
    if (!(max_distance >= 0.0) || !std::isfinite(max_distance))
        fail("max_distance must be >= 0", max_distance);
    if (!(point_spacing >= 0.0) || !std::isfinite(point_spacing))
        fail("point_spacing must be >= 0", point_spacing);
    if (!(spacing_multiple > 0.0) || !std::isfinite(spacing_multiple))
        fail("spacing_multiple must be > 0", spacing_multiple);
    if (max_distance == 0.0 && point_spacing == 0.0)
        fail("max_distance or point_spacing must be > 0", 0.0);
    if (local_neighbors < 0) fail("local_neighbors must be >= 0", local_neighbors);
    if (!std::isnan(min_masked_area) && !(min_masked_area >= 0.0 && std::isfinite(min_masked_area)))
        fail("min_masked_area must be >= 0 or NaN (derived)", min_masked_area);
    if (!(max_spacing_ratio >= 1.0) || !std::isfinite(max_spacing_ratio))
        fail("max_spacing_ratio must be >= 1", max_spacing_ratio);
    if (!(rim_share > 0.0 && rim_share <= 1.0)) fail("rim_share must be in (0, 1]", rim_share);
}

namespace {

// One wall's points prepared for the coverage test: hashed into cells of the largest coverage
// radius, each with its squared radius, and the wall's axial extent.
struct CoveringWall {
    detail::PointGrid grid;
    std::vector<Eigen::Vector4f> ordered;
    AxialEnds ends;

    CoveringWall(const PointCloud& points, const CoverageParams& params, double radius,
                 const char* wall)
        : grid(detail::WallPointGrid(points, radius, kWhere, wall)),
          ordered(detail::PointsInCellOrder(grid, points, CoverageRadiiSquared(points, params))),
          ends(AxialEndsOf(points)) {}
};

struct UncoveredPixels {
    std::vector<std::uint8_t> uncovered;
    Counts counts;
};

// Every measured pixel (not hole-filled) whose inner or outer hit no scan point of its wall covers.
UncoveredPixels FindUncoveredPixels(const ThicknessMap& map, const CoveringWall& inner,
                                    const CoveringWall& outer, const CoverageParams& params) {
    const MapGrid& g = map.grid;
    const bool has_filled = map.filled.size() == g.size();
    const double radius = params.Radius();
    const double end_zone =
        params.max_distance > 0.0 ? params.max_distance : kEndZoneSpacings * params.point_spacing;
    UncoveredPixels out;
    out.uncovered.assign(g.size(), 0);
    out.counts = tbb::parallel_reduce(
        tbb::blocked_range<int>(0, g.n_x), Counts{},
        [&](const tbb::blocked_range<int>& rows, Counts c) {
            detail::PointGrid::BoxCache inner_cache, outer_cache;
            for (int i = rows.begin(); i != rows.end(); ++i) {
                const double x = g.X(i);
                for (int j = 0; j < g.n_theta; ++j) {
                    const std::size_t k = g.Index(i, j);
                    if (!std::isfinite(map.thickness[k]) || (has_filled && map.filled[k])) continue;
                    ++c.checked;
                    const double t = g.Theta(j);
                    const Eigen::Vector3d dir(0.0, std::cos(t), std::sin(t));
                    const Eigen::Vector3d axis(x, 0.0, 0.0);
                    const double r_in = map.inner_radius[k];
                    const double r_out = map.outer_radius[k];
                    const bool inner_ok =
                        std::isfinite(r_in) &&
                        Covered(inner.grid, inner.ordered, axis + r_in * dir, radius,
                                params.rim_share, inner.ends.Near(x, end_zone), inner_cache);
                    const bool outer_ok =
                        std::isfinite(r_out) &&
                        Covered(outer.grid, outer.ordered, axis + r_out * dir, radius,
                                params.rim_share, outer.ends.Near(x, end_zone), outer_cache);
                    if (inner_ok && outer_ok) continue;
                    c.inner += !inner_ok;
                    c.outer += !outer_ok;
                    out.uncovered[k] = 1;
                }
            }
            return c;
        },
        [](Counts a, const Counts& b) {
            a.Add(b);
            return a;
        });
    return out;
}

// An uncovered pixel is masked only as part of a no-data region (its uncovered neighbours and
// any unmeasured ones) of at least min_masked_area: true holes are contiguous, while in a
// sparse stretch of scan a lone gap between random samples leaves a pixel or two that are wall.
void MaskHoleSizedRegions(ThicknessMap& map, const std::vector<std::uint8_t>& uncovered,
                          double min_area, CoverageMaskReport& report) {
    const MapGrid& g = map.grid;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::vector<float> candidate = map.thickness;
    for (std::size_t k = 0; k < candidate.size(); ++k) {
        if (uncovered[k]) candidate[k] = nan;
    }
    double radius_sum = 0.0;
    std::size_t radius_count = 0;
    for (const float r : map.outer_radius) {
        if (std::isfinite(r)) {
            radius_sum += r;
            ++radius_count;
        }
    }
    const double pixel_area =
        g.dx * g.dtheta() * (radius_count ? radius_sum / radius_count : 0.0);
    const MapRegions regions = LabelNanRegions(g, candidate);
    for (const auto& region : regions.pixels) {
        const bool is_hole = region.size() * pixel_area >= min_area;
        for (const std::size_t k : region) {
            if (!uncovered[k]) continue;
            if (!is_hole) {
                ++report.kept_small_gaps;
                continue;
            }
            map.thickness[k] = map.inner_radius[k] = map.outer_radius[k] = nan;
            ++report.masked;
        }
    }
}

}  // namespace

CoverageMaskReport MaskUncoveredPixels(ThicknessMap& map, const PointCloud& inner_points,
                                       const PointCloud& outer_points,
                                       const CoverageParams& params) {
    params.Validate();
    ValidateGrid(map.grid, kWhere);
    RequireRadiusLayers(map, kWhere);
    const double radius = params.Radius();
    const CoveringWall inner(inner_points, params, radius, "inner");
    const CoveringWall outer(outer_points, params, radius, "outer");
    const UncoveredPixels found = FindUncoveredPixels(map, inner, outer, params);

    CoverageMaskReport report;
    report.max_distance = radius;
    report.checked = found.counts.checked;
    report.inner_uncovered = found.counts.inner;
    report.outer_uncovered = found.counts.outer;
    MaskHoleSizedRegions(map, found.uncovered, params.MinMaskedArea(), report);
    return report;
}

}  // namespace pipewall
