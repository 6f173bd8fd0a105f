#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace pipewall::detail {

enum class PlyScalar : std::uint8_t {
    kInt8,
    kUint8,
    kInt16,
    kUint16,
    kInt32,
    kUint32,
    kFloat32,
    kFloat64
};

struct PlyProperty {
    std::string name;
    PlyScalar type = PlyScalar::kFloat32;
    bool is_list = false;
    PlyScalar count_type = PlyScalar::kUint8;  ///< only for lists
};

struct PlyElement {
    std::string name;
    std::uint64_t count = 0;
    std::vector<PlyProperty> properties;
};

enum class PlyEncoding { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
    PlyEncoding encoding = PlyEncoding::kAscii;
    std::vector<PlyElement> elements;
    std::size_t body_offset = 0;      ///< first byte after the end_header line
    std::size_t body_first_line = 0;  ///< line number of that byte, for ascii messages

    /// The first element with this name, or nullptr.
    const PlyElement* Find(std::string_view name) const;
};

/// Parses the header of the PLY file held in `file`. Throws IoError naming `path` on anything
/// that is not a well-formed PLY 1.0 header.
PlyHeader ParsePlyHeader(const std::string& path, std::string_view file);

struct PlyGeometry {
    std::vector<Eigen::Vector3f> vertices;
    std::vector<Eigen::Vector3f> normals;  ///< empty unless the vertices carry nx ny nz
    std::vector<Eigen::Vector3i> triangles;
    /// The file's coordinates are origin + vertex (zero unless read with `recentre`).
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
};

/// Reads the vertex element (x y z, and nx ny nz or normal_x normal_y normal_z when present) and,
/// when `read_faces`, the face element's `vertex_indices` (or `vertex_index`) lists,
/// fan-triangulated. Every element is walked, also the ones skipped, so truncation and wrong
/// counts anywhere in the file are detected. Throws IoError naming `path` on a malformed,
/// truncated or inconsistent file and on a face indexing a missing vertex. Does not check
/// finiteness or emptiness; callers do, with their own wording. With `recentre`, vertices are
/// stored as offsets from the first one, whose file coordinates become `origin` (PointRecentring).
PlyGeometry ReadPly(const std::string& path, bool read_faces, bool recentre = false);

/// Writes a binary little-endian PLY: float x y z [nx ny nz] vertices and, when `triangles` is
/// given, a face element of `uchar int` lists. `normals` is empty or one per vertex.
void WritePly(const std::string& path, const std::vector<Eigen::Vector3f>& vertices,
              const std::vector<Eigen::Vector3f>& normals,
              const std::vector<Eigen::Vector3i>* triangles);

/// Writes a binary little-endian PLY of double x y z vertices at origin + each point (summed in
/// double), so that coordinates far from the origin keep their precision.
void WritePlyDoubles(const std::string& path, const std::vector<Eigen::Vector3f>& points,
                     const Eigen::Vector3d& origin);

}  // namespace pipewall::detail
