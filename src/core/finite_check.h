#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <sstream>
#include <string>
#include <vector>

#include "pipewall/error.h"

namespace pipewall::detail {

/// The InputError for point `index` of `where` (a file, or a stage) holding a non-finite
/// coordinate.
inline InputError NonFiniteError(const std::string& where, const char* what, std::size_t index,
                                 const Eigen::Vector3f& point) {
    std::ostringstream text;
    text << where << ": " << what << " " << index << " has a non-finite coordinate ("
         << point.x() << " " << point.y() << " " << point.z() << ")";
    return InputError(text.str());
}

/// Throws InputError "<where>: <what> <i> has a non-finite coordinate (x y z)" for the first
/// point with a NaN or Inf coordinate.
inline void CheckFinite(const std::string& where, const std::vector<Eigen::Vector3f>& points,
                        const char* what) {
    for (std::size_t i = 0; i < points.size(); ++i) {
        if (!points[i].allFinite()) throw NonFiniteError(where, what, i, points[i]);
    }
}

}  // namespace pipewall::detail
