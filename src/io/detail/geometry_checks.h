#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "pipewall/error.h"

namespace pipewall::detail {

/// The InputError for point `index` of `path` holding a non-finite coordinate.
InputError NonFiniteError(const std::string& path, const char* what, std::size_t index,
                          const Eigen::Vector3f& point);

/// Throws InputError "<path>: <what> <i> has a non-finite coordinate (x y z)" for the first
/// point with a NaN or Inf coordinate.
void CheckFinite(const std::string& path, const std::vector<Eigen::Vector3f>& points,
                 const char* what);

/// Makes `normals` unit length. Throws InputError naming the point for a normal that is
/// non-finite or zero, since PointCloud promises one unit vector per point.
void NormalizeNormals(const std::string& path, std::vector<Eigen::Vector3f>& normals);

/// Appends the fan triangulation (v0, vk, vk+1) of a polygon.
inline void AppendFan(const int* indices, std::size_t count,
                      std::vector<Eigen::Vector3i>& triangles) {
    for (std::size_t k = 1; k + 1 < count; ++k) {
        triangles.emplace_back(indices[0], indices[k], indices[k + 1]);
    }
}

}  // namespace pipewall::detail
