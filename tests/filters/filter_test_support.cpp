#include "filter_test_support.h"

#include <pcl/filters/filter.h>
#include <pcl/io/pcd_io.h>

#include <cmath>
#include <random>
#include <stdexcept>

namespace pipewall::test {

pcl::PointCloud<pcl::PointXYZ>::Ptr ToPcl(const PointCloud& cloud) {
    pcl::PointCloud<pcl::PointXYZ>::Ptr out(new pcl::PointCloud<pcl::PointXYZ>);
    out->reserve(cloud.size());
    for (const auto& p : cloud.points) out->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
    out->width = static_cast<std::uint32_t>(cloud.size());
    out->height = 1;
    out->is_dense = true;
    return out;
}

PointCloud LoadRealCloud(const std::string& relative_path, float scale, int stride) {
    const std::string path = std::string(PIPEWALL_REAL_DATA_DIR) + "/" + relative_path;
    pcl::PointCloud<pcl::PointXYZ> raw;
    if (pcl::io::loadPCDFile(path, raw) != 0) throw std::runtime_error("cannot read " + path);
    PointCloud cloud;
    long finite = 0;
    for (const auto& p : raw) {
        if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && finite++ % stride == 0) {
            cloud.points.emplace_back(p.x * scale, p.y * scale, p.z * scale);
        }
    }
    return cloud;
}

PointCloud MakeNoisyPipe(std::size_t surface_points, std::uint32_t seed) {
    constexpr double kRadius = 275.0, kLength = 400.0, kPi = 3.14159265358979323846;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::normal_distribution<double> noise(0.0, 0.2);
    PointCloud cloud;
    cloud.points.reserve(surface_points + 400);
    for (std::size_t i = 0; i < surface_points; ++i) {
        const double x = kLength * unit(rng), theta = 2.0 * kPi * unit(rng);
        const double r = kRadius + noise(rng);
        cloud.points.emplace_back(x, r * std::cos(theta), r * std::sin(theta));
    }
    // Scanner artefacts: small clusters floating off the wall, near the pipe ends and inside.
    const double centres[5][3] = {{-20, 0, 320}, {410, -300, 10}, {200, 0, 150}, {5, 200, 200},
                                  {390, 100, -310}};
    const int sizes[5] = {4, 8, 15, 30, 12};
    std::normal_distribution<double> spread(0.0, 1.5);
    for (int c = 0; c < 5; ++c) {
        for (int k = 0; k < sizes[c]; ++k) {
            cloud.points.emplace_back(centres[c][0] + spread(rng), centres[c][1] + spread(rng),
                                      centres[c][2] + spread(rng));
        }
    }
    for (int k = 0; k < 200; ++k) {
        cloud.points.emplace_back(-30 + 460 * unit(rng), -320 + 640 * unit(rng),
                                  -320 + 640 * unit(rng));
    }
    return cloud;
}

std::vector<std::uint32_t> ToU32(const std::vector<int>& indices) {
    return std::vector<std::uint32_t>(indices.begin(), indices.end());
}

}  // namespace pipewall::test
