#pragma once

#include <cstdint>
#include <string>

#include "pipewall/types.h"

namespace pipewall {

/// Reads a triangle mesh by extension: `.ply` (ascii or binary, with a face element; polygons are
/// fan-triangulated), `.obj`, `.stl` (ascii or binary). Throws IoError naming the file when it is
/// missing, truncated, malformed, or a face indexes a vertex that does not exist; InputError when
/// it has no faces or a NaN/Inf vertex.
TriangleMesh ReadMesh(const std::string& path);

/// A mesh whose file coordinates are `origin` + each vertex (see PlacedPointCloud).
struct PlacedMesh {
    TriangleMesh mesh;
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
};

/// As ReadMesh, but vertices are parsed in double (PLY, OBJ) and stored as offsets from the
/// first one, which becomes `origin`: meshes in survey coordinates keep their precision.
PlacedMesh ReadPlacedMesh(const std::string& path);

/// Writes a binary little-endian PLY (float vertices, int32 triangle lists), atomically.
void WriteMesh(const std::string& path, const TriangleMesh& mesh);

/// What a geometry file holds, decided from its header without reading it whole: a `.ply` with
/// at least one face is a mesh, any other `.ply` a point cloud; `.obj`/`.stl` are meshes;
/// `.pcd`/`.xyz`/`.txt`/`.csv` are point clouds. Throws IoError on a missing file or an
/// unknown extension.
enum class GeometryKind { kPointCloud, kMesh };
GeometryKind ProbeGeometryKind(const std::string& path);

/// How many points (or vertices) a geometry file holds, for planning a run before reading it: a
/// PLY's declared vertex count; for the other formats an estimate from the file's size (binary
/// PCD 12 bytes a point, text 30, OBJ 40, STL 17). Throws IoError on a missing file or an unknown
/// extension, or a malformed PLY header.
std::uint64_t ProbePointCount(const std::string& path);

}  // namespace pipewall
