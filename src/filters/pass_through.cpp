#include "pipewall/filters/pass_through.h"

#include <cmath>
#include <sstream>

#include "filters/detail/filter_support.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {

constexpr const char* kWhere = "filters.passthrough";

const char* FieldName(PassThroughField field) {
    switch (field) {
        case PassThroughField::kX: return "x";
        case PassThroughField::kY: return "y";
        case PassThroughField::kZ: return "z";
        case PassThroughField::kRadius: return "radius";
    }
    return "?";
}

}  // namespace

void PassThroughParams::Validate() const {
    if (std::isnan(min) || std::isnan(max) || min > max) {
        std::ostringstream msg;
        msg << kWhere << ": min must be <= max and neither NaN, got min " << min << ", max " << max;
        throw ConfigError(msg.str());
    }
    const int f = static_cast<int>(field);
    if (f < 0 || f > static_cast<int>(PassThroughField::kRadius)) {
        throw ConfigError(std::string(kWhere) + ": field must be x, y, z or radius, got " +
                          std::to_string(f));
    }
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

FilterResult PassThrough(const PointCloud& cloud, const PassThroughParams& params) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    detail::CheckFilterInput(cloud, kWhere);
    std::vector<std::uint32_t> kept;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        const double v = PassThroughFieldValue(cloud.points[i], params.field);
        if (PassThroughKeeps(params, v)) kept.push_back(static_cast<std::uint32_t>(i));
    }
    FilterResult result = detail::MakeSelectionResult(cloud, std::move(kept), start);
    std::ostringstream summary;
    summary << FieldName(params.field) << (params.negative ? " outside [" : " in [") << params.min
           << ", " << params.max << "]";
    result.detail = summary.str();
    return result;
}

}  // namespace pipewall
