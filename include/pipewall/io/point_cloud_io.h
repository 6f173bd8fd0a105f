#pragma once

#include <string>

#include "pipewall/types.h"

namespace pipewall {

/// Reads a point cloud, choosing the format by extension: `.ply` (ascii, binary little/big endian;
/// x, y, z as float or double in any property order; nx, ny, nz used when present; other
/// properties ignored), `.pcd` (PCL's ascii, binary and binary_compressed encodings; NaN points of
/// organized clouds are dropped), `.xyz`, `.txt`, `.csv` (three or six numbers a line, separated by
/// spaces, tabs, commas or semicolons; `#` comments and one header line allowed).
/// Throws IoError naming the file on a missing, truncated or malformed file, and InputError when
/// it holds no points or a NaN/Inf coordinate (the message gives the point's index).
PointCloud ReadPointCloud(const std::string& path);

/// Writes `.ply` (binary little endian, float x y z [nx ny nz]) or `.pcd` (binary) chosen by
/// extension, atomically. Throws IoError on an unknown extension or a write failure.
void WritePointCloud(const std::string& path, const PointCloud& cloud);

}  // namespace pipewall
