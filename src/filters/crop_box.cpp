#include "pipewall/filters/crop_box.h"

#include <cmath>
#include <sstream>

#include "filters/detail/filter_support.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {
constexpr const char* kWhere = "filters.crop";
}  // namespace

void CropBoxParams::Validate() const {
    for (int axis = 0; axis < 3; ++axis) {
        const char name = "xyz"[axis];
        if (!std::isfinite(min[axis]) || !std::isfinite(max[axis]) || min[axis] > max[axis]) {
            std::ostringstream msg;
            msg << kWhere << ": min." << name << " must be finite and <= max." << name << ", got "
                << min[axis] << " > " << max[axis];
            throw ConfigError(msg.str());
        }
    }
}

FilterResult CropBox(const PointCloud& cloud, const CropBoxParams& params) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    detail::CheckFilterInput(cloud, kWhere);
    std::vector<std::uint32_t> kept;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        const Eigen::Vector3f& p = cloud.points[i];
        const bool inside = (p.array() >= params.min.array()).all() &&
                            (p.array() <= params.max.array()).all();
        if (inside != params.negative) kept.push_back(static_cast<std::uint32_t>(i));
    }
    FilterResult result = detail::MakeSelectionResult(cloud, std::move(kept), start);
    std::ostringstream summary;
    summary << (params.negative ? "outside" : "inside") << " [" << params.min.transpose() << "] - ["
           << params.max.transpose() << "]";
    result.detail = summary.str();
    return result;
}

}  // namespace pipewall
