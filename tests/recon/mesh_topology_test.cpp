#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <numeric>
#include <random>
#include <set>
#include <vector>

#include "../measure/wall_meshes.h"
#include "pipewall/recon/mesh_cleanup.h"

namespace pipewall {
namespace {

constexpr double kRadius = 50.0;
constexpr int kRings = 40;
constexpr int kSegments = 128;

// Removes the quads of rings [ring0, ring0 + rings) x segments [seg0, seg0 + segs) of a
// CylinderWall: one hole in the tube.
void CutHole(TriangleMesh& tube, int ring0, int rings, int seg0, int segs) {
    std::set<std::size_t> drop;
    for (int k = ring0; k < ring0 + rings; ++k)
        for (int m = seg0; m < seg0 + segs; ++m) {
            drop.insert(2 * static_cast<std::size_t>(k * kSegments + m));
            drop.insert(2 * static_cast<std::size_t>(k * kSegments + m) + 1);
        }
    std::vector<Eigen::Vector3i> kept;
    for (std::size_t t = 0; t < tube.triangles.size(); ++t)
        if (!drop.count(t)) kept.push_back(tube.triangles[t]);
    tube.triangles = kept;
}

TEST(AnalyzeTopology, CountsOneBoundaryLoopPerOpenEndAndPerHole) {
    TriangleMesh tube = test::CylinderWall(kRadius, 0.0, 100.0, kRings, kSegments);
    MeshTopology topo = AnalyzeTopology(tube);
    EXPECT_EQ(topo.boundary_loops, 2u);
    EXPECT_EQ(topo.components, 1u);
    EXPECT_EQ(topo.non_manifold_triangles, 0u);

    CutHole(tube, 10, 3, 20, 4);
    topo = AnalyzeTopology(tube);
    EXPECT_EQ(topo.boundary_loops, 3u);
    EXPECT_EQ(topo.boundary_edges, 2u * kSegments + 2 * (3 + 4));

    CutHole(tube, 25, 2, 90, 2);
    EXPECT_EQ(AnalyzeTopology(tube).boundary_loops, 4u);

    const TriangleMesh two = test::Merge(tube, test::CylinderWall(2 * kRadius, 0.0, 100.0, 4, 32));
    topo = AnalyzeTopology(two);
    EXPECT_EQ(topo.components, 2u);
    EXPECT_EQ(topo.boundary_loops, 6u);
}

TEST(AnalyzeTopology, CountsTheTrianglesAHalfEdgeMeshCannotHold) {
    // Three triangles on one edge: the third is refused.
    TriangleMesh fan;
    fan.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
    fan.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
    const MeshTopology topo = AnalyzeTopology(fan);
    EXPECT_EQ(topo.non_manifold_triangles, 1u);
    EXPECT_FALSE(topo.watertight());
}

TEST(AnalyzeTopology, CountsTheLoopsWhateverTheOrderOfTrianglesAndVertices) {
    TriangleMesh tube = test::CylinderWall(kRadius, 0.0, 100.0, kRings, kSegments);
    CutHole(tube, 10, 3, 20, 4);
    CutHole(tube, 25, 2, 90, 2);
    CutHole(tube, 30, 1, 0, 1);
    std::mt19937 random(7);
    std::shuffle(tube.triangles.begin(), tube.triangles.end(), random);
    std::vector<int> relabel(tube.vertices.size());
    std::iota(relabel.begin(), relabel.end(), 0);
    std::shuffle(relabel.begin(), relabel.end(), random);
    std::vector<Eigen::Vector3f> moved(tube.vertices.size());
    for (std::size_t v = 0; v < relabel.size(); ++v) moved[relabel[v]] = tube.vertices[v];
    tube.vertices = moved;
    for (Eigen::Vector3i& t : tube.triangles)
        for (int e = 0; e < 3; ++e) t[e] = relabel[t[e]];
    const MeshTopology topo = AnalyzeTopology(tube);
    EXPECT_EQ(topo.boundary_loops, 5u);
    EXPECT_EQ(topo.boundary_edges, 2u * kSegments + 2 * (3 + 4) + 2 * (2 + 2) + 2 * (1 + 1));
    EXPECT_EQ(topo.components, 1u);
    EXPECT_EQ(topo.non_manifold_triangles, 0u);
}

TEST(AnalyzeTopology, RefusesATriangleThatWouldJoinASecondFanToAClosedOne) {
    // A closed fan of four triangles around vertex 0 (a square pyramid without its base), then a
    // triangle touching only its apex: a half-edge mesh cannot hold two fans at one vertex.
    TriangleMesh pyramid;
    pyramid.vertices = {{0, 0, 1},  {1, 0, 0}, {0, 1, 0}, {-1, 0, 0},
                        {0, -1, 0}, {0, 0, 2}, {1, 1, 2}};
    pyramid.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}, {0, 5, 6}};
    const MeshTopology topo = AnalyzeTopology(pyramid);
    EXPECT_EQ(topo.non_manifold_triangles, 1u);
    EXPECT_EQ(topo.boundary_loops, 1u);  // the base, the refused triangle left out
    EXPECT_EQ(topo.components, 1u);
    EXPECT_EQ(topo.non_manifold_edges, 0u);
    EXPECT_FALSE(topo.watertight());
}

}  // namespace
}  // namespace pipewall
