#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pipewall/types.h"

namespace pipewall {

/// Pinhole intrinsics of a depth camera: pixel (u, v) of depth z (mm) is the point
/// ((u - cx) z / fx, (v - cy) z / fy, z), u = column, v = row.
struct CameraIntrinsics {
    double fx = 525.0;  ///< focal length along u, pixels (> 0)
    double fy = 525.0;  ///< focal length along v, pixels (> 0)
    double cx = 320.0;  ///< principal point column, pixels
    double cy = 240.0;  ///< principal point row, pixels

    /// Throws ConfigError `stream.intrinsics: ...` when a focal length is not > 0 or a value is
    /// not finite.
    void Validate() const;
};

/// A 16-bit depth image in mm, row-major; 0 = no measurement (Kinect convention).
struct DepthImage {
    int width = 0;                   ///< columns
    int height = 0;                  ///< rows
    std::vector<std::uint16_t> depth_mm;  ///< width × height values, mm

    std::uint16_t at(int u, int v) const { return depth_mm[std::size_t(v) * width + u]; }
};

/// One camera frame. Organized frames keep one point per pixel (row-major, NaN = invalid
/// pixel), so neighbours can be found on the pixel grid; unorganized frames (e.g. a voxel grid's
/// centroids) have height 1 and only finite points.
struct Frame {
    std::uint32_t camera_id = 0;   ///< which camera took it
    std::uint64_t sequence = 0;    ///< capture instant index, shared by all cameras
    std::int64_t capture_ns = 0;   ///< capture time, ns since the Unix epoch (system clock)
    int width = 0;                 ///< columns (points when unorganized)
    int height = 0;                ///< rows (1 when unorganized)
    bool organized = false;        ///< true: points.size() == width × height, pixel grid layout
    CameraIntrinsics intrinsics;   ///< valid for organized frames
    /// Camera to common (merge) frame, mm.
    Eigen::Isometry3f pose = Eigen::Isometry3f::Identity();
    std::vector<Eigen::Vector3f> points;  ///< mm, camera frame

    /// Number of finite points.
    std::size_t CountValid() const;
};

/// Back-projects a depth image (0 = invalid → NaN point) into an organized frame; a pixel's depth
/// is its value × `depth_scale` mm (1: the values are mm; a quantised depth codec's step otherwise).
Frame BackProject(const DepthImage& depth, const CameraIntrinsics& intrinsics,
                  float depth_scale = 1.0f);

/// The depth image of an organized frame: round(z) in mm, 0 for invalid points and for z
/// outside [0.5, 65535.5) mm. Throws InputError on an unorganized frame.
DepthImage ToDepthImage(const Frame& frame);

/// The finite points of a frame in pixel order (the unorganized cloud the frame stands for).
PointCloud ToPointCloud(const Frame& frame);

/// Reads a 16-bit greyscale depth image (TIFF, strips or tiles, or PNG, told apart by their
/// signatures; values in mm). Throws IoError naming the file when it cannot be read, is neither
/// format, has other than 1 channel or 16-bit unsigned samples, or states a size beyond the
/// memory limit (MemoryLimitBytes' default).
DepthImage ReadDepthImage(const std::string& path);

/// Reads the focal lengths and principal point of the depth camera from a PCL `pclzf` intrinsics
/// XML (`<depth><focal_length_x>` ...). Throws IoError when a field is missing.
CameraIntrinsics ReadIntrinsicsXml(const std::string& path);

/// Reads an organized PCD (metres, as PCL and OpenNI write them) into an organized frame in mm.
/// The intrinsics are fitted to the points by least squares (u against x/z, v against y/z).
/// Throws IoError when the file cannot be read, InputError when it is not organized.
Frame ReadOrganizedPcd(const std::string& path);

/// Reads a frame from `path`: an organized `.pcd`, or a 16-bit depth `.tif/.tiff/.png` with the
/// intrinsics read from the sibling `<stem minus _depth>_intrinsics.xml` when it exists (else the
/// defaults of CameraIntrinsics).
Frame ReadFrame(const std::string& path);

/// The largest distance, in pixels, between the projection of a valid point of an organized
/// frame and its pixel's centre (about 1e-4 for back-projected depth images). The organized
/// outlier filters widen their pixel windows by twice this so that they stay exact.
double MaxPixelDeviation(const Frame& frame);

}  // namespace pipewall
