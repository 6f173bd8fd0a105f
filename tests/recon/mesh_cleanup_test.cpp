#include "pipewall/recon/mesh_cleanup.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {
namespace {

// Appends an n × n quad grid of step `step` in the plane z = `z`, starting at (x0, y0): 2n² faces.
void AddGrid(TriangleMesh& m, int n, double step, double x0, double y0, double z) {
    const int base = static_cast<int>(m.vertices.size());
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j)
            m.vertices.emplace_back(float(x0 + i * step), float(y0 + j * step), float(z));
    const auto id = [&](int i, int j) { return base + i * (n + 1) + j; };
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            m.triangles.emplace_back(id(i, j), id(i + 1, j), id(i + 1, j + 1));
            m.triangles.emplace_back(id(i, j), id(i + 1, j + 1), id(i, j + 1));
        }
}

// A closed, outward-wound tetrahedron at `c` with edge ≈ `size`.
void AddTetrahedron(TriangleMesh& m, const Eigen::Vector3f& c, float size) {
    const int b = static_cast<int>(m.vertices.size());
    m.vertices.push_back(c + size * Eigen::Vector3f(1, 1, 1));
    m.vertices.push_back(c + size * Eigen::Vector3f(1, -1, -1));
    m.vertices.push_back(c + size * Eigen::Vector3f(-1, 1, -1));
    m.vertices.push_back(c + size * Eigen::Vector3f(-1, -1, 1));
    m.triangles.emplace_back(b + 0, b + 2, b + 1);
    m.triangles.emplace_back(b + 0, b + 1, b + 3);
    m.triangles.emplace_back(b + 0, b + 3, b + 2);
    m.triangles.emplace_back(b + 1, b + 2, b + 3);
}

Eigen::Vector3f Normal(const TriangleMesh& m, const Eigen::Vector3i& t) {
    return (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
}

TEST(CleanMesh, RemovesSmallBlobButKeepsSeparateWallPatches) {
    TriangleMesh m;
    AddGrid(m, 50, 1.0, 0.0, 0.0, 0.0);       // 5000 faces, 2500 mm²
    AddGrid(m, 20, 1.0, 100.0, 0.0, 0.0);     // 800 faces: 16 % of the largest, 400 mm²
    AddTetrahedron(m, {30, 30, 10}, 0.2f);    // 4 faces, ≈ 0.55 mm²: a spurious sheet
    AddGrid(m, 1, 10.0, -50.0, 0.0, 0.0);     // 2 faces but 100 mm²: kept on area
    AddGrid(m, 10, 0.1, -80.0, 0.0, 0.0);     // 200 faces but 1 mm²: kept on face count
    const std::size_t faces = m.triangles.size();
    const auto report = CleanMesh(m);
    EXPECT_EQ(report.components_before, 5u);
    EXPECT_EQ(report.components_after, 4u);
    EXPECT_EQ(report.largest_component_faces, 5000u);
    ASSERT_EQ(report.removed_components.size(), 1u);
    EXPECT_EQ(report.removed_components[0].faces, 4u);
    EXPECT_NEAR(report.removed_components[0].centroid.x(), 30.0, 1e-4);
    EXPECT_NEAR(report.removed_components[0].area, 4 * std::sqrt(3.0) / 4 * 8 * 0.04, 1e-5);
    EXPECT_EQ(report.removed_component_faces, 4u);
    EXPECT_EQ(m.triangles.size(), faces - 4);
    EXPECT_EQ(report.unreferenced_vertices, 4u);
    EXPECT_EQ(m.vertices.size(), 51u * 51 + 21 * 21 + 4 + 11 * 11);
    EXPECT_EQ(AnalyzeTopology(m).components, 4u);
    for (const auto& v : m.vertices) EXPECT_LT(v.z(), 1.0f);  // the blob's vertices are gone
}

TEST(CleanMesh, MeshLabLikeThresholdDropsTheSmallerPatch) {
    TriangleMesh m;
    AddGrid(m, 50, 1.0, 0.0, 0.0, 0.0);
    AddGrid(m, 20, 1.0, 100.0, 0.0, 0.0);
    MeshCleanupParams params;
    params.min_component_fraction = 0.2;
    params.min_component_area = 1e9;
    const auto report = CleanMesh(m, params);
    ASSERT_EQ(report.removed_components.size(), 1u);
    EXPECT_EQ(report.removed_components[0].faces, 800u);
    EXPECT_EQ(m.triangles.size(), 5000u);
    params.min_component_fraction = 0.0;  // keeps everything
    TriangleMesh again;
    AddGrid(again, 50, 1.0, 0.0, 0.0, 0.0);
    AddTetrahedron(again, {0, 0, 5}, 0.1f);
    EXPECT_TRUE(CleanMesh(again, params).removed_components.empty());
    EXPECT_EQ(again.triangles.size(), 5004u);
}

TEST(CleanMesh, MergesDuplicatesDropsDegeneratesAndKeepsWinding) {
    TriangleMesh m;
    AddGrid(m, 4, 1.0, 0.0, 0.0, 0.0);
    // A second copy of the grid's first row of vertices, used by one extra triangle that is
    // degenerate once the copies merge, and one that becomes an ordinary triangle of the grid.
    const int copy = static_cast<int>(m.vertices.size());
    m.vertices.push_back(m.vertices[0]);
    m.vertices.push_back(m.vertices[1]);
    m.triangles.emplace_back(copy, 0, 6);        // (0, 0, 6): degenerate after merging
    m.triangles.emplace_back(copy + 1, 6, 5);    // (1, 6, 5): a proper triangle
    m.triangles.emplace_back(3, 3, 4);           // degenerate by index
    std::vector<Eigen::Vector3f> normals;
    for (const auto& t : m.triangles) normals.push_back(Normal(m, t));
    const auto report = CleanMesh(m);
    EXPECT_EQ(report.merged_vertices, 2u);
    EXPECT_EQ(report.degenerate_triangles, 2u);
    EXPECT_EQ(report.unreferenced_vertices, 2u);
    EXPECT_EQ(m.vertices.size(), 25u);
    ASSERT_EQ(m.triangles.size(), 33u);
    EXPECT_EQ(m.triangles.back(), Eigen::Vector3i(1, 6, 5));
    for (std::size_t t = 0; t < 32; ++t) EXPECT_GT(Normal(m, m.triangles[t]).dot(normals[t]), 0.f);
}

TEST(AnalyzeTopology, CountsBoundaryNonManifoldAndMisorientedEdges) {
    TriangleMesh tet;
    AddTetrahedron(tet, {0, 0, 0}, 1.0f);
    auto topo = AnalyzeTopology(tet);
    EXPECT_TRUE(topo.watertight());
    EXPECT_EQ(topo.edges, 6u);
    EXPECT_EQ(topo.components, 1u);

    std::swap(tet.triangles[0][1], tet.triangles[0][2]);
    topo = AnalyzeTopology(tet);
    EXPECT_EQ(topo.misoriented_edges, 3u);
    EXPECT_FALSE(topo.watertight());

    TriangleMesh grid;
    AddGrid(grid, 5, 1.0, 0.0, 0.0, 0.0);
    topo = AnalyzeTopology(grid);
    EXPECT_EQ(topo.boundary_edges, 20u);
    EXPECT_EQ(topo.misoriented_edges, 0u);
    EXPECT_EQ(topo.edges, 5u * 6 * 2 + 25);

    TriangleMesh fan;
    fan.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
    fan.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
    EXPECT_EQ(AnalyzeTopology(fan).non_manifold_edges, 1u);
}

TEST(CleanMesh, RejectsBadParamsAndIndices) {
    TriangleMesh m;
    AddGrid(m, 1, 1.0, 0, 0, 0);
    MeshCleanupParams p;
    p.min_component_fraction = 1.5;
    try {
        CleanMesh(m, p);
        ADD_FAILURE();
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("min_component_fraction"), std::string::npos);
    }
    p = {};
    p.min_component_area = -1.0;
    EXPECT_THROW(CleanMesh(m, p), ConfigError);
    m.triangles.emplace_back(0, 1, 99);
    EXPECT_THROW(CleanMesh(m), InputError);
    EXPECT_THROW(AnalyzeTopology(m), InputError);
}

}  // namespace
}  // namespace pipewall
