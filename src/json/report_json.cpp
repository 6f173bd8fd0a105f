#include "json/report_json.h"

namespace pipewall::detail {

nlohmann::json CompareStatsToJson(const CompareStats& stats, const std::string& a,
                                  const std::string& b) {
    return {{"pixels", stats.pixels},
            {"coverage_" + a, stats.coverage_a},
            {"coverage_" + b, stats.coverage_b},
            {"coverage_both", stats.coverage_both},
            {"missing_in_" + a, stats.missing_in_a},
            {"missing_in_" + b, stats.missing_in_b},
            {b + "_finite_in_" + a + "_holes", stats.b_finite_in_a_holes},
            {"rmse", stats.rmse},
            {"bias", stats.bias},
            {"mean_abs", stats.mean_abs},
            {"p95_abs", stats.p95_abs},
            {"p99_abs", stats.p99_abs},
            {"max_abs", stats.max_abs},
            {"sigma_pixels", stats.sigma_pixels},
            {"within_3_sigma", stats.within_3_sigma},
            {"median_sigma", stats.median_sigma}};
}

nlohmann::json MapGridToJson(const MapGrid& grid) {
    return {{"x_start", grid.x_start},
            {"dx", grid.dx},
            {"n_x", grid.n_x},
            {"n_theta", grid.n_theta},
            {"dtheta_deg", 360.0 / grid.n_theta}};
}

nlohmann::json OctreeStatsToJson(const OctreeStats& stats) {
    return {{"leaf_count", stats.leaf_count},
            {"branch_count", stats.branch_count},
            {"max_possible_intersections", stats.max_possible_intersections},
            {"rays", stats.rays},
            {"voxel2_count", stats.voxel2_count},
            {"zero_count", stats.zero_count},
            {"other_count", stats.other_count},
            {"total_intersections", stats.total_intersections}};
}

}  // namespace pipewall::detail
