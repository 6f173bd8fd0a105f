#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "pipewall/map/compare.h"
#include "pipewall/octree/octree_ray_caster.h"

// The JSON form of the public report structs that several modules write (map, pipeline, sweep,
// synth): one ToJson per struct, so a key is spelled once.
namespace pipewall::detail {

/// `stats` as one JSON object, for every report that carries a comparison (compare command,
/// sweep, pipeline summary): pixels, coverage_<a>, coverage_<b>, coverage_both, missing_in_<a>,
/// missing_in_<b>, <b>_finite_in_<a>_holes, rmse, bias, mean_abs, p95_abs, p99_abs, max_abs.
/// `a` and `b` name the compared maps (e.g. "embree", "octree"). NaN figures (no common pixel)
/// are written as null, which is what nlohmann makes of non-finite numbers.
nlohmann::json CompareStatsToJson(const CompareStats& stats, const std::string& a = "a",
                                  const std::string& b = "b");

/// `grid` as one JSON object: x_start, dx, n_x, n_theta, dtheta_deg.
nlohmann::json MapGridToJson(const MapGrid& grid);

/// `stats` as one JSON object, keyed by the field names (leaf_count, branch_count, ...).
nlohmann::json OctreeStatsToJson(const OctreeStats& stats);

}  // namespace pipewall::detail
