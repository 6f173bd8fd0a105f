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

// PCL keeps its const leaf look-up protected; the surface estimate needs the points of the voxel
// a ray's wall was found in.
class Octree : public pcl::octree::OctreePointCloudSearch<pcl::PointXYZ> {
   public:
    using OctreePointCloudSearch::OctreePointCloudSearch;
    using OctreePointCloudSearch::findLeafAtPoint;
};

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

// One intersected voxel: its centre's distance along the ray and the centre (shifted frame).
struct RayVoxel {
    double t;
    Eigen::Vector3f centre;
};

bool Before(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
}

// Applies the thickness rule of the header to the voxels of one ray, leaving them ordered by t.
RadialHit ClassifyRay(std::vector<RayVoxel>& voxels, double v) {
    RadialHit hit;
    hit.hit_count = static_cast<std::uint32_t>(voxels.size());
    if (voxels.empty()) return hit;
    // Ties (a ray along a voxel face) broken by position, so the inner and outer voxel are
    // whatever order PCL reported them in.
    std::sort(voxels.begin(), voxels.end(), [](const RayVoxel& a, const RayVoxel& b) {
        return a.t < b.t || (a.t == b.t && Before(a.centre, b.centre));
    });
    hit.inner = static_cast<float>(voxels.front().t);
    const double touching = std::sqrt(3.0) * v;
    bool several_clusters = false;
    for (std::size_t k = 1; k < voxels.size() && !several_clusters; ++k) {
        several_clusters = voxels[k].t - voxels[k - 1].t > touching;
    }
    // With several clusters the first is the inner wall and the last the outer one; a single
    // cluster is both walls only when it is deeper than one surface can be.
    if (several_clusters || voxels.back().t - voxels.front().t > 2.0 * v) {
        hit.outer = static_cast<float>(voxels.back().t);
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
    if (hit != OctreeHit::kVoxelCentre && hit != OctreeHit::kSurface) {
        throw ConfigError("octree: hit must be voxel_centre or surface, got " +
                          std::to_string(static_cast<int>(hit)));
    }
}

struct OctreeRayCaster::Impl {
    OctreeParams params;
    // Subtracted from every x before it reaches PCL's float coordinates; a multiple of v so the
    // lattice stays at multiples of v in the pipe frame.
    double x_shift = 0.0;
    // The octree keeps a shared pointer to its input cloud.
    pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
    // One per point of `cloud` for the surface estimate of a cloud with normals, else empty.
    std::vector<Eigen::Vector3f> normals;
    std::unique_ptr<Octree> octree;

    // The header's kSurface distance along `dir` from `origin` (shifted frame) of the wall in the
    // occupied voxel centred at `centre`; `indices` is scratch.
    double SurfaceT(const Eigen::Vector3f& centre, const Eigen::Vector3d& origin,
                    const Eigen::Vector3d& dir, pcl::Indices& indices) const;
};

double OctreeRayCaster::Impl::SurfaceT(const Eigen::Vector3f& centre, const Eigen::Vector3d& origin,
                                       const Eigen::Vector3d& dir, pcl::Indices& indices) const {
    indices.clear();
    // The centre came from this octree's traversal, so its leaf exists.
    octree->findLeafAtPoint(pcl::PointXYZ(centre.x(), centre.y(), centre.z()))
        ->getPointIndices(indices);
    const auto at = [&](pcl::index_t k) {
        const pcl::PointXYZ& p = (*cloud)[k];
        return Eigen::Vector3d(p.x, p.y, p.z);
    };
    if (normals.empty()) {
        // Summed in sorted order so the mean does not depend on the order of the points.
        std::vector<double> ts;
        ts.reserve(indices.size());
        for (const pcl::index_t k : indices) ts.push_back((at(k) - origin).dot(dir));
        std::sort(ts.begin(), ts.end());
        double sum = 0.0;
        for (const double t : ts) sum += t;
        return sum / static_cast<double>(ts.size());
    }
    pcl::index_t nearest = indices.front();
    double nearest_d2 = std::numeric_limits<double>::infinity();
    for (const pcl::index_t k : indices) {
        const Eigen::Vector3d q = at(k) - origin;
        const double along = q.dot(dir);
        const double d2 = q.squaredNorm() - along * along;
        if (d2 < nearest_d2 ||
            (d2 == nearest_d2 &&
             Before((*cloud)[k].getVector3fMap(), (*cloud)[nearest].getVector3fMap()))) {
            nearest = k;
            nearest_d2 = d2;
        }
    }
    const Eigen::Vector3d q = at(nearest) - origin;
    const double projection = q.dot(dir);
    const Eigen::Vector3d n = normals[nearest].cast<double>();
    const double facing = n.dot(dir);
    // A plane near-parallel to the ray, or met far outside the voxel, says little about where
    // the ray enters the surface; the point's own depth is then the safer estimate.
    if (std::abs(facing) < 0.2) return projection;
    const double t = n.dot(q) / facing;
    const Eigen::Vector3d off = origin + t * dir - centre.cast<double>();
    const double v = params.voxel_resolution;
    return off.cwiseAbs().maxCoeff() > v ? projection : t;
}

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

    if (params.hit == OctreeHit::kSurface && cloud.has_normals()) impl_->normals = cloud.normals;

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
    // getIntersectedVoxelCenters and findLeafAtPoint are const and keep their state on the
    // stack, so concurrent queries on one octree are safe; each chunk owns its scratch buffers.
    const bool surface = impl_->params.hit == OctreeHit::kSurface;
    auto cast_range = [&](const tbb::blocked_range<std::size_t>& range) {
        Octree::AlignedPointTVector centres;
        std::vector<RayVoxel> voxels;
        pcl::Indices indices;
        for (std::size_t r = range.begin(); r != range.end(); ++r) {
            const int i = static_cast<int>(r / grid.n_theta);
            const int j = static_cast<int>(r % grid.n_theta);
            const Eigen::Vector3d origin(grid.X(i) - impl_->x_shift, 0.0, 0.0);
            const Eigen::Vector3d& dir = directions[j];
            impl_->octree->getIntersectedVoxelCenters(origin.cast<float>(), dir.cast<float>(),
                                                      centres);
            voxels.clear();
            for (const pcl::PointXYZ& c : centres) {
                const double t = (Eigen::Vector3d(c.x, c.y, c.z) - origin).dot(dir);
                if (t > 0.0 && t <= max_range) voxels.push_back({t, c.getVector3fMap()});
            }
            RadialHit hit = ClassifyRay(voxels, v);
            if (surface && hit.hit_count > 0) {
                hit.inner = static_cast<float>(
                    impl_->SurfaceT(voxels.front().centre, origin, dir, indices));
                if (std::isfinite(hit.outer)) {
                    hit.outer = static_cast<float>(
                        impl_->SurfaceT(voxels.back().centre, origin, dir, indices));
                }
            }
            hits[r] = hit;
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
