#include "filters/detail/filter_support.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <string>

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

double SecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::string FormatNumber(double value) {
    std::ostringstream out;
    out.precision(6);
    out << value;
    return out.str();
}

double PassThroughFieldValue(const Eigen::Vector3f& p, PassThroughField field) {
    switch (field) {
        case PassThroughField::kX: return p.x();
        case PassThroughField::kY: return p.y();
        case PassThroughField::kZ: return p.z();
        case PassThroughField::kRadius: return std::hypot(double(p.y()), double(p.z()));
    }
    return 0.0;
}

double SorThreshold::Threshold(double multiplier) const {
    const double count = static_cast<double>(count_);
    const double variance = (squared_sum_ - sum_ * sum_ / count) / (count - 1.0);
    return sum_ / count + multiplier * std::sqrt(variance);
}

}  // namespace pipewall::detail
