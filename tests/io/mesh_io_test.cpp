#include "pipewall/io/mesh_io.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>

#include "io_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

using testing::AppendBinary;
using testing::ExpectThrowWithMessage;
using testing::TempDir;
using testing::WriteBytes;

// Unit cube: 8 corners, 12 outward-wound triangles.
TriangleMesh Cube() {
    TriangleMesh mesh;
    for (int i = 0; i < 8; ++i) {
        mesh.vertices.emplace_back(static_cast<float>(i & 1), static_cast<float>((i >> 1) & 1),
                                   static_cast<float>((i >> 2) & 1));
    }
    const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                              {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    for (const auto& f : faces) mesh.triangles.emplace_back(f[0], f[1], f[2]);
    return mesh;
}

// The triangles as corner positions, so meshes indexed differently compare equal.
std::vector<std::array<Eigen::Vector3f, 3>> Corners(const TriangleMesh& mesh) {
    std::vector<std::array<Eigen::Vector3f, 3>> corners;
    for (const auto& t : mesh.triangles) {
        corners.push_back({mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]});
    }
    return corners;
}

void ExpectSameMesh(const TriangleMesh& expected, const TriangleMesh& actual) {
    ASSERT_EQ(expected.vertices.size(), actual.vertices.size());
    ASSERT_EQ(expected.triangles.size(), actual.triangles.size());
    for (std::size_t i = 0; i < expected.vertices.size(); ++i) {
        ASSERT_EQ(expected.vertices[i], actual.vertices[i]) << "vertex " << i;
    }
    for (std::size_t i = 0; i < expected.triangles.size(); ++i) {
        ASSERT_EQ(expected.triangles[i], actual.triangles[i]) << "triangle " << i;
    }
}

TEST(MeshIo, PlyRoundTripIsExact) {
    TempDir dir;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> coordinate(-300.0f, 300.0f);
    TriangleMesh mesh;
    for (int i = 0; i < 500; ++i)
        mesh.vertices.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
    std::uniform_int_distribution<int> index(0, 499);
    for (int t = 0; t < 900; ++t) mesh.triangles.emplace_back(index(rng), index(rng), index(rng));
    const std::string path = dir.File("mesh.ply");
    WriteMesh(path, mesh);
    ExpectSameMesh(mesh, ReadMesh(path));
    EXPECT_EQ(ProbeGeometryKind(path), GeometryKind::kMesh);
}

// Survey coordinates 5 km out: float32 would round them to 0.5 mm, the offsets from the first
// vertex keep them (PLY and OBJ are parsed in double).
TEST(MeshIo, PlacedMeshKeepsKilometreOffsetsExact) {
    TempDir dir;
    const double base = 5.0e6;
    const std::string ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\n"
                            "property double y\nproperty double z\nelement face 1\n"
                            "property list uchar int vertex_indices\nend_header\n"
                            "5000000.125 -2000000.25 300.5\n5000000.375 -2000000.75 301.0\n"
                            "5000001.0 -2000000.0 299.875\n3 0 1 2\n";
    const std::string obj = "v 5000000.125 -2000000.25 300.5\nv 5000000.375 -2000000.75 301.0\n"
                            "v 5000001.0 -2000000.0 299.875\nf 1 2 3\n";
    WriteBytes(dir.File("far.ply"), ply);
    WriteBytes(dir.File("far.obj"), obj);
    for (const std::string name : {"far.ply", "far.obj"}) {
        const PlacedMesh placed = ReadPlacedMesh(dir.File(name));
        EXPECT_EQ(placed.origin, Eigen::Vector3d(base + 0.125, -2.0e6 - 0.25, 300.5)) << name;
        ASSERT_EQ(placed.mesh.vertices.size(), 3u) << name;
        EXPECT_EQ(placed.mesh.vertices[1], Eigen::Vector3f(0.25f, -0.5f, 0.5f)) << name;
        EXPECT_EQ(placed.mesh.vertices[2], Eigen::Vector3f(0.875f, 0.25f, -0.625f)) << name;
        // The plain reader keeps float32 coordinates, as it always did.
        EXPECT_EQ(ReadMesh(dir.File(name)).vertices[0].x(), float(base + 0.125)) << name;
    }
}

TEST(MeshIo, WriteRejectsBadIndicesAndLeavesNoFile) {
    TempDir dir;
    TriangleMesh mesh = Cube();
    mesh.triangles[3][1] = 8;
    const std::string path = dir.File("bad.ply");
    ExpectThrowWithMessage<InputError>(
        [&] { WriteMesh(path, mesh); }, path,
        {"triangle 3 indexes vertex 8, but the mesh has 8 vertices"});
    EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(MeshIo, AsciiPlyPolygonsAreFanTriangulated) {
    TempDir dir;
    for (const std::string list :
         {"property list uchar int vertex_indices", "property list int uint vertex_index"}) {
        const std::string path = dir.File("polygons.ply");
        WriteBytes(
            path,
            "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
            "property float z\nelement face 2\nproperty uchar flags\n" +
                list +
                "\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 2 0\n7 4 0 1 2 3\n7 5 0 1 2 4 3\n");
        const TriangleMesh mesh = ReadMesh(path);
        const std::vector<Eigen::Vector3i> expected = {
            {0, 1, 2}, {0, 2, 3}, {0, 1, 2}, {0, 2, 4}, {0, 4, 3}};
        EXPECT_EQ(mesh.triangles, expected) << list;
        EXPECT_EQ(mesh.vertices.size(), 5u);
    }
}

TEST(MeshIo, BinaryBigEndianPlyWithFacesFirst) {
    TempDir dir;
    const std::string path = dir.File("be.ply");
    std::string bytes =
        "ply\nformat binary_big_endian 1.0\nelement face 1\nproperty list uchar ushort "
        "vertex_indices\n"
        "property float quality\nelement vertex 4\nproperty double x\nproperty double y\n"
        "property double z\nend_header\n";
    AppendBinary<std::uint8_t>(bytes, 4);
    for (std::uint16_t i : {3, 2, 1, 0}) AppendBinary<std::uint16_t>(bytes, i, true);
    AppendBinary<float>(bytes, 0.5f, true);
    const double xyz[4][3] = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, -1.5}};
    for (const auto& v : xyz) {
        for (double c : v) AppendBinary<double>(bytes, c, true);
    }
    WriteBytes(path, bytes);
    const TriangleMesh mesh = ReadMesh(path);
    EXPECT_EQ(mesh.triangles, (std::vector<Eigen::Vector3i>{{3, 2, 1}, {3, 1, 0}}));
    EXPECT_EQ(mesh.vertices[3], Eigen::Vector3f(0, 2, -1.5f));
}

TEST(MeshIo, ObjFaceFormsAndNegativeIndices) {
    TempDir dir;
    const std::string path = dir.File("mesh.obj");
    WriteBytes(
        path,
        "# comment\nmtllib a.mtl\no thing\nv 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0 0.2 0.3 0.4\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\ng group\nusemtl m\ns off\n"
        "f 1 2 3\nf 1/1 3/3 4/2\r\nf 1//1 2//1 3//1\nf -4/-3/-1 -3/-2/-1 -2/-1/-1 -1/-1/-1\n"
        "l 1 2\n");
    const TriangleMesh mesh = ReadMesh(path);
    const std::vector<Eigen::Vector3i> expected = {
        {0, 1, 2}, {0, 2, 3}, {0, 1, 2}, {0, 1, 2}, {0, 2, 3}};
    EXPECT_EQ(mesh.triangles, expected);
    ASSERT_EQ(mesh.vertices.size(), 4u);
    EXPECT_EQ(mesh.vertices[3], Eigen::Vector3f(0, 1, 0));
    EXPECT_EQ(ProbeGeometryKind(path), GeometryKind::kMesh);
}

std::string AsciiStl(const TriangleMesh& mesh) {
    std::string text = "solid cube made by hand\n";
    for (const auto& corners : Corners(mesh)) {
        text += "  facet normal 0 0 0\n    outer loop\n";
        for (const auto& c : corners) {
            text += "      vertex " + std::to_string(c.x()) + " " + std::to_string(c.y()) + " " +
                    std::to_string(c.z()) + "\n";
        }
        text += "    endloop\n  endfacet\n";
    }
    return text + "endsolid cube made by hand\n";
}

std::string BinaryStl(const TriangleMesh& mesh, const std::string& header_text) {
    std::string bytes = header_text;
    bytes.resize(80, ' ');
    AppendBinary<std::uint32_t>(bytes, static_cast<std::uint32_t>(mesh.triangles.size()));
    for (const auto& corners : Corners(mesh)) {
        for (int k = 0; k < 3; ++k) AppendBinary<float>(bytes, 0.0f);
        for (const auto& c : corners) {
            for (int k = 0; k < 3; ++k) AppendBinary<float>(bytes, c[k]);
        }
        AppendBinary<std::uint16_t>(bytes, 0);
    }
    return bytes;
}

TEST(MeshIo, StlAsciiAndBinaryAreWeldedIntoIndexedMeshes) {
    TempDir dir;
    const TriangleMesh cube = Cube();
    const std::map<std::string, std::string> files = {
        {"ascii.stl", AsciiStl(cube)},
        {"binary.stl", BinaryStl(cube, "exported by some CAD")},
        // Binary files whose header starts with "solid" must still read as binary.
        {"solid_header.STL", BinaryStl(cube, "solid but binary")},
    };
    for (const auto& [name, bytes] : files) {
        const std::string path = dir.File(name);
        WriteBytes(path, bytes);
        const TriangleMesh mesh = ReadMesh(path);
        EXPECT_EQ(mesh.vertices.size(), 8u) << name;
        EXPECT_EQ(Corners(mesh), Corners(cube)) << name;
    }
}

TEST(MeshIo, ProbeDecidesFromTheHeader) {
    TempDir dir;
    const std::string cloud = dir.File("cloud.ply");
    WriteBytes(cloud,
               "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
               "property float z\nelement face 0\nproperty list uchar int vertex_indices\n"
               "end_header\n1 2 3\n");
    EXPECT_EQ(ProbeGeometryKind(cloud), GeometryKind::kPointCloud);
    for (const std::string name : {"a.pcd", "a.xyz", "a.txt", "a.csv"}) {
        WriteBytes(dir.File(name), "");
        EXPECT_EQ(ProbeGeometryKind(dir.File(name)), GeometryKind::kPointCloud) << name;
    }
    WriteBytes(dir.File("a.stl"), "");
    EXPECT_EQ(ProbeGeometryKind(dir.File("a.stl")), GeometryKind::kMesh);
    const std::string bunny =
        std::string(PIPEWALL_REAL_DATA_DIR) + "/stanford-bunny-range/bun000.ply";
    ASSERT_TRUE(std::filesystem::exists(bunny)) << "no real data at " << bunny;
    EXPECT_EQ(ProbeGeometryKind(bunny), GeometryKind::kPointCloud);
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(bunny); }, bunny, {"holds no faces"});
    const std::string missing = dir.File("missing.ply");
    ExpectThrowWithMessage<IoError>([&] { ProbeGeometryKind(missing); }, missing,
                                    {"does not exist"});
    const std::string unknown = dir.File("scan.e57");
    ExpectThrowWithMessage<IoError>([&] { ProbeGeometryKind(unknown); }, unknown,
                                    {"unsupported geometry extension '.e57'"});
}

// ---------------------------------------------------------------- bad input

std::string PlyMesh(const std::string& format, int vertices, int faces) {
    return "ply\nformat " + format + " 1.0\nelement vertex " + std::to_string(vertices) +
           "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
           std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n";
}

const char* const kFourVertices = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n";

TEST(MeshIoErrors, BadPlyFaces) {
    TempDir dir;
    struct Case {
        std::string text;
        std::string message;
    };
    const std::vector<Case> cases = {
        {PlyMesh("ascii", 4, 2) + kFourVertices + "3 0 1 2\n3 0 2 9\n",
         "face 1 indexes vertex 9, but the file has 4 vertices"},
        {PlyMesh("ascii", 4, 1) + kFourVertices + "3 0 -1 2\n",
         "face 0 indexes vertex -1, but the file has 4 vertices"},
        {PlyMesh("ascii", 4, 1) + kFourVertices + "2 0 1\n", "face 0 has 2 vertex indices"},
        {PlyMesh("ascii", 4, 3) + kFourVertices + "3 0 1 2\n",
         "truncated ascii face data: expected 3 faces, file ends after 1"},
        {PlyMesh("ascii", 4, 1) + kFourVertices + "3 0 1.5 2\n", "malformed integer '1.5'"},
        {PlyMesh("ascii", 4, 1) + kFourVertices + "4 0 1 2\n", "face 0 has fewer values"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uchar float vertex_indices\nend_header\n",
         "face property 'vertex_indices' does not hold integers"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uchar int corners\nend_header\n1 2 3\n3 "
         "0 0 0\n",
         "face element has no 'vertex_indices' list"},
    };
    for (std::size_t c = 0; c < cases.size(); ++c) {
        const std::string path = dir.File("faces" + std::to_string(c) + ".ply");
        WriteBytes(path, cases[c].text);
        ExpectThrowWithMessage<IoError>([&] { ReadMesh(path); }, path, {cases[c].message});
    }
}

TEST(MeshIoErrors, TruncatedBinaryPlyFaces) {
    TempDir dir;
    std::string bytes = PlyMesh("binary_little_endian", 3, 3);
    for (int i = 0; i < 9; ++i) AppendBinary<float>(bytes, static_cast<float>(i));
    AppendBinary<std::uint8_t>(bytes, 3);
    for (int i = 0; i < 3; ++i) AppendBinary<std::int32_t>(bytes, i);
    AppendBinary<std::uint8_t>(bytes, 3);
    AppendBinary<std::int32_t>(bytes, 0);
    const std::string path = dir.File("cut.ply");
    WriteBytes(path, bytes);
    ExpectThrowWithMessage<IoError>(
        [&] { ReadMesh(path); }, path,
        {"truncated binary face data: expected 3 faces, file ends after 1"});
}

TEST(MeshIoErrors, EmptyAndNonFiniteMeshes) {
    TempDir dir;
    const std::string no_faces = dir.File("no_faces.ply");
    WriteBytes(no_faces, PlyMesh("ascii", 4, 0) + kFourVertices);
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(no_faces); }, no_faces, {"holds no faces"});
    const std::string no_face_element = dir.File("cloud.ply");
    WriteBytes(no_face_element,
               "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
               "property float z\nend_header\n1 2 3\n");
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(no_face_element); }, no_face_element,
                                       {"holds no faces"});
    const std::string nan = dir.File("nan.ply");
    WriteBytes(nan, PlyMesh("ascii", 3, 1) + "0 0 0\n1 nan 0\n1 1 0\n3 0 1 2\n");
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(nan); }, nan,
                                       {"vertex 1 has a non-finite coordinate"});
    const std::string obj = dir.File("points.obj");
    WriteBytes(obj, "v 0 0 0\nv 1 0 0\n");
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(obj); }, obj, {"holds no faces"});
    const std::string obj_inf = dir.File("inf.obj");
    WriteBytes(obj_inf, "v 0 0 0\nv 1 0 -inf\nv 0 1 0\nf 1 2 3\n");
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(obj_inf); }, obj_inf,
                                       {"vertex 1 has a non-finite coordinate"});
    TriangleMesh cube = Cube();
    cube.vertices[5].y() = std::numeric_limits<float>::quiet_NaN();
    const std::string stl = dir.File("nan.stl");
    WriteBytes(stl, BinaryStl(cube, "x"));
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(stl); }, stl,
                                       {"triangle 2 has a non-finite coordinate"});
    const std::string empty_stl = dir.File("empty.stl");
    WriteBytes(empty_stl, BinaryStl(TriangleMesh{}, "x"));
    ExpectThrowWithMessage<InputError>([&] { ReadMesh(empty_stl); }, empty_stl, {"holds no faces"});
}

TEST(MeshIoErrors, BadObj) {
    TempDir dir;
    const std::string three = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    struct Case {
        std::string text;
        std::string message;
    };
    const std::vector<Case> cases = {
        {three + "f 1 2 4\n", "line 4: face refers to vertex 4, but 3 vertices are defined so far"},
        {three + "f 0 1 2\n", "face refers to vertex 0"},
        {three + "f -1 -2 -4\n", "face refers to vertex -4"},
        {three + "f 1/1 2/1 3/1\n", "face refers to texture coordinate 1, but 0"},
        {three + "f 1//2 2//2 3//2\n", "face refers to normal 2"},
        {three + "f 1 2\n", "a face needs at least 3 vertices, got 2"},
        {three + "f 1 2 x\n", "malformed face index 'x'"},
        {three + "f 1/2/3/4 2 3\n", "malformed face corner '1/2/3/4'"},
        {"v 0 0\n", "line 1: a vertex needs 3 coordinates"},
        {"v 0 0 zero\n", "line 1: malformed number 'zero'"},
    };
    for (std::size_t c = 0; c < cases.size(); ++c) {
        const std::string path = dir.File("bad" + std::to_string(c) + ".obj");
        WriteBytes(path, cases[c].text);
        ExpectThrowWithMessage<IoError>([&] { ReadMesh(path); }, path, {cases[c].message});
    }
}

TEST(MeshIoErrors, BadStl) {
    TempDir dir;
    const TriangleMesh cube = Cube();
    const std::string binary = BinaryStl(cube, "binary");
    const std::string ascii = AsciiStl(cube);
    struct Case {
        std::string bytes;
        std::string message;
    };
    const std::vector<Case> cases = {
        {binary.substr(0, 84 + 50 * 5 + 20),
         "truncated binary STL: expected 12 triangles, file ends after 5"},
        {binary + "junk", "4 bytes after the last triangle"},
        {binary.substr(0, 60), "truncated binary STL: 60 bytes"},
        {ascii.substr(0, ascii.rfind("endsolid")),
         "truncated ascii STL: no 'endsolid' after 12 facets"},
        {ascii.substr(0, ascii.find("endloop")), "truncated ascii STL: file ends inside facet 0"},
        {"solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 one 0\n",
         "line 6: malformed number 'one' in facet 0"},
        {"solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
         "vertex 1 1 1\nendloop\nendfacet\nendsolid\n",
         "line 7: expected 'endloop' in facet 0, got 'vertex'"},
        {"solid x\nfacets\n", "expected 'facet' or 'endsolid', got 'facets'"},
    };
    for (std::size_t c = 0; c < cases.size(); ++c) {
        const std::string path = dir.File("bad" + std::to_string(c) + ".stl");
        WriteBytes(path, cases[c].bytes);
        ExpectThrowWithMessage<IoError>([&] { ReadMesh(path); }, path, {cases[c].message});
    }
    const std::string missing = dir.File("missing.stl");
    ExpectThrowWithMessage<IoError>([&] { ReadMesh(missing); }, missing, {"does not exist"});
    const std::string unknown = dir.File("mesh.off");
    ExpectThrowWithMessage<IoError>([&] { ReadMesh(unknown); }, unknown,
                                    {"unsupported mesh extension '.off'"});
}

// Every prefix and many random corruptions of valid files either read or throw a pipewall error.
TEST(MeshIoErrors, DamagedFilesNeverCrash) {
    TempDir dir;
    const TriangleMesh cube = Cube();
    WriteMesh(dir.File("b.ply"), cube);
    WriteBytes(dir.File("a.ply"), PlyMesh("ascii", 4, 2) + kFourVertices + "3 0 1 2\n4 0 1 2 3\n");
    WriteBytes(dir.File("a.stl"), AsciiStl(cube));
    WriteBytes(dir.File("b.stl"), BinaryStl(cube, "solid binary"));
    WriteBytes(dir.File("m.obj"),
               "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 -1/1/1\n");
    std::mt19937 rng(19);
    for (const std::string name : {"b.ply", "a.ply", "a.stl", "b.stl", "m.obj"}) {
        const std::string sample = dir.File(name);
        std::ifstream in(sample, std::ios::binary);
        const std::string bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
        const std::string damaged =
            dir.File("damaged" + std::filesystem::path(sample).extension().string());
        const auto try_read = [&](const std::string& content) {
            WriteBytes(damaged, content);
            try {
                ReadMesh(damaged);
            } catch (const Error&) {
            } catch (const std::exception& e) {
                ADD_FAILURE() << name << ": non-pipewall exception " << e.what();
            }
        };
        // Cutting at about 50 places keeps this fast while hitting header, body and tail.
        const std::size_t step = std::max<std::size_t>(1, bytes.size() / 50);
        for (std::size_t length = 0; length < bytes.size(); length += step) {
            try_read(bytes.substr(0, length));
        }
        for (int trial = 0; trial < 40; ++trial) {
            std::string corrupt = bytes;
            for (int k = 0; k < 3; ++k) corrupt[rng() % corrupt.size()] = static_cast<char>(rng());
            try_read(corrupt);
        }
    }
}

}  // namespace
}  // namespace pipewall
