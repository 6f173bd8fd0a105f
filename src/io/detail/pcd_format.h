#pragma once

#include <string>

#include "pipewall/io/point_cloud_io.h"
#include "pipewall/types.h"

namespace pipewall::detail {

/// Reads a PCD file in any of PCL's encodings (ascii, binary, binary_compressed): x y z, plus
/// normal_x normal_y normal_z when present; other fields are skipped. Points of an organized cloud
/// (HEIGHT > 1) with a NaN coordinate are dropped, as PCL marks missing returns that way. Throws
/// IoError naming `path` on a malformed, truncated or inconsistent file, InputError on a
/// non-finite coordinate that is not such a missing return. May return an empty cloud. With
/// `origin`, points are stored as offsets from the first finite one, whose file coordinates are
/// written there (PointRecentring).
PointCloud ReadPcd(const std::string& path, Eigen::Vector3d* origin = nullptr);

/// Reads a PCD keeping an organized cloud's grid: its NaN points stay in place (ReadPcd drops
/// them), normals are skipped. Throws as ReadPcd does.
OrganizedPointCloud ReadOrganizedPcd(const std::string& path);

/// Writes a binary PCD (float x y z [normal_x normal_y normal_z]), atomically.
void WritePcd(const std::string& path, const PointCloud& cloud);

}  // namespace pipewall::detail
