#include "io/detail/geometry_checks.h"

#include <cmath>
#include <sstream>

#include "pipewall/error.h"

namespace pipewall::detail {
namespace {

std::string Describe(const Eigen::Vector3f& v) {
    std::ostringstream text;
    text << "(" << v.x() << " " << v.y() << " " << v.z() << ")";
    return text.str();
}

}  // namespace

void NormalizeNormals(const std::string& path, std::vector<Eigen::Vector3f>& normals) {
    // Files store normals rounded to float; only renormalise the ones visibly off unit length
    // so that a write/read round trip keeps the exact values.
    constexpr float kUnitTolerance = 1e-4f;
    for (std::size_t i = 0; i < normals.size(); ++i) {
        Eigen::Vector3f& n = normals[i];
        const float length = n.norm();
        if (!std::isfinite(length) || length == 0.0f) {
            throw InputError(path + ": normal of point " + std::to_string(i) +
                             " is not a usable direction " + Describe(n));
        }
        if (std::abs(length - 1.0f) > kUnitTolerance) n /= length;
    }
}

}  // namespace pipewall::detail
