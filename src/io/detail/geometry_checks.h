#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "core/finite_check.h"

namespace pipewall::detail {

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
