#include "pipewall/reference/pcl_frame_filters.h"

#include <pcl/filters/passthrough.h>
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <vector>

#include "core/timing.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

using detail::SecondsSince;

pcl::PointCloud<pcl::PointXYZ> ToPcl(const PointCloud& cloud) {
    pcl::PointCloud<pcl::PointXYZ> out;
    out.resize(cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        out[i] = pcl::PointXYZ(cloud.points[i].x(), cloud.points[i].y(), cloud.points[i].z());
    }
    out.width = static_cast<std::uint32_t>(cloud.size());
    out.height = 1;
    out.is_dense = true;
    return out;
}

}  // namespace

FrameFilterResult FilterFrameWithPcl(const Frame& frame, const FrameFilterParams& params) {
    const auto start = std::chrono::steady_clock::now();
    ValidateFrameFilter(params);
    const PointCloud finite = ToPointCloud(frame);
    if (finite.empty()) return KeepFrameSelection(frame, {});  // its error for an empty frame
    const auto input = ToPcl(finite).makeShared();
    if (const auto* voxel = std::get_if<VoxelGridParams>(&params)) {
        const Aabb box = BoundsOf(finite.points);
        const double inverse = 1.0 / voxel->leaf_size;
        double cells = 1.0;
        for (int axis = 0; axis < 3; ++axis) {
            cells *= std::floor((box.max[axis] - box.min[axis]) * inverse) + 1.0;
        }
        if (cells > double(std::numeric_limits<std::int32_t>::max())) {
            std::ostringstream message;
            message << "stream.filter.voxelgrid: PCL's voxel indices overflow 32 bits (it would "
                       "return the cloud unfiltered), got "
                    << cells << " cells";
            throw InputError(message.str());
        }
        pcl::VoxelGrid<pcl::PointXYZ> grid;
        grid.setInputCloud(input);
        const float leaf = static_cast<float>(voxel->leaf_size);
        grid.setLeafSize(leaf, leaf, leaf);
        pcl::PointCloud<pcl::PointXYZ> out;
        grid.filter(out);
        std::vector<Eigen::Vector3f> points;
        points.reserve(out.size());
        for (const auto& q : out.points) points.emplace_back(q.x, q.y, q.z);
        FrameFilterResult result = ReplaceFramePoints(frame, std::move(points));
        result.seconds = SecondsSince(start);
        return result;
    }
    pcl::Indices kept;
    if (const auto* pass = std::get_if<PassThroughParams>(&params)) {
        if (pass->field == PassThroughField::kRadius) {
            throw ConfigError("stream.filter.passthrough: PCL has no radius field, got radius");
        }
        pcl::PassThrough<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setFilterFieldName(pass->field == PassThroughField::kX   ? "x"
                                  : pass->field == PassThroughField::kY ? "y"
                                                                        : "z");
        filter.setFilterLimits(static_cast<float>(pass->min), static_cast<float>(pass->max));
        filter.setNegative(pass->negative);
        filter.filter(kept);
    } else if (const auto* sor = SorParamsOf(params)) {
        pcl::StatisticalOutlierRemoval<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setMeanK(sor->mean_k);
        filter.setStddevMulThresh(sor->multiplier);
        filter.filter(kept);
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        pcl::RadiusOutlierRemoval<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setRadiusSearch(ror->radius);
        filter.setMinNeighborsInRadius(ror->min_neighbors);
        filter.filter(kept);
    }
    FrameFilterResult result =
        KeepFrameSelection(frame, std::vector<std::uint32_t>(kept.begin(), kept.end()));
    result.seconds = SecondsSince(start);
    return result;
}

}  // namespace pipewall
