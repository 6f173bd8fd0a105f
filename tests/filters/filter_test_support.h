#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cstdint>
#include <string>
#include <vector>

#include "pipewall/types.h"

namespace pipewall::test {

/// A dense, unorganized PCL copy of `cloud` (so PCL picks its k-d tree, not the organized search).
pcl::PointCloud<pcl::PointXYZ>::Ptr ToPcl(const PointCloud& cloud);

/// The finite points of a real PCD file under PIPEWALL_REAL_DATA_DIR, multiplied by `scale`
/// (1000 turns the Kinect frames' metres into mm), keeping every `stride`-th finite point so the
/// PCL oracles stay quick.
PointCloud LoadRealCloud(const std::string& relative_path, float scale, int stride = 1);

/// A pipe surface (cylinder shell of radius 275 mm along x, 0 <= x <= 400 mm, Gaussian radial
/// noise 0.2 mm, uniform random density about 0.3 points/mm², so ~1 mm spacing) with
/// `surface_points` points, followed by five outlier clusters of 4–30 points and 200 isolated
/// points scattered in the bounding box.
PointCloud MakeNoisyPipe(std::size_t surface_points, std::uint32_t seed);

/// Indices as PCL reports them, converted for comparison with FilterResult::kept_indices.
std::vector<std::uint32_t> ToU32(const std::vector<int>& indices);

}  // namespace pipewall::test
