#include "pipewall/recon/surface_reconstruction.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nanoflann.hpp>
#include <random>
#include <string>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/recon/mesh_cleanup.h"

namespace pipewall {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Exact nearest neighbours by nanoflann, independent of the library's own search structures.
class Nearest {
   public:
    explicit Nearest(const std::vector<Eigen::Vector3f>& pts)
        : adaptor_{pts}, tree_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}

    double Distance(const Eigen::Vector3f& q) const {
        std::uint32_t index = 0;
        float sq = 0.0f;
        tree_.knnSearch(q.data(), 1, &index, &sq);
        return std::sqrt(static_cast<double>(sq));
    }

   private:
    struct Adaptor {
        const std::vector<Eigen::Vector3f>& pts;
        std::size_t kdtree_get_point_count() const { return pts.size(); }
        float kdtree_get_pt(std::uint32_t i, std::size_t d) const { return pts[i][d]; }
        template <class Box>
        bool kdtree_get_bbox(Box&) const {
            return false;
        }
    };
    using Tree = nanoflann::KDTreeSingleIndexAdaptor<
        nanoflann::L2_Simple_Adaptor<float, Adaptor, float, std::uint32_t>, Adaptor, 3,
        std::uint32_t>;
    Adaptor adaptor_;
    Tree tree_;
};

double Percentile(std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * (v.size() - 1))];
}

// How well a reconstruction fits its input, distances in units of the mean spacing s.
struct Fit {
    double mean_vertex_distance = 0.0;  // vertex to nearest input point
    double p99_vertex_distance = 0.0;
    double covered = 0.0;            // input points with a vertex within 2 s
    double facing_viewpoint = 0.0;   // triangles whose normal faces the viewpoint
    double largest_component = 0.0;  // faces of the largest component / all faces
    bool finite = true;
};

Fit Measure(const PointCloud& cloud, const SurfaceReconstruction& r,
            const Eigen::Vector3f& viewpoint) {
    Fit fit;
    const double s = r.mean_spacing;
    const TriangleMesh& m = r.mesh;
    for (const auto& v : m.vertices) fit.finite = fit.finite && v.allFinite();

    const Nearest data(cloud.points);
    std::vector<double> d(m.vertices.size());
    for (std::size_t i = 0; i < d.size(); ++i) d[i] = data.Distance(m.vertices[i]) / s;
    double sum = 0.0;
    for (double x : d) sum += x;
    fit.mean_vertex_distance = sum / d.size();
    fit.p99_vertex_distance = Percentile(d, 0.99);

    const Nearest vertices(m.vertices);
    std::size_t covered = 0;
    for (const auto& p : cloud.points) covered += vertices.Distance(p) <= 2.0 * s;
    fit.covered = static_cast<double>(covered) / cloud.size();

    std::size_t facing = 0;
    for (const auto& t : m.triangles) {
        const Eigen::Vector3f a = m.vertices[t[0]], b = m.vertices[t[1]], c = m.vertices[t[2]];
        const Eigen::Vector3f n = (b - a).cross(c - a);
        facing += n.dot(viewpoint - (a + b + c) / 3.0f) > 0.0f;
    }
    fit.facing_viewpoint = static_cast<double>(facing) / m.triangles.size();
    fit.largest_component =
        static_cast<double>(r.cleanup.largest_component_faces) / m.triangles.size();
    return fit;
}

// Runs the generic path on a real cloud, prints the figures and checks the "sane surface" rules.
void ExpectSaneSurface(const std::string& name, const PointCloud& cloud,
                       const Eigen::Vector3f& viewpoint, double min_largest_component) {
    SurfaceReconstructionParams params;
    params.viewpoint = viewpoint;
    const auto start = std::chrono::steady_clock::now();
    const SurfaceReconstruction r = ReconstructSurface(cloud, params);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ASSERT_FALSE(r.mesh.empty()) << name;
    const Fit fit = Measure(cloud, r, viewpoint);
    const MeshTopology topology = AnalyzeTopology(r.mesh);
    std::printf(
        "%s: %zu points, spacing %.3g, %zu flipped, %zu unsure; %zu vertices, %zu triangles, "
        "%zu components (%zu removed, %zu faces), largest %.3f; vertex->data mean %.3f s, "
        "p99 %.3f s; covered %.4f; facing %.4f; boundary edges %zu, non-manifold %zu; %.2f s\n",
        name.c_str(), cloud.size(), r.mean_spacing, r.normals.flipped, r.normals.unsure,
        r.mesh.vertices.size(), r.mesh.triangles.size(), topology.components,
        r.cleanup.removed_components.size(), r.cleanup.removed_component_faces,
        fit.largest_component, fit.mean_vertex_distance, fit.p99_vertex_distance, fit.covered,
        fit.facing_viewpoint, topology.boundary_edges, topology.non_manifold_edges, seconds);

    EXPECT_TRUE(fit.finite) << name;
    EXPECT_GE(r.mesh.triangles.size(), cloud.size() / 2) << name;
    EXPECT_EQ(topology.misoriented_edges, 0u) << name;
    EXPECT_LT(fit.mean_vertex_distance, 1.0) << name;
    EXPECT_LT(fit.p99_vertex_distance, 3.0) << name;
    EXPECT_GE(fit.covered, 0.90) << name;
    EXPECT_GE(fit.facing_viewpoint, 0.80) << name;
    EXPECT_GE(fit.largest_component, min_largest_component) << name;
}

std::string RealPath(const std::string& relative) {
    return std::string(PIPEWALL_REAL_DATA_DIR) + "/" + relative;
}

PointCloud CropBox(const PointCloud& cloud, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
    PointCloud out;
    for (const auto& p : cloud.points)
        if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all())
            out.points.push_back(p);
    return out;
}

// The Cyberware 3030MS frames are not centred on the scanner: the bunny sits around the origin
// and was seen from +z (the points cluster on the +z side of their box), so the viewpoint is put
// 1 m out along +z, well beyond the 0.2 m object.
const Eigen::Vector3f kCyberwareViewpoint(0.0f, 0.0f, 1.0f);

TEST(ReconstructSurface, StanfordBunnyFrontRangeScan) {
    ExpectSaneSurface("bun000", ReadPointCloud(RealPath("stanford-bunny-range/bun000.ply")),
                      kCyberwareViewpoint, 0.9);
}

TEST(ReconstructSurface, StanfordBunny45DegreeRangeScan) {
    ExpectSaneSurface("bun045", ReadPointCloud(RealPath("stanford-bunny-range/bun045.ply")),
                      kCyberwareViewpoint, 0.9);
}

TEST(ReconstructSurface, GpdTableMugDepthCloud) {
    // Cropped to the table top already: the table is the bulk of the surface.
    ExpectSaneSurface("table_mug", ReadPointCloud(RealPath("gpd-table-mug/table_mug.pcd")),
                      Eigen::Vector3f::Zero(), 0.9);
}

TEST(ReconstructSurface, PclMugStereoFrame) {
    // The depth cut of PCL's cylinder-segmentation tutorial (z <= 1.5 m): table and mug. Beyond it
    // the wall is three times sparser, which a single mean spacing cannot measure. Table, mug and
    // the clutter are separate pieces, so no component share is asserted.
    const PointCloud frame =
        ReadPointCloud(RealPath("pcl-mug-stereo/table_scene_mug_stereo_textured.pcd"));
    const float inf = std::numeric_limits<float>::infinity();
    ExpectSaneSurface(
        "mug_stereo z<=1.5",
        CropBox(frame, Eigen::Vector3f(-inf, -inf, 0.0f), Eigen::Vector3f(inf, inf, 1.5f)),
        Eigen::Vector3f::Zero(), 0.0);
}

// Fibonacci-lattice samples of a sphere (near-uniform spacing), jittered along the surface by a
// seeded tangent offset so that no two rows line up with the marching-cubes grid.
PointCloud SampledSphere(const Eigen::Vector3f& centre, double radius, int n) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> jitter(-0.2, 0.2);
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    PointCloud cloud;
    for (int i = 0; i < n; ++i) {
        const double z = 1.0 - (i + 0.5 + jitter(rng)) * 2.0 / n;
        const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
        const double phi = golden * i + jitter(rng) * 0.1;
        const Eigen::Vector3d u(r * std::cos(phi), r * std::sin(phi), z);
        cloud.points.push_back(centre + (radius * u.normalized()).cast<float>());
    }
    return cloud;
}

TEST(ReconstructSurface, SampledSphereIsClosedAndOnTheSphere) {
    // Metres, off the origin; seen from its centre, so every normal and triangle faces inward.
    const Eigen::Vector3f centre(0.3f, -0.2f, 0.8f);
    const double radius = 0.05;
    const PointCloud cloud = SampledSphere(centre, radius, 20000);
    SurfaceReconstructionParams params;
    params.viewpoint = centre;
    const SurfaceReconstruction r = ReconstructSurface(cloud, params);
    const double s = r.mean_spacing;
    double worst = 0.0;
    for (const auto& v : r.mesh.vertices)
        worst = std::max(worst, std::abs((v - centre).cast<double>().norm() - radius));
    std::size_t inward = 0;
    for (const auto& t : r.mesh.triangles) {
        const Eigen::Vector3f a = r.mesh.vertices[t[0]], b = r.mesh.vertices[t[1]],
                              c = r.mesh.vertices[t[2]];
        inward += (b - a).cross(c - a).dot(centre - a) > 0.0f;
    }
    const MeshTopology topology = AnalyzeTopology(r.mesh);
    std::printf(
        "sphere: spacing %.4g, %zu vertices, %zu triangles, worst radial error %.4f s, "
        "%zu trimmed\n",
        s, r.mesh.vertices.size(), r.mesh.triangles.size(), worst / s, r.trimmed_triangles);
    // Nearest-neighbour distance against the step of a square grid of the same density.
    const double step = std::sqrt(4.0 * kPi / 20000) * radius;
    EXPECT_GT(s, 0.5 * step);
    EXPECT_LT(s, step);
    EXPECT_EQ(r.normals.points, cloud.size());
    EXPECT_LT(worst, 0.05 * s);
    EXPECT_TRUE(topology.watertight());
    EXPECT_EQ(topology.components, 1u);
    EXPECT_EQ(inward, r.mesh.triangles.size());
    EXPECT_EQ(r.trimmed_triangles, 0u);
}

TEST(ReconstructSurface, UnitAgnosticAndThreadIndependent) {
    // The same sphere in metres and in millimetres: the spacing-relative cell, trim and component
    // area make the meshes the same up to the scale (float rounding aside).
    const PointCloud metres = SampledSphere(Eigen::Vector3f(0.01f, 0.02f, -0.03f), 0.05, 6000);
    PointCloud millimetres = metres;
    for (auto& p : millimetres.points) p *= 1000.0f;
    const SurfaceReconstruction m = ReconstructSurface(metres);
    const SurfaceReconstruction mm = ReconstructSurface(millimetres);
    EXPECT_NEAR(mm.mean_spacing, 1000.0 * m.mean_spacing, 1e-3 * mm.mean_spacing);
    EXPECT_NEAR(static_cast<double>(mm.mesh.triangles.size()), m.mesh.triangles.size(),
                0.01 * m.mesh.triangles.size());
    EXPECT_EQ(m.cleanup.components_after, 1u);
    EXPECT_EQ(mm.cleanup.components_after, 1u);

    const tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    const SurfaceReconstruction serial = ReconstructSurface(metres);
    ASSERT_EQ(serial.mesh.vertices.size(), m.mesh.vertices.size());
    ASSERT_EQ(serial.mesh.triangles.size(), m.mesh.triangles.size());
    for (std::size_t i = 0; i < m.mesh.vertices.size(); ++i)
        ASSERT_EQ(serial.mesh.vertices[i], m.mesh.vertices[i]) << i;
    for (std::size_t i = 0; i < m.mesh.triangles.size(); ++i)
        ASSERT_EQ(serial.mesh.triangles[i], m.mesh.triangles[i]) << i;
}

TEST(ReconstructSurface, RejectsBadInput) {
    SurfaceReconstructionParams params;
    params.cell_size_spacing = 0.0;
    EXPECT_THROW(ReconstructSurface(SampledSphere(Eigen::Vector3f::Zero(), 1.0, 100), params),
                 ConfigError);
    params = {};
    params.trim_distance_spacing = -1.0;
    EXPECT_THROW(ReconstructSurface(SampledSphere(Eigen::Vector3f::Zero(), 1.0, 100), params),
                 ConfigError);
    PointCloud two;
    two.points = {Eigen::Vector3f::Zero(), Eigen::Vector3f::UnitX()};
    EXPECT_THROW(ReconstructSurface(two), InputError);
    PointCloud nan = SampledSphere(Eigen::Vector3f::Zero(), 1.0, 100);
    nan.points[5].y() = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(ReconstructSurface(nan), InputError);
}

}  // namespace
}  // namespace pipewall
