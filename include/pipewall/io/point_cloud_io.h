#pragma once

#include <cstddef>
#include <string>
#include <vector>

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

/// A point cloud as a depth camera delivers it: width × height points in row order, NaN
/// coordinates where the camera saw nothing.
struct OrganizedPointCloud {
    std::size_t width = 0;
    std::size_t height = 0;
    std::vector<Eigen::Vector3f> points;
};

/// Reads a `.pcd` keeping its grid (ReadPointCloud drops an organized cloud's NaN points); an
/// unorganized cloud comes back with height 1. Throws IoError naming the file for another
/// extension or a missing, truncated or malformed file, InputError for an infinite coordinate.
OrganizedPointCloud ReadOrganizedPointCloud(const std::string& path);

/// A point cloud whose file coordinates are `origin` + each point. Survey frames put scans
/// kilometres from their origin, where float32 steps are 0.25-0.5 mm; offsets from a point of the
/// scan (held in double) keep float's ~1e-7 relative precision within it.
struct PlacedPointCloud {
    PointCloud cloud;
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
};

/// As ReadPointCloud, but every coordinate is parsed in double and stored as its offset from the
/// file's first finite point, which becomes `origin`: no precision is lost however far the scan
/// lies from the file's origin (as far as the file itself holds it: float32 files are exact too).
PlacedPointCloud ReadPlacedPointCloud(const std::string& path);

/// Writes `.ply` (binary little endian, double x y z = origin + point, summed in double),
/// atomically; normals are not written. Throws IoError for another extension or a write failure.
void WritePlacedPointCloud(const std::string& path, const PlacedPointCloud& placed);

/// Writes `.ply` (binary little endian, float x y z [nx ny nz]) or `.pcd` (binary) chosen by
/// extension, atomically. Throws IoError on an unknown extension or a write failure.
void WritePointCloud(const std::string& path, const PointCloud& cloud);

}  // namespace pipewall
