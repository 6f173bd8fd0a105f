#pragma once

#include <string>

#include "pipewall/error.h"
#include "pipewall/types.h"

namespace pipewall::detail {

/// Throws InputError (`<where>: triangle <t> indexes a missing vertex, got <i> of <n>`) when a
/// triangle of `mesh` indexes outside its vertices.
inline void CheckTriangleIndices(const TriangleMesh& mesh, const char* where) {
    const int n = static_cast<int>(mesh.vertices.size());
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
        for (int e = 0; e < 3; ++e)
            if (mesh.triangles[t][e] < 0 || mesh.triangles[t][e] >= n)
                throw InputError(std::string(where) + ": triangle " + std::to_string(t) +
                                 " indexes a missing vertex, got " +
                                 std::to_string(mesh.triangles[t][e]) + " of " + std::to_string(n));
}

}  // namespace pipewall::detail
