#include "pipewall/octree/octree_ray_caster.h"

#include <pcl/octree/octree_search.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/finite_check.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

using Octree = pcl::octree::OctreePointCloudSearch<pcl::PointXYZ>;

// PCL computes the cube edge as `1 << depth` in int arithmetic; 20 levels already give a cube of
// 2^20·v (over 600 m at v = 0.6 mm), far beyond any pipe.
constexpr int kMaxDepth = 20;
// Below this many rays the TBB task overhead outweighs the work.
constexpr std::size_t kParallelMinRays = 2048;
constexpr std::size_t kRayGrain = 256;

std::string Format(double value) {
    std::ostringstream out;
    out.precision(17);
    out << value;
    return out.str();
}

// Lower face of the lattice voxel containing `value`, for voxel centres at integer multiples of v.
double LatticeFloor(double value, double v) {
    double lo = (std::floor(value / v + 0.5) - 0.5) * v;
    if (lo > value) lo -= v;  // rounding when `value` sits on a face
    return lo;
}

// Applies the thickness rule of the header to the centre distances of one ray.
RadialHit ClassifyRay(std::vector<double>& ts, double v) {
    RadialHit hit;
    hit.hit_count = static_cast<std::uint32_t>(ts.size());
    if (ts.empty()) return hit;
    std::sort(ts.begin(), ts.end());
    hit.inner = static_cast<float>(ts.front());
    const double touching = std::sqrt(3.0) * v;
    bool several_clusters = false;
    for (std::size_t k = 1; k < ts.size() && !several_clusters; ++k) {
        several_clusters = ts[k] - ts[k - 1] > touching;
    }
    // With several clusters the first is the inner wall and the last the outer one; a single
    // cluster is both walls only when it is deeper than one surface can be.
    if (several_clusters || ts.back() - ts.front() > 2.0 * v) {
        hit.outer = static_cast<float>(ts.back());
    }
    return hit;
}

}  // namespace

void OctreeParams::Validate() const {
    if (!(voxel_resolution > 0.0) || !std::isfinite(voxel_resolution)) {
        throw ConfigError("octree: voxel_resolution must be > 0, got " + Format(voxel_resolution));
    }
    if (!(max_range > 0.0)) {
        throw ConfigError("octree: max_range must be > 0, got " + Format(max_range));
    }
}

struct OctreeRayCaster::Impl {
    OctreeParams params;
    // Subtracted from every x before it reaches PCL's float coordinates; a multiple of v so the
    // lattice stays at multiples of v in the pipe frame.
    double x_shift = 0.0;
    // The octree keeps a shared pointer to its input cloud.
    pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
    std::unique_ptr<Octree> octree;
};

OctreeRayCaster::OctreeRayCaster(const PointCloud& cloud, const OctreeParams& params)
    : impl_(std::make_unique<Impl>()) {
    params.Validate();
    if (cloud.empty()) throw InputError("octree: the point cloud is empty, got 0 points");
    detail::CheckFinite("octree", cloud.points, "point");
    const double v = params.voxel_resolution;
    impl_->params = params;

    const Aabb box = BoundsOf(cloud.points);
    impl_->x_shift = v * std::round(0.5 * (double(box.min.x()) + double(box.max.x())) / v);

    impl_->cloud = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    impl_->cloud->resize(cloud.size());
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    for (std::size_t k = 0; k < cloud.size(); ++k) {
        const Eigen::Vector3f& p = cloud.points[k];
        pcl::PointXYZ& q = (*impl_->cloud)[k];
        q.x = static_cast<float>(double(p.x()) - impl_->x_shift);
        q.y = p.y();
        q.z = p.z();
        const Eigen::Vector3d d(q.x, q.y, q.z);
        lo = lo.cwiseMin(d);
        hi = hi.cwiseMax(d);
    }

    // A cube of 2^depth voxels anchored on the lattice: PCL keeps a box given this way unchanged
    // (no re-centring padding), so voxel faces fall at (k + 1/2)·v.
    double voxels = 1.0;
    for (int a = 0; a < 3; ++a) {
        lo[a] = LatticeFloor(lo[a], v);
        voxels = std::max(voxels, std::floor((hi[a] - lo[a]) / v) + 1.0);
    }
    int depth = 1;
    while (std::ldexp(1.0, depth) < voxels) ++depth;
    if (depth > kMaxDepth) {
        throw InputError("octree: the cloud spans " + Format(voxels) +
                         " voxels, more than an octree of depth " + std::to_string(kMaxDepth) +
                         " holds; raise voxel_resolution, got " + Format(v));
    }
    const double edge = std::ldexp(v, depth);

    impl_->octree = std::make_unique<Octree>(v);
    impl_->octree->defineBoundingBox(lo.x(), lo.y(), lo.z(), lo.x() + edge, lo.y() + edge,
                                     lo.z() + edge);
    impl_->octree->setInputCloud(impl_->cloud);
    impl_->octree->addPointsFromInputCloud();
}

OctreeRayCaster::~OctreeRayCaster() = default;
OctreeRayCaster::OctreeRayCaster(OctreeRayCaster&&) noexcept = default;
OctreeRayCaster& OctreeRayCaster::operator=(OctreeRayCaster&&) noexcept = default;

std::vector<RadialHit> OctreeRayCaster::CastRadial(const MapGrid& grid) const {
    ValidateGrid(grid, "octree");
    const double v = impl_->params.voxel_resolution;
    const double max_range = impl_->params.max_range;
    std::vector<Eigen::Vector3d> directions(grid.n_theta);
    for (int j = 0; j < grid.n_theta; ++j) {
        directions[j] = Eigen::Vector3d(0.0, std::cos(grid.Theta(j)), std::sin(grid.Theta(j)));
    }

    std::vector<RadialHit> hits(grid.size());
    // getIntersectedVoxelCenters is const and keeps its traversal state on the stack, so
    // concurrent queries on one octree are safe; each chunk owns its scratch buffers.
    auto cast_range = [&](const tbb::blocked_range<std::size_t>& range) {
        Octree::AlignedPointTVector centres;
        std::vector<double> ts;
        for (std::size_t r = range.begin(); r != range.end(); ++r) {
            const int i = static_cast<int>(r / grid.n_theta);
            const int j = static_cast<int>(r % grid.n_theta);
            const Eigen::Vector3d origin(grid.X(i) - impl_->x_shift, 0.0, 0.0);
            const Eigen::Vector3d& dir = directions[j];
            impl_->octree->getIntersectedVoxelCenters(origin.cast<float>(), dir.cast<float>(),
                                                      centres);
            ts.clear();
            for (const pcl::PointXYZ& c : centres) {
                const double t = (Eigen::Vector3d(c.x, c.y, c.z) - origin).dot(dir);
                if (t > 0.0 && t <= max_range) ts.push_back(t);
            }
            hits[r] = ClassifyRay(ts, v);
        }
    };
    const tbb::blocked_range<std::size_t> all(0, grid.size(), kRayGrain);
    if (impl_->params.parallel && grid.size() >= kParallelMinRays) {
        tbb::parallel_for(all, cast_range);
    } else {
        cast_range(all);
    }
    return hits;
}

std::string OctreeRayCaster::name() const { return "octree"; }

const OctreeParams& OctreeRayCaster::params() const { return impl_->params; }

std::size_t OctreeRayCaster::leaf_count() const { return impl_->octree->getLeafCount(); }

std::size_t OctreeRayCaster::branch_count() const { return impl_->octree->getBranchCount(); }

int OctreeRayCaster::tree_depth() const { return static_cast<int>(impl_->octree->getTreeDepth()); }

OctreeStats ComputeOctreeStats(const OctreeRayCaster& caster, const std::vector<RadialHit>& hits) {
    OctreeStats stats;
    stats.leaf_count = caster.leaf_count();
    stats.branch_count = caster.branch_count();
    stats.max_possible_intersections = stats.leaf_count;
    stats.rays = hits.size();
    for (const RadialHit& hit : hits) {
        stats.total_intersections += hit.hit_count;
        if (hit.hit_count == 0) {
            ++stats.zero_count;
        } else if (hit.hit_count == 2) {
            ++stats.voxel2_count;
        } else {
            ++stats.other_count;
        }
    }
    return stats;
}

double OctreeCloudSpacing(double voxel_resolution) {
    if (!(voxel_resolution > 0.0) || !std::isfinite(voxel_resolution)) {
        throw ConfigError("octree: voxel_resolution must be > 0, got " + Format(voxel_resolution));
    }
    return voxel_resolution / 3.0;
}

MapGrid NyquistGridForVoxel(double x_min, double x_max, double voxel_resolution,
                            double outer_radius) {
    if (!(voxel_resolution > 0.0) || !std::isfinite(voxel_resolution)) {
        throw ConfigError("octree: voxel_resolution must be > 0, got " + Format(voxel_resolution));
    }
    if (!(outer_radius > 0.0) || !std::isfinite(outer_radius)) {
        throw ConfigError("octree: outer_radius must be > 0, got " + Format(outer_radius));
    }
    const double step = 0.5 * voxel_resolution;
    const double dtheta_deg = step / outer_radius * 180.0 / M_PI;
    return GridCovering(x_min, x_max, step, dtheta_deg);
}

}  // namespace pipewall
