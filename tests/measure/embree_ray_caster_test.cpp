#include "pipewall/measure/embree_ray_caster.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <tuple>

#include "pipewall/error.h"
#include "wall_meshes.h"

namespace pipewall {
namespace {

using test::BruteForceCrossings;
using test::CylinderWall;
using test::LatticeWall;
using test::Merge;
using test::PolygonHit;

constexpr double kInnerRadius = 263.0;
constexpr double kOuterRadius = 275.0;
constexpr float kInf = std::numeric_limits<float>::infinity();

MapGrid Grid(double x_start, double dx, int n_x, int n_theta) {
    MapGrid grid;
    grid.x_start = x_start;
    grid.dx = dx;
    grid.n_x = n_x;
    grid.n_theta = n_theta;
    return grid;
}

// The direction Embree actually traces: the caster rounds cos/sin to float.
Eigen::Vector3d FloatDirection(double theta) {
    return {0.0, static_cast<float>(std::cos(theta)), static_cast<float>(std::sin(theta))};
}

std::string TraversalName(RayTraversal t) {
    switch (t) {
        case RayTraversal::kSingle: return "Single";
        case RayTraversal::kPacket4: return "Packet4";
        case RayTraversal::kPacket8: return "Packet8";
        case RayTraversal::kPacket16: return "Packet16";
    }
    return "?";
}

// An axis-aligned box (12 triangles) centred at distance r from the axis at angle phi.
TriangleMesh Box(double x, double r, double phi, double half) {
    TriangleMesh box;
    const Eigen::Vector3f c(static_cast<float>(x), static_cast<float>(r * std::cos(phi)),
                            static_cast<float>(r * std::sin(phi)));
    for (int k = 0; k < 8; ++k) {
        box.vertices.push_back(c + static_cast<float>(half) *
                                       Eigen::Vector3f(k & 1 ? 1 : -1, k & 2 ? 1 : -1, k & 4 ? 1 : -1));
    }
    const int faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    for (const auto& f : faces) {
        box.triangles.emplace_back(f[0], f[1], f[2]);
        box.triangles.emplace_back(f[0], f[2], f[3]);
    }
    return box;
}

class EmbreeTraversal : public ::testing::TestWithParam<std::tuple<RayTraversal, bool>> {
   protected:
    EmbreeRayCasterParams Params() const {
        EmbreeRayCasterParams p;
        p.traversal = std::get<0>(GetParam());
        p.parallel = std::get<1>(GetParam());
        return p;
    }
};

// The facets are flat, so the exact hit is the chord of the ring polygon, not the circle.
TEST_P(EmbreeTraversal, CylinderShellHitsMatchChordCorrectedTruth) {
    const int n_seg = 720;
    const TriangleMesh inner = CylinderWall(kInnerRadius, 0.0, 40.0, 40, n_seg);
    const TriangleMesh outer = CylinderWall(kOuterRadius, 0.0, 40.0, 40, n_seg);
    const MapGrid grid = Grid(0.25, 0.5, 79, 1000);
    const auto caster = MakeEmbreeRayCaster(inner, outer, Params());
    const std::vector<RadialHit> hits = caster->CastRadial(grid);
    ASSERT_EQ(hits.size(), grid.size());

    double worst = 0.0;
    for (int j = 0; j < grid.n_theta; ++j) {
        const double t_in = PolygonHit(inner, n_seg, grid.Theta(j));
        const double t_out = PolygonHit(outer, n_seg, grid.Theta(j));
        for (int i = 0; i < grid.n_x; ++i) {
            const RadialHit& h = hits[grid.Index(i, j)];
            ASSERT_EQ(h.hit_count, 2u) << "ray " << i << "," << j;
            worst = std::max({worst, std::abs(h.inner - t_in), std::abs(h.outer - t_out),
                              std::abs((h.outer - h.inner) - (t_out - t_in))});
        }
    }
    EXPECT_LT(worst, 1e-4);
    // The chord effect is real at this tessellation: the hits are not on the circle.
    EXPECT_GT(kInnerRadius - PolygonHit(inner, n_seg, 0.5 * 2.0 * M_PI / n_seg), 1e-3);
}

// Every ray passes through a lattice vertex, a ring edge, an axial edge or a quad diagonal.
// Robust traversal reports each triangle sharing that point; the caster must count it once.
TEST_P(EmbreeTraversal, RaysThroughEdgesAndVerticesCountOnce) {
    const int n_seg = 360;
    const TriangleMesh inner = CylinderWall(kInnerRadius, 0.0, 40.0, 40, n_seg);
    const TriangleMesh outer = CylinderWall(kOuterRadius, 0.0, 40.0, 40, n_seg);
    const MapGrid grid = Grid(5.0, 0.5, 40, 2 * n_seg);
    const auto two = MakeEmbreeRayCaster(inner, outer, Params());
    const auto one = MakeEmbreeRayCaster(Merge(inner, outer), Params());
    for (const RayCaster* caster : {two.get(), one.get()}) {
        const std::vector<RadialHit> hits = caster->CastRadial(grid);
        for (std::size_t k = 0; k < hits.size(); ++k) {
            ASSERT_EQ(hits[k].hit_count, 2u) << "ray " << k;
            const double theta = grid.Theta(static_cast<int>(k % grid.n_theta));
            ASSERT_NEAR(hits[k].inner, PolygonHit(inner, n_seg, theta), 1e-4) << "ray " << k;
            ASSERT_NEAR(hits[k].outer, PolygonHit(outer, n_seg, theta), 1e-4) << "ray " << k;
        }
    }
}

// Debian's Embree has ray masks enabled: a ray or packet lane left at mask 0 hits nothing. Grids
// of 1..17 columns leave packets partly filled, so inactive lanes are exercised too.
TEST_P(EmbreeTraversal, EveryRayAndPacketLaneHits) {
    const auto caster = MakeEmbreeRayCaster(CylinderWall(kInnerRadius, 0.0, 10.0, 10, 360),
                                            CylinderWall(kOuterRadius, 0.0, 10.0, 10, 360), Params());
    for (int n_theta = 1; n_theta <= 17; ++n_theta) {
        for (const RadialHit& h : caster->CastRadial(Grid(2.0, 1.0, 3, n_theta))) {
            ASSERT_EQ(h.hit_count, 2u) << n_theta << " columns";
            ASSERT_TRUE(std::isfinite(h.inner) && std::isfinite(h.outer));
        }
    }
}

INSTANTIATE_TEST_SUITE_P(AllTraversals, EmbreeTraversal,
                         ::testing::Combine(::testing::Values(RayTraversal::kSingle, RayTraversal::kPacket4,
                                                              RayTraversal::kPacket8, RayTraversal::kPacket16),
                                            ::testing::Bool()),
                         [](const auto& info) {
                             return TraversalName(std::get<0>(info.param)) +
                                    (std::get<1>(info.param) ? "Parallel" : "Serial");
                         });

TEST(EmbreeRayCaster, SingleMeshAgreesWithTwoMeshes) {
    const TriangleMesh inner = CylinderWall(kInnerRadius, 0.0, 30.0, 60, 1000);
    const TriangleMesh outer = CylinderWall(kOuterRadius, 0.0, 30.0, 60, 1000);
    const MapGrid grid = Grid(0.1, 0.3, 99, 777);
    const std::vector<RadialHit> two = MakeEmbreeRayCaster(inner, outer)->CastRadial(grid);
    const std::vector<RadialHit> one = MakeEmbreeRayCaster(Merge(inner, outer))->CastRadial(grid);
    ASSERT_EQ(two.size(), one.size());
    for (std::size_t k = 0; k < two.size(); ++k) {
        ASSERT_EQ(two[k].hit_count, one[k].hit_count);
        ASSERT_NEAR(two[k].inner, one[k].inner, 1e-5);
        ASSERT_NEAR(two[k].outer, one[k].outer, 1e-5);
    }
}

TEST(EmbreeRayCaster, MissesAreInfinite) {
    const TriangleMesh inner = CylinderWall(kInnerRadius, 0.0, 10.0, 10, 360);
    const TriangleMesh outer = CylinderWall(kOuterRadius, 0.0, 10.0, 10, 360);
    // Rows at x < 0 lie beyond the pipe's end.
    const MapGrid grid = Grid(-5.25, 1.0, 10, 64);
    for (const auto& caster : {MakeEmbreeRayCaster(inner, outer), MakeEmbreeRayCaster(Merge(inner, outer))}) {
        const std::vector<RadialHit> hits = caster->CastRadial(grid);
        for (int i = 0; i < grid.n_x; ++i) {
            for (int j = 0; j < grid.n_theta; ++j) {
                const RadialHit& h = hits[grid.Index(i, j)];
                if (grid.X(i) < 0.0) {
                    EXPECT_EQ(h.hit_count, 0u);
                    EXPECT_EQ(h.inner, kInf);
                    EXPECT_EQ(h.outer, kInf);
                } else {
                    EXPECT_EQ(h.hit_count, 2u);
                }
            }
        }
    }
}

// A hole in the inner mesh: the outer wall is still found (two-mesh) but no thickness is implied;
// in single-mesh mode the first crossing is taken as the inner wall.
TEST(EmbreeRayCaster, HoleInInnerWallLeavesInnerInfinite) {
    const TriangleMesh outer = CylinderWall(kOuterRadius, 0.0, 10.0, 10, 360);
    TriangleMesh inner = CylinderWall(kInnerRadius, 0.0, 10.0, 10, 360);
    inner.triangles.erase(inner.triangles.begin(), inner.triangles.begin() + 2 * 360 * 5);  // x < 5
    const MapGrid grid = Grid(0.5, 1.0, 10, 90);
    const std::vector<RadialHit> two = MakeEmbreeRayCaster(inner, outer)->CastRadial(grid);
    const std::vector<RadialHit> one = MakeEmbreeRayCaster(Merge(inner, outer))->CastRadial(grid);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const std::size_t k = grid.Index(i, j);
            const double t_out = PolygonHit(outer, 360, grid.Theta(j));
            EXPECT_NEAR(two[k].outer, t_out, 1e-4);
            if (grid.X(i) < 5.0) {
                EXPECT_EQ(two[k].inner, kInf);
                EXPECT_EQ(two[k].hit_count, 1u);
                EXPECT_NEAR(one[k].inner, t_out, 1e-4);
                EXPECT_EQ(one[k].outer, kInf);
            } else {
                EXPECT_NEAR(two[k].inner, PolygonHit(inner, 360, grid.Theta(j)), 1e-4);
            }
        }
    }
}

// Spurious pieces of either mesh in the bore or outside the pipe (debris, reconstruction
// sheets) must not move the walls in two-mesh mode.
TEST(EmbreeRayCaster, SpuriousPiecesDoNotMoveWallsInTwoMeshMode) {
    const TriangleMesh inner = CylinderWall(kInnerRadius, 0.0, 40.0, 40, 720);
    const TriangleMesh outer = CylinderWall(kOuterRadius, 0.0, 40.0, 40, 720);
    const double d = M_PI / 180.0;
    TriangleMesh dirty_inner = Merge(inner, Box(15.0, 200.0, 45.0 * d, 5.0));  // in the bore
    dirty_inner = Merge(dirty_inner, Box(25.0, 292.0, 315.0 * d, 3.0));        // outside the pipe
    TriangleMesh dirty_outer = Merge(outer, Box(20.0, 150.0, 135.0 * d, 5.0));  // in the bore
    dirty_outer = Merge(dirty_outer, Box(20.0, 305.0, 225.0 * d, 5.0));        // outside the pipe
    const MapGrid grid = Grid(0.25, 0.5, 80, 720);
    const std::vector<RadialHit> clean = MakeEmbreeRayCaster(inner, outer)->CastRadial(grid);
    const std::vector<RadialHit> dirty = MakeEmbreeRayCaster(dirty_inner, dirty_outer)->CastRadial(grid);
    std::size_t through_debris = 0;
    for (std::size_t k = 0; k < clean.size(); ++k) {
        ASSERT_NEAR(dirty[k].inner, clean[k].inner, 1e-4) << "ray " << k;
        ASSERT_NEAR(dirty[k].outer, clean[k].outer, 1e-4) << "ray " << k;
        if (dirty[k].hit_count == 4) ++through_debris;
    }
    EXPECT_GT(through_debris, 100u);
}

// Oracle: Embree against double-precision Möller–Trumbore over every triangle of a random soup
// (overlapping, intersecting triangles, 0..n crossings per ray), in both modes. Distances agree
// to 1e-4 mm at normal incidence, 1e-4 / cos at oblique incidence (float conditioning).
TEST(EmbreeRayCaster, MatchesBruteForceOnRandomMesh) {
    std::mt19937 rng(20240611);
    std::uniform_real_distribution<double> ux(2.0, 18.0), ur(240.0, 300.0), uphi(0.0, 2.0 * M_PI),
        uoff(-8.0, 8.0);
    std::bernoulli_distribution coin(0.5);
    TriangleMesh soup, inner, outer;
    std::vector<int> label;
    for (int f = 0; f < 2000; ++f) {
        const double x = ux(rng), r = ur(rng), phi = uphi(rng);
        const Eigen::Vector3d c(x, r * std::cos(phi), r * std::sin(phi));
        const int base = static_cast<int>(soup.vertices.size());
        for (int v = 0; v < 3; ++v) {
            soup.vertices.push_back((c + Eigen::Vector3d(uoff(rng), uoff(rng), uoff(rng))).cast<float>());
        }
        soup.triangles.emplace_back(base, base + 1, base + 2);
        label.push_back(coin(rng) ? 1 : 0);
        (label.back() ? outer : inner).triangles.push_back(soup.triangles.back());
    }
    inner.vertices = outer.vertices = soup.vertices;

    const MapGrid grid = Grid(0.0, 0.5, 40, 100);
    const std::vector<RadialHit> one = MakeEmbreeRayCaster(soup)->CastRadial(grid);
    const std::vector<RadialHit> two = MakeEmbreeRayCaster(inner, outer)->CastRadial(grid);
    std::size_t compared = 0, skipped = 0, multi = 0;
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const std::size_t k = grid.Index(i, j);
            const Eigen::Vector3d dir = FloatDirection(grid.Theta(j));
            const std::vector<test::Crossing> truth = BruteForceCrossings(soup, {grid.X(i), 0, 0}, dir);
            // Rays grazing an edge, or crossing two triangles within the dedupe distance, have no
            // float-stable answer.
            bool ambiguous = false;
            for (std::size_t c = 0; c < truth.size(); ++c) {
                if (truth[c].margin < 1e-6 || truth[c].cosine < 0.05) ambiguous = true;
                if (c > 0 && truth[c].t - truth[c - 1].t < 2e-3) ambiguous = true;
            }
            if (ambiguous) {
                ++skipped;
                continue;
            }
            ++compared;
            if (truth.size() > 2) ++multi;
            ASSERT_EQ(one[k].hit_count, truth.size()) << "ray " << k;
            ASSERT_EQ(two[k].hit_count, truth.size()) << "ray " << k;
            const auto expect_crossing = [&](float got, const test::Crossing* want) {
                if (!want) {
                    EXPECT_EQ(got, kInf) << "ray " << k;
                } else {
                    EXPECT_NEAR(got, want->t, 1e-4 / want->cosine) << "ray " << k;
                }
            };
            expect_crossing(one[k].inner, truth.size() > 0 ? &truth[0] : nullptr);
            expect_crossing(one[k].outer, truth.size() > 1 ? &truth[1] : nullptr);

            // The two-mesh rule of the header, restated on the brute-force crossings.
            const test::Crossing* want_inner = nullptr;
            const test::Crossing* want_outer = nullptr;
            for (std::size_t c = 0; c + 1 < truth.size() && !want_inner; ++c) {
                if (label[truth[c].triangle] == 0 && label[truth[c + 1].triangle] == 1) {
                    want_inner = &truth[c];
                    want_outer = &truth[c + 1];
                }
            }
            if (!want_inner) {
                for (const auto& c : truth) {
                    if (label[c.triangle] == 0 && !want_inner) want_inner = &c;
                }
                if (!want_inner && !truth.empty()) want_outer = &truth[0];
            }
            expect_crossing(two[k].inner, want_inner);
            expect_crossing(two[k].outer, want_outer);
        }
    }
    EXPECT_GT(compared, 3800u);
    EXPECT_GT(multi, 300u);
    EXPECT_LT(skipped, 200u);
}

// A pipe 1 km along x: ray origins at x = 1e6 + 0.3 + 0.7 i are not float-representable (the ulp
// there is 0.0625 mm), and on sloped walls an origin rounded by 0.03 mm moves the hit by ~0.015
// mm. Re-centring keeps the error at float precision near the pipe.
TEST(EmbreeRayCaster, FarFromOriginKeepsPrecision) {
    const double x0 = 1e6;
    const auto inner_r = [x0](double x, double) { return kInnerRadius + 0.5 * (x - x0); };
    const auto outer_r = [x0](double x, double) { return kOuterRadius + 0.2 * (x - x0); };
    const TriangleMesh inner = LatticeWall(inner_r, x0, x0 + 20.0, 40, 180);
    const TriangleMesh outer = LatticeWall(outer_r, x0, x0 + 20.0, 40, 180);
    const MapGrid grid = Grid(x0 + 0.3, 0.7, 27, 90);
    const std::vector<RadialHit> hits = MakeEmbreeRayCaster(inner, outer)->CastRadial(grid);
    double worst = 0.0;
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const Eigen::Vector3d org(grid.X(i), 0.0, 0.0);
            const Eigen::Vector3d dir = FloatDirection(grid.Theta(j));
            // Some rays pass through a ring edge and cross both triangles sharing it.
            const auto t_in = BruteForceCrossings(inner, org, dir);
            const auto t_out = BruteForceCrossings(outer, org, dir);
            ASSERT_FALSE(t_in.empty() || t_out.empty());
            ASSERT_LT(t_in.back().t - t_in.front().t, 1e-6);
            ASSERT_LT(t_out.back().t - t_out.front().t, 1e-6);
            const RadialHit& h = hits[grid.Index(i, j)];
            worst = std::max({worst, std::abs(h.inner - t_in[0].t), std::abs(h.outer - t_out[0].t),
                              std::abs((h.outer - h.inner) - (t_out[0].t - t_in[0].t))});
        }
    }
    EXPECT_LT(worst, 1e-4);
}

TEST(EmbreeRayCaster, RejectsUnusableMeshes) {
    const TriangleMesh good = CylinderWall(kInnerRadius, 0.0, 10.0, 2, 16);
    TriangleMesh bad_index = good;
    bad_index.triangles[3] = Eigen::Vector3i(0, 1, 999);
    TriangleMesh bad_vertex = good;
    bad_vertex.vertices[5].y() = std::numeric_limits<float>::quiet_NaN();
    const auto expect_input_error = [](auto&& make, const std::string& name) {
        try {
            make();
            ADD_FAILURE() << "no exception for " << name;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
        }
    };
    expect_input_error([&] { MakeEmbreeRayCaster(TriangleMesh{}, good); }, "inner_wall");
    expect_input_error([&] { MakeEmbreeRayCaster(good, bad_index); }, "outer_wall");
    expect_input_error([&] { MakeEmbreeRayCaster(bad_vertex); }, "both_walls");
}

TEST(EmbreeRayCaster, RejectsInvalidGrid) {
    const auto caster = MakeEmbreeRayCaster(CylinderWall(kInnerRadius, 0.0, 10.0, 2, 16));
    EXPECT_THROW(caster->CastRadial(Grid(0.0, 0.5, 0, 10)), ConfigError);
    EXPECT_THROW(caster->CastRadial(Grid(0.0, -1.0, 4, 10)), ConfigError);
}

}  // namespace
}  // namespace pipewall

namespace pipewall {
namespace {

// The coherent flag is a traversal hint: every hit and raw crossing count is the same with and
// without it, on rays through the mesh's vertices and between them, up to the last float bits of
// t (the coherent kernels order the intersection arithmetic differently).
TEST(EmbreeRayCaster, CoherentPacketsFindTheSameHits) {
    const TriangleMesh inner = test::CylinderWall(263.0, 0.0, 20.0, 40, 720);
    const TriangleMesh outer = test::CylinderWall(275.0, 0.0, 20.0, 40, 720);
    for (const MapGrid& grid :
         {GridCovering(0.0, 20.0, 0.5, 0.5), GridCovering(0.1, 19.9, 0.5, 0.49)}) {
        EmbreeRayCasterParams coherent, incoherent;
        incoherent.coherent_packets = false;
        const auto a = MakeEmbreeRayCaster(inner, outer, coherent)->CastRadial(grid);
        const auto b = MakeEmbreeRayCaster(inner, outer, incoherent)->CastRadial(grid);
        ASSERT_EQ(a.size(), b.size());
        for (std::size_t k = 0; k < a.size(); ++k) {
            ASSERT_NEAR(a[k].inner, b[k].inner, 1e-4) << k;
            ASSERT_NEAR(a[k].outer, b[k].outer, 1e-4) << k;
            ASSERT_EQ(a[k].hit_count, b[k].hit_count) << k;
        }
    }
}

}  // namespace
}  // namespace pipewall
