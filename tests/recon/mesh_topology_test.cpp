#include <gtest/gtest.h>

#include <Eigen/Core>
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

}  // namespace
}  // namespace pipewall
