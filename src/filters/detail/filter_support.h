#pragma once

#include <chrono>
#include <cstdint>
#include <string_view>
#include <vector>

#include "pipewall/filters/filter_result.h"
#include "pipewall/types.h"

namespace pipewall::detail {

/// Throws InputError `<where>: ...` when the cloud is empty, has a non-finite coordinate, has
/// more points than 32-bit indices address, or has a normals array of the wrong size.
void CheckFilterInput(const PointCloud& cloud, std::string_view where);

/// The points (and normals, when present) at `kept` in input order.
PointCloud SelectPoints(const PointCloud& cloud, const std::vector<std::uint32_t>& kept);

/// Fills `result` from `kept` (input indices, ascending) and stamps the time since `start`.
FilterResult MakeSelectionResult(const PointCloud& cloud, std::vector<std::uint32_t> kept,
                                 std::chrono::steady_clock::time_point start);

}  // namespace pipewall::detail
