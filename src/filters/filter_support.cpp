#include "filters/detail/filter_support.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "core/timing.h"
#include "pipewall/error.h"

namespace pipewall::detail {

void CheckFilterInput(const PointCloud& cloud, std::string_view where) {
    const std::string prefix(where);
    if (cloud.empty()) throw InputError(prefix + ": input cloud is empty, got 0 points");
    if (cloud.size() > std::numeric_limits<std::uint32_t>::max()) {
        throw InputError(prefix + ": more points than 32-bit indices address, got " +
                         std::to_string(cloud.size()));
    }
    if (!cloud.normals.empty() && cloud.normals.size() != cloud.size()) {
        throw InputError(prefix + ": normals must be empty or one per point, got " +
                         std::to_string(cloud.normals.size()) + " normals for " +
                         std::to_string(cloud.size()) + " points");
    }
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        const Eigen::Vector3f& p = cloud.points[i];
        if (!p.allFinite()) {
            std::ostringstream msg;
            msg << prefix << ": point " << i << " has a non-finite coordinate (remove NaN points "
                << "first), got (" << p.x() << ", " << p.y() << ", " << p.z() << ")";
            throw InputError(msg.str());
        }
    }
}

PointCloud SelectPoints(const PointCloud& cloud, const std::vector<std::uint32_t>& kept) {
    PointCloud out;
    out.points.reserve(kept.size());
    for (std::uint32_t i : kept) out.points.push_back(cloud.points[i]);
    if (cloud.has_normals()) {
        out.normals.reserve(kept.size());
        for (std::uint32_t i : kept) out.normals.push_back(cloud.normals[i]);
    }
    return out;
}

FilterResult MakeSelectionResult(const PointCloud& cloud, std::vector<std::uint32_t> kept,
                                 std::chrono::steady_clock::time_point start) {
    FilterResult result;
    result.cloud = SelectPoints(cloud, kept);
    result.kept_indices = std::move(kept);
    result.points_in = cloud.size();
    result.points_out = result.cloud.size();
    result.seconds = SecondsSince(start);
    return result;
}

}  // namespace pipewall::detail
