#include "pipewall/octree/octree_ray_caster.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

using VoxelKey = std::array<long, 3>;

// Voxel index of a point on the documented lattice (voxel centres at integer multiples of v).
VoxelKey KeyOf(const Eigen::Vector3f& p, double v) {
    return {std::lround(std::floor(p.x() / v + 0.5)), std::lround(std::floor(p.y() / v + 0.5)),
            std::lround(std::floor(p.z() / v + 0.5))};
}

// A cloud with `per_voxel` points inside each listed voxel, kept 5 % of v away from the voxel
// faces so that which voxel a point falls in never depends on rounding.
PointCloud CloudInVoxels(const std::vector<VoxelKey>& keys, double v, int per_voxel,
                         std::mt19937& rng) {
    std::uniform_real_distribution<double> offset(-0.45, 0.45);
    PointCloud cloud;
    for (const VoxelKey& k : keys) {
        for (int n = 0; n < per_voxel; ++n) {
            cloud.points.emplace_back(static_cast<float>((k[0] + offset(rng)) * v),
                                      static_cast<float>((k[1] + offset(rng)) * v),
                                      static_cast<float>((k[2] + offset(rng)) * v));
        }
    }
    return cloud;
}

PointCloud CloudInVoxels(const std::vector<VoxelKey>& keys, double v) {
    std::mt19937 rng(7);
    return CloudInVoxels(keys, v, 3, rng);
}

// One row at x = 0 with the four axis directions θ = 0, 90°, 180°, 270°.
MapGrid AxisGrid() {
    MapGrid grid;
    grid.x_start = 0.0;
    grid.dx = 1.0;
    grid.n_x = 1;
    grid.n_theta = 4;
    return grid;
}

// Uniform random points on the cylinder r = radius, x in [0, length], `density` points per mm².
void SampleCylinder(double radius, double length, double density, std::mt19937& rng,
                    PointCloud& cloud) {
    const auto count = static_cast<std::size_t>(2.0 * M_PI * radius * length * density);
    std::uniform_real_distribution<double> x(0.0, length);
    std::uniform_real_distribution<double> theta(0.0, 2.0 * M_PI);
    for (std::size_t n = 0; n < count; ++n) {
        const double t = theta(rng);
        cloud.points.emplace_back(static_cast<float>(x(rng)),
                                  static_cast<float>(radius * std::cos(t)),
                                  static_cast<float>(radius * std::sin(t)));
    }
}

PointCloud CylinderShell() {
    std::mt19937 rng(42);
    PointCloud cloud;
    SampleCylinder(263.0, 6.0, 25.0, rng, cloud);
    SampleCylinder(275.0, 6.0, 25.0, rng, cloud);
    return cloud;
}

// Rows well inside the sampled length so no ray sees the open ends.
MapGrid CylinderGrid() {
    MapGrid grid;
    grid.x_start = 2.1;
    grid.dx = 0.45;
    grid.n_x = 5;
    grid.n_theta = 720;
    return grid;
}

TEST(OctreeRayCaster, CountsAndDistancesOnHandBuiltVoxels) {
    const double v = 0.75;
    // +y: two separate voxels (Voxel[2]); +z: three touching voxels; -y: one voxel behind the
    // +y ray's origin; (0, 3, -15) lies on no ray.
    const PointCloud cloud = CloudInVoxels(
        {{0, 10, 0}, {0, 14, 0}, {0, 0, 20}, {0, 0, 21}, {0, 0, 22}, {0, -12, 0}, {0, 3, -15}}, v);
    const OctreeRayCaster caster(cloud, {v});
    EXPECT_EQ(caster.name(), "octree");
    EXPECT_EQ(caster.leaf_count(), 7u);

    MapGrid grid = AxisGrid();
    grid.n_x = 2;
    grid.dx = 5.0;  // row 1 at x = 5 lies in no occupied voxel slab
    const std::vector<RadialHit> hits = caster.CastRadial(grid);
    ASSERT_EQ(hits.size(), 8u);

    // Distances are the centres' positions along the ray, exactly k·v.
    EXPECT_EQ(hits[0].hit_count, 2u);
    EXPECT_NEAR(hits[0].inner, 10 * v, 1e-4);
    EXPECT_NEAR(hits[0].outer, 14 * v, 1e-4);
    // Touching voxels spanning 2v are one wall: no outer wall, no thickness.
    EXPECT_EQ(hits[1].hit_count, 3u);
    EXPECT_NEAR(hits[1].inner, 20 * v, 1e-4);
    EXPECT_EQ(hits[1].outer, kInf);
    // The voxel at y = -12 is seen by the -y ray only, never behind the +y ray's origin.
    EXPECT_EQ(hits[2].hit_count, 1u);
    EXPECT_NEAR(hits[2].inner, 12 * v, 1e-4);
    EXPECT_EQ(hits[2].outer, kInf);
    EXPECT_EQ(hits[3].hit_count, 0u);
    EXPECT_EQ(hits[3].inner, kInf);
    EXPECT_EQ(hits[3].outer, kInf);
    for (int j = 0; j < 4; ++j) EXPECT_EQ(hits[grid.Index(1, j)].hit_count, 0u) << j;

    const OctreeStats stats = ComputeOctreeStats(caster, hits);
    EXPECT_EQ(stats.leaf_count, 7u);
    EXPECT_EQ(stats.max_possible_intersections, 7u);
    EXPECT_EQ(stats.rays, 8u);
    EXPECT_EQ(stats.voxel2_count, 1u);
    EXPECT_EQ(stats.zero_count, 5u);
    EXPECT_EQ(stats.other_count, 2u);
    EXPECT_EQ(stats.total_intersections, 6u);
}

TEST(OctreeRayCaster, ClusterRuleSeparatesWallsByGapsWiderThanTheVoxelDiagonal) {
    const double v = 1.0;
    // θ = 0: inner wall, debris sheet, outer wall of two touching voxels.
    // θ = 90°: a gap of exactly 2v (> √3·v): two walls although the span is only 2v.
    // θ = 180°: two touching voxels: one wall.
    // θ = 270°: four touching voxels spanning 3v > 2v: a thin wall.
    const PointCloud cloud = CloudInVoxels({{0, 10, 0},
                                            {0, 14, 0},
                                            {0, 18, 0},
                                            {0, 19, 0},
                                            {0, 0, 30},
                                            {0, 0, 32},
                                            {0, -7, 0},
                                            {0, -8, 0},
                                            {0, 0, -40},
                                            {0, 0, -41},
                                            {0, 0, -42},
                                            {0, 0, -43}},
                                           v);
    const std::vector<RadialHit> hits = OctreeRayCaster(cloud, {v}).CastRadial(AxisGrid());
    ASSERT_EQ(hits.size(), 4u);
    EXPECT_EQ(hits[0].hit_count, 4u);
    EXPECT_NEAR(hits[0].inner, 10.0, 1e-4);
    EXPECT_NEAR(hits[0].outer, 19.0, 1e-4);
    EXPECT_EQ(hits[1].hit_count, 2u);
    EXPECT_NEAR(hits[1].inner, 30.0, 1e-4);
    EXPECT_NEAR(hits[1].outer, 32.0, 1e-4);
    EXPECT_EQ(hits[2].hit_count, 2u);
    EXPECT_NEAR(hits[2].inner, 7.0, 1e-4);
    EXPECT_EQ(hits[2].outer, kInf);
    EXPECT_EQ(hits[3].hit_count, 4u);
    EXPECT_NEAR(hits[3].inner, 40.0, 1e-4);
    EXPECT_NEAR(hits[3].outer, 43.0, 1e-4);
}

TEST(OctreeRayCaster, MaxRangeDropsVoxelsBeyondIt) {
    const double v = 1.0;
    const PointCloud cloud = CloudInVoxels({{0, 10, 0}, {0, 14, 0}}, v);
    OctreeParams params;
    params.voxel_resolution = v;
    params.max_range = 12.0;
    const std::vector<RadialHit> hits = OctreeRayCaster(cloud, params).CastRadial(AxisGrid());
    EXPECT_EQ(hits[0].hit_count, 1u);
    EXPECT_NEAR(hits[0].inner, 10.0, 1e-4);
    EXPECT_EQ(hits[0].outer, kInf);
}

TEST(OctreeRayCaster, ResultDoesNotDependOnWhereThePipeSits) {
    // Far from the origin along x the internal shift keeps the voxel centres exact.
    const double v = 0.5;
    const PointCloud cloud = CloudInVoxels({{40000, 30, 0}, {40000, 50, 0}}, v);
    MapGrid grid = AxisGrid();
    grid.x_start = 40000 * v;
    const std::vector<RadialHit> hits = OctreeRayCaster(cloud, {v}).CastRadial(grid);
    EXPECT_EQ(hits[0].hit_count, 2u);
    EXPECT_NEAR(hits[0].inner, 30 * v, 1e-4);
    EXPECT_NEAR(hits[0].outer, 50 * v, 1e-4);
}

// The octree's size against a direct recount: distinct voxels for the leaves and, with the cube
// anchored at the lowest voxel and 2^depth voxels wide, distinct key prefixes for the branches.
TEST(OctreeRayCaster, LeafAndBranchCountsMatchDirectRecount) {
    std::mt19937 rng(3);
    const double v = 0.7;
    std::uniform_int_distribution<long> coord(-40, 40);
    std::vector<VoxelKey> keys;
    for (int n = 0; n < 3000; ++n) keys.push_back({coord(rng) + 100, coord(rng), coord(rng) / 2});
    const PointCloud cloud = CloudInVoxels(keys, v, 2, rng);
    const OctreeRayCaster caster(cloud, {v});

    std::set<VoxelKey> voxels;
    for (const auto& p : cloud.points) voxels.insert(KeyOf(p, v));
    EXPECT_EQ(caster.leaf_count(), voxels.size());

    VoxelKey lowest = *voxels.begin();
    for (const VoxelKey& k : voxels) {
        for (int a = 0; a < 3; ++a) lowest[a] = std::min(lowest[a], k[a]);
    }
    const int depth = caster.tree_depth();
    std::size_t branches = 0;
    for (int level = 0; level < depth; ++level) {
        std::set<VoxelKey> prefixes;
        for (const VoxelKey& k : voxels) {
            prefixes.insert({(k[0] - lowest[0]) >> (depth - level),
                             (k[1] - lowest[1]) >> (depth - level),
                             (k[2] - lowest[2]) >> (depth - level)});
        }
        branches += prefixes.size();
    }
    EXPECT_EQ(caster.branch_count(), branches);
    // Smallest power of two holding the 81 voxels of the widest axis.
    EXPECT_EQ(depth, 7);
}

// PCL's traversal against a brute-force slab test of the ray with every occupied voxel.
TEST(OctreeRayCaster, IntersectedVoxelsMatchBruteForce) {
    std::mt19937 rng(11);
    const double v = 1.3;
    std::uniform_real_distribution<double> radius(4.0, 30.0);
    std::uniform_real_distribution<double> angle(0.0, 2.0 * M_PI);
    std::uniform_int_distribution<long> slab(0, 8);
    std::vector<VoxelKey> keys;
    for (int n = 0; n < 1500; ++n) {
        const double r = radius(rng) / v, a = angle(rng);
        keys.push_back({slab(rng), std::lround(r * std::cos(a)), std::lround(r * std::sin(a))});
    }
    const PointCloud cloud = CloudInVoxels(keys, v, 1, rng);
    std::set<VoxelKey> voxels;
    for (const auto& p : cloud.points) voxels.insert(KeyOf(p, v));

    MapGrid grid;
    grid.x_start = 0.37;
    grid.dx = 1.21;
    grid.n_x = 8;
    grid.n_theta = 97;
    const std::vector<RadialHit> hits = OctreeRayCaster(cloud, {v}).CastRadial(grid);

    std::size_t seen = 0;
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const double x = grid.X(i), dy = std::cos(grid.Theta(j)), dz = std::sin(grid.Theta(j));
            std::vector<double> ts;
            for (const VoxelKey& k : voxels) {
                if (std::abs(x - k[0] * v) >= 0.5 * v) continue;
                double t_in = 0.0, t_out = std::numeric_limits<double>::infinity();
                for (const auto& [c, d] : {std::pair{k[1] * v, dy}, std::pair{k[2] * v, dz}}) {
                    if (std::abs(d) < 1e-12) {
                        if (std::abs(c) >= 0.5 * v) t_out = -1.0;
                        continue;
                    }
                    const double t0 = (c - 0.5 * v) / d, t1 = (c + 0.5 * v) / d;
                    t_in = std::max(t_in, std::min(t0, t1));
                    t_out = std::min(t_out, std::max(t0, t1));
                }
                const double t_centre = k[1] * v * dy + k[2] * v * dz;
                if (t_in < t_out && t_centre > 0.0) ts.push_back(t_centre);
            }
            const RadialHit& hit = hits[grid.Index(i, j)];
            ASSERT_EQ(hit.hit_count, ts.size()) << "row " << i << " column " << j;
            if (ts.empty()) continue;
            ++seen;
            EXPECT_NEAR(hit.inner, *std::min_element(ts.begin(), ts.end()), 1e-3);
            if (std::isfinite(hit.outer)) {
                EXPECT_NEAR(hit.outer, *std::max_element(ts.begin(), ts.end()), 1e-3);
            }
        }
    }
    EXPECT_GT(seen, grid.size() / 2);
}

TEST(OctreeRayCaster, ParallelAndSequentialCastsAgree) {
    const PointCloud cloud = CylinderShell();
    OctreeParams params;
    params.voxel_resolution = 1.0;
    const std::vector<RadialHit> parallel =
        OctreeRayCaster(cloud, params).CastRadial(CylinderGrid());
    params.parallel = false;
    const std::vector<RadialHit> sequential =
        OctreeRayCaster(cloud, params).CastRadial(CylinderGrid());
    ASSERT_EQ(parallel.size(), sequential.size());
    for (std::size_t r = 0; r < parallel.size(); ++r) {
        ASSERT_EQ(parallel[r].hit_count, sequential[r].hit_count) << r;
        ASSERT_EQ(parallel[r].inner, sequential[r].inner) << r;
        ASSERT_EQ(parallel[r].outer, sequential[r].outer) << r;
    }
}

// Paper §5: octree thickness is quantised to voxel centres, so its error shrinks with v.
TEST(OctreeRayCaster, CylinderShellThicknessErrorShrinksWithVoxelSize) {
    const PointCloud cloud = CylinderShell();
    const MapGrid grid = CylinderGrid();
    double mean_abs_error[2] = {0.0, 0.0};
    const double resolutions[2] = {2.0, 0.5};
    for (int n = 0; n < 2; ++n) {
        const double v = resolutions[n];
        const OctreeRayCaster caster(cloud, {v});
        const std::vector<RadialHit> hits = caster.CastRadial(grid);
        std::size_t measured = 0;
        for (const RadialHit& hit : hits) {
            if (!std::isfinite(hit.outer)) continue;
            ++measured;
            // Centres lie within √3·v/2 of the surface they stand for, on either wall.
            EXPECT_NEAR(hit.inner, 263.0, std::sqrt(3.0) * v);
            EXPECT_NEAR(hit.outer, 275.0, std::sqrt(3.0) * v);
            mean_abs_error[n] += std::abs(hit.outer - hit.inner - 12.0);
        }
        // A ray crossing a wall next to a voxel edge may pass only voxels that the surface barely
        // clips and that hold no sample: the paper's zero-intersection effect, rare when dense.
        EXPECT_GE(measured, hits.size() * 99 / 100) << "v = " << v;
        mean_abs_error[n] /= static_cast<double>(measured);
        EXPECT_LT(mean_abs_error[n], v) << "v = " << v;
        RecordProperty("mean_abs_error_v" + std::to_string(n), std::to_string(mean_abs_error[n]));
        const OctreeStats stats = ComputeOctreeStats(caster, hits);
        EXPECT_EQ(stats.zero_count, 0u);
        EXPECT_GT(stats.voxel2_count, 0u);
    }
    EXPECT_LT(mean_abs_error[1], 0.5 * mean_abs_error[0]);
}

// Two coaxial cylinders (r = 50 and 56 mm, 40 mm long), 4 uniform points per mm² each, with
// their exact unit normals (outward; the rule does not read the sign).
PointCloud CylinderPairWithNormals() {
    std::mt19937 rng(5);
    PointCloud cloud;
    SampleCylinder(50.0, 40.0, 4.0, rng, cloud);
    SampleCylinder(56.0, 40.0, 4.0, rng, cloud);
    for (const Eigen::Vector3f& p : cloud.points) {
        cloud.normals.push_back(Eigen::Vector3f(0.0f, p.y(), p.z()).normalized());
    }
    return cloud;
}

// Rows in the middle of the sampled length, 1° apart: 3 x 360 rays off the voxel lattice.
MapGrid PairGrid() {
    MapGrid grid;
    grid.x_start = 18.3;
    grid.dx = 1.7;
    grid.n_x = 3;
    grid.n_theta = 360;
    return grid;
}

struct WallErrors {
    std::size_t measured = 0;
    double max_inner = 0.0, max_outer = 0.0, max_thickness = 0.0, mean_thickness = 0.0;
};

WallErrors ErrorsOnPair(const std::vector<RadialHit>& hits) {
    WallErrors e;
    for (const RadialHit& hit : hits) {
        if (!std::isfinite(hit.outer)) continue;
        ++e.measured;
        e.max_inner = std::max(e.max_inner, std::abs(hit.inner - 50.0));
        e.max_outer = std::max(e.max_outer, std::abs(hit.outer - 56.0));
        const double thickness_error = std::abs(hit.outer - hit.inner - 6.0);
        e.max_thickness = std::max(e.max_thickness, thickness_error);
        e.mean_thickness += thickness_error;
    }
    if (e.measured > 0) e.mean_thickness /= static_cast<double>(e.measured);
    return e;
}

// The surface rule places each wall on the analytic cylinder to well under a voxel, with or
// without normals, where the voxel centres are off by the lattice quantisation.
TEST(OctreeRayCaster, SurfaceHitRemovesTheVoxelQuantisationOnACylinderPair) {
    const PointCloud with_normals = CylinderPairWithNormals();
    PointCloud without_normals = with_normals;
    without_normals.normals.clear();
    const MapGrid grid = PairGrid();
    for (const double v : {2.0, 1.2}) {
        OctreeParams params;
        params.voxel_resolution = v;
        const std::vector<RadialHit> centre =
            OctreeRayCaster(with_normals, params).CastRadial(grid);
        params.hit = OctreeHit::kSurface;
        const std::vector<RadialHit> plane = OctreeRayCaster(with_normals, params).CastRadial(grid);
        const std::vector<RadialHit> mean =
            OctreeRayCaster(without_normals, params).CastRadial(grid);
        // Same voxels, same classes: only the two distances move.
        for (std::size_t r = 0; r < grid.size(); ++r) {
            ASSERT_EQ(plane[r].hit_count, centre[r].hit_count) << r;
            ASSERT_EQ(std::isfinite(plane[r].outer), std::isfinite(centre[r].outer)) << r;
            ASSERT_EQ(mean[r].hit_count, centre[r].hit_count) << r;
        }
        const WallErrors c = ErrorsOnPair(centre), p = ErrorsOnPair(plane), m = ErrorsOnPair(mean);
        ASSERT_GE(c.measured, grid.size() * 99 / 100) << v;
        EXPECT_EQ(p.measured, c.measured);
        RecordProperty("v" + std::to_string(v) + "_centre_mean",
                       std::to_string(c.mean_thickness));
        RecordProperty("v" + std::to_string(v) + "_plane_max", std::to_string(p.max_thickness));
        RecordProperty("v" + std::to_string(v) + "_mean_max", std::to_string(m.max_thickness));
        // Voxel centres: the quantisation, a good fraction of v on average.
        EXPECT_GT(c.mean_thickness, 0.3 * v) << v;
        // The worst ray clips the corner of a voxel whose samples lie up to about v from it; the
        // cylinder's sag there, s²/2r, is of the order of v²/100. Measured: tangent plane max
        // 0.026 / 0.0115 mm, mean 0.0018 / 0.0014 mm (v = 2 / 1.2); mean depth max 0.027 /
        // 0.0127 mm, mean 0.0054 / 0.0025 mm; voxel centres mean 0.72 / 0.43 mm.
        EXPECT_LT(p.max_inner, 0.01 * v * v) << v;
        EXPECT_LT(p.max_outer, 0.01 * v * v) << v;
        EXPECT_LT(p.max_thickness, 0.01 * v * v) << v;
        EXPECT_LT(p.mean_thickness, 0.0025) << v;
        EXPECT_LT(m.max_thickness, 0.01 * v * v) << v;
        EXPECT_LT(m.mean_thickness, 0.004 * v) << v;
    }
}

// The tangent-plane rule on hand-placed samples: the nearest sample's plane, its projection when
// the plane is near-parallel to the ray or is met more than v/2 outside the voxel.
TEST(OctreeRayCaster, SurfaceHitFollowsTheNearestSamplesTangentPlane) {
    const double v = 1.0;
    PointCloud cloud;
    const auto add = [&](Eigen::Vector3f p, Eigen::Vector3f n) {
        cloud.points.push_back(p);
        cloud.normals.push_back(n.normalized());
    };
    // θ = 0 (+y), voxel y = 10: nearest sample (0.1, 10.2, 0.3), plane tilted along z:
    // t = 10.2 + 0.3·0.6/0.8 = 10.425, inside the voxel. A farther sample with another normal.
    add({0.1f, 10.2f, 0.3f}, {0.0f, 0.8f, 0.6f});
    add({0.4f, 9.7f, -0.4f}, {0.0f, 1.0f, 0.0f});
    // Its outer voxel y = 14: normal at 84° to the ray (|n·d| = 0.1 < 0.2): the projection 14.3.
    add({0.0f, 14.3f, 0.2f}, {0.0f, 0.1f, 0.995f});
    // θ = 90° (+z), voxel z = 20: plane met at z = 20.2 + 0.4·0.954/0.3 = 21.47, 1.47 from the
    // centre (more than v/2 out of the voxel): the projection 20.2.
    add({0.0f, 0.4f, 20.2f}, {0.0f, 0.954f, 0.3f});
    // Its outer voxel z = 24: the plane is met at z = 24.3 + 0.3·0.8/0.6 = 24.7, inside: kept.
    add({0.0f, 0.3f, 24.3f}, {0.0f, 0.8f, 0.6f});
    OctreeParams params;
    params.voxel_resolution = v;
    params.hit = OctreeHit::kSurface;
    const std::vector<RadialHit> hits = OctreeRayCaster(cloud, params).CastRadial(AxisGrid());
    EXPECT_EQ(hits[0].hit_count, 2u);
    EXPECT_NEAR(hits[0].inner, 10.425, 1e-5);
    EXPECT_NEAR(hits[0].outer, 14.3, 1e-5);
    EXPECT_EQ(hits[1].hit_count, 2u);
    EXPECT_NEAR(hits[1].inner, 20.2, 1e-5);
    EXPECT_NEAR(hits[1].outer, 24.3 + 0.3 * 0.8 / 0.6, 1e-5);
    // Without normals: each voxel's mean depth.
    cloud.normals.clear();
    const std::vector<RadialHit> mean = OctreeRayCaster(cloud, params).CastRadial(AxisGrid());
    EXPECT_NEAR(mean[0].inner, (10.2 + 9.7) / 2.0, 1e-5);
    EXPECT_NEAR(mean[1].outer, 24.3, 1e-5);
}

TEST(OctreeRayCaster, SurfaceHitDoesNotDependOnPointOrder) {
    PointCloud cloud = CylinderPairWithNormals();
    OctreeParams params;
    params.voxel_resolution = 1.2;
    params.hit = OctreeHit::kSurface;
    const MapGrid grid = PairGrid();
    for (const bool normals : {true, false}) {
        if (!normals) cloud.normals.clear();
        const std::vector<RadialHit> before = OctreeRayCaster(cloud, params).CastRadial(grid);
        PointCloud shuffled;
        std::vector<std::size_t> order(cloud.size());
        std::iota(order.begin(), order.end(), std::size_t{0});
        std::shuffle(order.begin(), order.end(), std::mt19937(9));
        for (const std::size_t k : order) {
            shuffled.points.push_back(cloud.points[k]);
            if (normals) shuffled.normals.push_back(cloud.normals[k]);
        }
        const std::vector<RadialHit> after = OctreeRayCaster(shuffled, params).CastRadial(grid);
        for (std::size_t r = 0; r < grid.size(); ++r) {
            ASSERT_EQ(after[r].hit_count, before[r].hit_count) << r;
            ASSERT_EQ(after[r].inner, before[r].inner) << normals << ' ' << r;
            ASSERT_EQ(after[r].outer, before[r].outer) << normals << ' ' << r;
        }
    }
}

TEST(OctreeRayCaster, RejectsInvalidParamsAndClouds) {
    const PointCloud cloud = CloudInVoxels({{0, 10, 0}}, 1.0);
    auto expect_config_error = [&](const OctreeParams& params, const std::string& key) {
        try {
            OctreeRayCaster caster(cloud, params);
            ADD_FAILURE() << "no ConfigError for " << key;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
        }
    };
    OctreeParams params;
    params.voxel_resolution = 0.0;
    expect_config_error(params, "voxel_resolution");
    params.voxel_resolution = std::numeric_limits<double>::quiet_NaN();
    expect_config_error(params, "voxel_resolution");
    params = {};
    params.max_range = -1.0;
    expect_config_error(params, "max_range");
    params = {};
    params.hit = static_cast<OctreeHit>(7);
    expect_config_error(params, "hit");

    EXPECT_THROW(OctreeRayCaster(PointCloud{}, {}), InputError);
    PointCloud bad = cloud;
    bad.points.emplace_back(0.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f);
    try {
        OctreeRayCaster caster(bad, {});
        ADD_FAILURE() << "no InputError for a NaN point";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("octree"), std::string::npos) << e.what();
    }
    // 2^21 voxels along y do not fit the octree.
    PointCloud huge = cloud;
    huge.points.emplace_back(0.0f, 3.0e6f, 0.0f);
    EXPECT_THROW(OctreeRayCaster(huge, {1.0}), InputError);

    const OctreeRayCaster caster(cloud, {});
    EXPECT_THROW(caster.CastRadial(MapGrid{}), ConfigError);
}

TEST(NyquistGridForVoxel, HalfVoxelStepsAxiallyAndOnTheOuterWall) {
    const double v = 1.2;
    const MapGrid grid = NyquistGridForVoxel(10.0, 130.0, v, 275.0);
    EXPECT_DOUBLE_EQ(grid.dx, 0.6);
    EXPECT_EQ(grid.n_x, 200);
    EXPECT_NEAR(grid.x_start, 10.3, 1e-9);
    // The nearest angular step dividing the full turn: arc within a fraction of a percent.
    EXPECT_NEAR(275.0 * grid.dtheta(), 0.6, 0.6 * 1e-3);
    EXPECT_THROW(NyquistGridForVoxel(0.0, 10.0, 0.0, 275.0), ConfigError);
    EXPECT_THROW(NyquistGridForVoxel(0.0, 10.0, 1.0, -1.0), ConfigError);
}

}  // namespace
}  // namespace pipewall
