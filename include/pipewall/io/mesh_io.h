#pragma once

#include <string>

#include "pipewall/types.h"

namespace pipewall {

/// Reads a triangle mesh by extension: `.ply` (ascii or binary, with a face element; polygons are
/// fan-triangulated), `.obj`, `.stl` (ascii or binary). Throws IoError naming the file when it is
/// missing, truncated, malformed, or a face indexes a vertex that does not exist; InputError when
/// it has no faces or a NaN/Inf vertex.
TriangleMesh ReadMesh(const std::string& path);

/// Writes a binary little-endian PLY (float vertices, int32 triangle lists), atomically.
void WriteMesh(const std::string& path, const TriangleMesh& mesh);

/// What a geometry file holds, decided from its header without reading it whole: a `.ply` with
/// at least one face is a mesh, any other `.ply` a point cloud; `.obj`/`.stl` are meshes;
/// `.pcd`/`.xyz`/`.txt`/`.csv` are point clouds. Throws IoError on a missing file or an
/// unknown extension.
enum class GeometryKind { kPointCloud, kMesh };
GeometryKind ProbeGeometryKind(const std::string& path);

}  // namespace pipewall
