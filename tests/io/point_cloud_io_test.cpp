#include "pipewall/io/point_cloud_io.h"

#include <gtest/gtest.h>
#include <pcl/common/point_tests.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "io_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

using testing::AppendBinary;
using testing::ExpectThrowWithMessage;
using testing::TempDir;
using testing::WriteBytes;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

PointCloud RandomCloud(std::size_t n, bool with_normals, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> coordinate(-500.0f, 500.0f);
    std::normal_distribution<float> direction(0.0f, 1.0f);
    PointCloud cloud;
    for (std::size_t i = 0; i < n; ++i) {
        cloud.points.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
        if (with_normals) {
            cloud.normals.push_back(
                Eigen::Vector3f(direction(rng), direction(rng), direction(rng)).normalized());
        }
    }
    return cloud;
}

void ExpectSameCloud(const PointCloud& expected, const PointCloud& actual) {
    ASSERT_EQ(expected.size(), actual.size());
    ASSERT_EQ(expected.normals.size(), actual.normals.size());
    for (std::size_t i = 0; i < expected.size(); ++i) {
        ASSERT_EQ(expected.points[i], actual.points[i]) << "point " << i;
        if (expected.has_normals()) {
            ASSERT_EQ(expected.normals[i], actual.normals[i]) << "normal " << i;
        }
    }
}

// ---------------------------------------------------------------- round trips

TEST(PointCloudIo, PlyRoundTripIsExact) {
    TempDir dir;
    for (bool normals : {false, true}) {
        const PointCloud cloud = RandomCloud(1000, normals, 7);
        const std::string path = dir.File(normals ? "with_normals.ply" : "plain.ply");
        WritePointCloud(path, cloud);
        ExpectSameCloud(cloud, ReadPointCloud(path));
    }
}

TEST(PointCloudIo, PcdRoundTripIsExact) {
    TempDir dir;
    for (bool normals : {false, true}) {
        const PointCloud cloud = RandomCloud(1000, normals, 8);
        const std::string path = dir.File(normals ? "with_normals.pcd" : "plain.pcd");
        WritePointCloud(path, cloud);
        ExpectSameCloud(cloud, ReadPointCloud(path));
    }
}

TEST(PointCloudIo, WrittenPcdReadsBackThroughPcl) {
    TempDir dir;
    const PointCloud cloud = RandomCloud(200, true, 9);
    const std::string path = dir.File("cloud.pcd");
    WritePointCloud(path, cloud);
    pcl::PointCloud<pcl::PointNormal> loaded;
    // The file has no curvature field, which PCL would report on stderr.
    pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
    ASSERT_EQ(pcl::io::loadPCDFile(path, loaded), 0);
    ASSERT_EQ(loaded.size(), cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        EXPECT_EQ(loaded[i].getVector3fMap(), cloud.points[i]);
        EXPECT_EQ(loaded[i].getNormalVector3fMap(), cloud.normals[i]);
    }
}

TEST(PointCloudIo, WriteLeavesOnlyTheFinishedFile) {
    TempDir dir;
    WritePointCloud(dir.File("a.ply"), RandomCloud(10, false, 1));
    WritePointCloud(dir.File("b.pcd"), RandomCloud(10, false, 1));
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
        names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    EXPECT_EQ(names, (std::vector<std::string>{"a.ply", "b.pcd"}));
}

TEST(PointCloudIo, WriteFailuresNameTheFile) {
    TempDir dir;
    const std::string missing_dir = dir.File("no_such_dir/out.ply");
    ExpectThrowWithMessage<IoError>([&] { WritePointCloud(missing_dir, RandomCloud(3, false, 1)); },
                                    missing_dir, {"cannot create file"});
    const std::string unknown = dir.File("out.las");
    ExpectThrowWithMessage<IoError>([&] { WritePointCloud(unknown, RandomCloud(3, false, 1)); },
                                    unknown, {"unsupported point cloud extension '.las'"});
    PointCloud bad = RandomCloud(3, false, 1);
    bad.normals.resize(2, Eigen::Vector3f::UnitX());
    const std::string mismatched = dir.File("bad.ply");
    ExpectThrowWithMessage<InputError>([&] { WritePointCloud(mismatched, bad); }, mismatched,
                                       {"2 normals for 3 points"});
    EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

// ---------------------------------------------------------------- PLY variants

TEST(PointCloudIo, ReadsAsciiPlyWithAnyPropertyOrderAndExtras) {
    TempDir dir;
    const std::string path = dir.File("ascii.ply");
    WriteBytes(path,
               "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info anything\r\n"
               "element vertex 3\r\nproperty uchar red\r\nproperty double z\r\n"
               "property float nz\r\nproperty float x\r\nproperty int y\r\n"
               "property list uchar int extra\r\nproperty float nx\r\nproperty float ny\r\n"
               "end_header\r\n"
               "255 3.5 1 1.25 -2 2 7 8 0 0\r\n"
               "0 -1e2 0 +4 7 0 1 0\r\n"
               "\r\n"
               "12 0.0 0 0 0 1 5 0 2\r\n");
    const PointCloud cloud = ReadPointCloud(path);
    ASSERT_EQ(cloud.size(), 3u);
    EXPECT_EQ(cloud.points[0], Eigen::Vector3f(1.25f, -2.0f, 3.5f));
    EXPECT_EQ(cloud.points[1], Eigen::Vector3f(4.0f, 7.0f, -100.0f));
    EXPECT_EQ(cloud.points[2], Eigen::Vector3f(0.0f, 0.0f, 0.0f));
    ASSERT_TRUE(cloud.has_normals());
    EXPECT_EQ(cloud.normals[0], Eigen::Vector3f(0, 0, 1));
    EXPECT_EQ(cloud.normals[1], Eigen::Vector3f(1, 0, 0));
    EXPECT_EQ(cloud.normals[2], Eigen::Vector3f(0, 1, 0));  // (0, 2, 0) renormalised
}

// Vertex records: double x, uchar flag, float z, short y, then an ignored int list.
std::string BinaryPly(bool big_endian) {
    std::string bytes =
        std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
        " 1.0\nelement header_stuff 1\nproperty list uchar float values\n"
        "element vertex 2\nproperty double x\nproperty uchar flag\n"
        "property float z\nproperty short y\nproperty list ushort int tags\n"
        "element range_grid 3\nproperty list uchar int vertex_indices\nend_header\n";
    AppendBinary<std::uint8_t>(bytes, 2);
    AppendBinary<float>(bytes, 9.0f, big_endian);
    AppendBinary<float>(bytes, 8.0f, big_endian);
    const double xs[] = {1.5, -2.25};
    const float zs[] = {3.0f, 1e-3f};
    const std::int16_t ys[] = {-7, 300};
    for (int v = 0; v < 2; ++v) {
        AppendBinary<double>(bytes, xs[v], big_endian);
        AppendBinary<std::uint8_t>(bytes, 1);
        AppendBinary<float>(bytes, zs[v], big_endian);
        AppendBinary<std::int16_t>(bytes, ys[v], big_endian);
        AppendBinary<std::uint16_t>(bytes, static_cast<std::uint16_t>(v), big_endian);
        for (int k = 0; k < v; ++k) AppendBinary<std::int32_t>(bytes, 42, big_endian);
    }
    for (int cell = 0; cell < 3; ++cell) {
        AppendBinary<std::uint8_t>(bytes, cell == 1 ? 1 : 0);
        if (cell == 1) AppendBinary<std::int32_t>(bytes, 1, big_endian);
    }
    return bytes;
}

TEST(PointCloudIo, ReadsBinaryPlyInBothByteOrders) {
    TempDir dir;
    for (bool big_endian : {false, true}) {
        const std::string path = dir.File(big_endian ? "be.ply" : "le.ply");
        WriteBytes(path, BinaryPly(big_endian));
        const PointCloud cloud = ReadPointCloud(path);
        ASSERT_EQ(cloud.size(), 2u) << path;
        EXPECT_EQ(cloud.points[0], Eigen::Vector3f(1.5f, -7.0f, 3.0f));
        EXPECT_EQ(cloud.points[1], Eigen::Vector3f(-2.25f, 300.0f, 1e-3f));
        EXPECT_FALSE(cloud.has_normals());
    }
}

TEST(PointCloudIo, ReadsPlyWithNormalUnderscoreNames) {
    TempDir dir;
    const std::string path = dir.File("pcl_style.ply");
    WriteBytes(path,
               "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
               "property float z\nproperty float normal_x\nproperty float normal_y\n"
               "property float normal_z\nproperty float curvature\nend_header\n"
               "1 2 3 0 0 -1 0.5\n");
    const PointCloud cloud = ReadPointCloud(path);
    ASSERT_TRUE(cloud.has_normals());
    EXPECT_EQ(cloud.normals[0], Eigen::Vector3f(0, 0, -1));
}

// ---------------------------------------------------------------- PCD through PCL's writer

pcl::PointCloud<pcl::PointXYZRGBNormal> PclCloud(std::size_t width, std::size_t height,
                                                 unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> coordinate(-2.0f, 2.0f);
    pcl::PointCloud<pcl::PointXYZRGBNormal> cloud(static_cast<std::uint32_t>(width),
                                                  static_cast<std::uint32_t>(height));
    for (auto& p : cloud) {
        p.x = coordinate(rng);
        p.y = coordinate(rng);
        p.z = coordinate(rng);
        const Eigen::Vector3f n =
            Eigen::Vector3f(coordinate(rng), coordinate(rng), 1.0f).normalized();
        p.normal_x = n.x();
        p.normal_y = n.y();
        p.normal_z = n.z();
        p.r = 10;
        p.curvature = 0.5f;
    }
    return cloud;
}

enum class PclEncoding { kAscii, kBinary, kBinaryCompressed };

void SaveWithPcl(const std::string& path, const pcl::PointCloud<pcl::PointXYZRGBNormal>& cloud,
                 PclEncoding encoding) {
    int result = -1;
    switch (encoding) {
        case PclEncoding::kAscii:
            result = pcl::io::savePCDFileASCII(path, cloud);
            break;
        case PclEncoding::kBinary:
            result = pcl::io::savePCDFileBinary(path, cloud);
            break;
        case PclEncoding::kBinaryCompressed:
            result = pcl::io::savePCDFileBinaryCompressed(path, cloud);
            break;
    }
    ASSERT_EQ(result, 0) << path;
}

class PcdEncodingTest : public ::testing::TestWithParam<PclEncoding> {};

TEST_P(PcdEncodingTest, ReadsWhatPclWrote) {
    TempDir dir;
    const auto source = PclCloud(300, 1, 11);
    const std::string path = dir.File("cloud.pcd");
    SaveWithPcl(path, source, GetParam());
    const PointCloud cloud = ReadPointCloud(path);
    ASSERT_EQ(cloud.size(), source.size());
    ASSERT_TRUE(cloud.has_normals());
    // PCL's ascii writer prints 8 significant digits, one short of an exact float.
    const float tolerance = GetParam() == PclEncoding::kAscii ? 1e-6f : 0.0f;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        EXPECT_LE((cloud.points[i] - source[i].getVector3fMap()).cwiseAbs().maxCoeff(), tolerance);
        EXPECT_LE((cloud.normals[i] - source[i].getNormalVector3fMap()).cwiseAbs().maxCoeff(),
                  tolerance + 1e-6f);
    }
}

TEST_P(PcdEncodingTest, DropsNaNPointsOfOrganizedClouds) {
    TempDir dir;
    auto source = PclCloud(8, 6, 12);
    std::mt19937 rng(13);
    std::vector<Eigen::Vector3f> finite;
    for (auto& p : source) {
        if (rng() % 3 == 0) {
            p.x = p.y = p.z = kNaN;
            p.normal_x = p.normal_y = p.normal_z = kNaN;
        } else {
            finite.push_back(p.getVector3fMap());
        }
    }
    const std::string path = dir.File("organized.pcd");
    SaveWithPcl(path, source, GetParam());
    const PointCloud cloud = ReadPointCloud(path);
    ASSERT_EQ(cloud.size(), finite.size());
    for (std::size_t i = 0; i < finite.size(); ++i) {
        EXPECT_LE((cloud.points[i] - finite[i]).cwiseAbs().maxCoeff(), 1e-6f);
    }
}

INSTANTIATE_TEST_SUITE_P(AllEncodings, PcdEncodingTest,
                         ::testing::Values(PclEncoding::kAscii, PclEncoding::kBinary,
                                           PclEncoding::kBinaryCompressed));

// ---------------------------------------------------------------- text clouds

TEST(PointCloudIo, ReadsTextCloudsWithAnySeparator) {
    TempDir dir;
    const std::string xyz = dir.File("a.xyz");
    WriteBytes(xyz, "# exported\n1 2 3\n4\t5\t6   # trailing comment\n\n-7.5e1 8 9\n");
    const PointCloud a = ReadPointCloud(xyz);
    ASSERT_EQ(a.size(), 3u);
    EXPECT_EQ(a.points[2], Eigen::Vector3f(-75.0f, 8.0f, 9.0f));
    EXPECT_FALSE(a.has_normals());

    const std::string csv = dir.File("b.CSV");
    WriteBytes(csv, "x,y,z,nx,ny,nz\r\n1,2,3,0,0,1\r\n4;5;6;0;3;0\r\n");
    const PointCloud b = ReadPointCloud(csv);
    ASSERT_EQ(b.size(), 2u);
    EXPECT_EQ(b.points[1], Eigen::Vector3f(4, 5, 6));
    ASSERT_TRUE(b.has_normals());
    EXPECT_EQ(b.normals[1], Eigen::Vector3f(0, 1, 0));

    const std::string txt = dir.File("c.txt");
    WriteBytes(txt, "0.5, 0.25, 0.125");
    EXPECT_EQ(ReadPointCloud(txt).points[0], Eigen::Vector3f(0.5f, 0.25f, 0.125f));
}

// Survey coordinates kilometres out, where float32 steps are 0.5 mm: text and PLY are parsed in
// double and kept as exact offsets from the first point; a placed cloud round-trips through
// double PLY.
TEST(PointCloudIo, PlacedCloudsKeepKilometreOffsetsExact) {
    TempDir dir;
    WriteBytes(dir.File("far.xyz"), "5000000.125 -2000000.25 300.5\n5000000.375 -2000000.75 301\n");
    const PlacedPointCloud text = ReadPlacedPointCloud(dir.File("far.xyz"));
    EXPECT_EQ(text.origin, Eigen::Vector3d(5000000.125, -2000000.25, 300.5));
    EXPECT_EQ(text.cloud.points[1], Eigen::Vector3f(0.25f, -0.5f, 0.5f));
    WritePlacedPointCloud(dir.File("far.ply"), text);
    const PlacedPointCloud ply = ReadPlacedPointCloud(dir.File("far.ply"));
    EXPECT_EQ(ply.origin, text.origin);
    EXPECT_EQ(ply.cloud.points, text.cloud.points);
    // Without placing, the same file reads as float32: its fraction is gone.
    EXPECT_EQ(ReadPointCloud(dir.File("far.ply")).points[1].x(), float(5000000.375));
    EXPECT_NE(double(ReadPointCloud(dir.File("far.ply")).points[1].x()), 5000000.375);
    EXPECT_THROW(WritePlacedPointCloud(dir.File("far.pcd"), text), IoError);
}

// ---------------------------------------------------------------- real data

std::string RealData(const std::string& relative) {
    return std::string(PIPEWALL_REAL_DATA_DIR) + "/" + relative;
}

TEST(PointCloudIo, ReadsStanfordRangeScanWithRangeGrid) {
    const std::string path = RealData("stanford-bunny-range/bun000.ply");
    ASSERT_TRUE(std::filesystem::exists(path)) << "no real data at " << path;
    // The expected count comes straight from the file's own header.
    std::ifstream in(path);
    std::string line;
    std::size_t header_count = 0;
    const std::string vertex_line = "element vertex ";
    while (std::getline(in, line) && line != "end_header") {
        if (line.rfind(vertex_line, 0) == 0)
            header_count = std::stoul(line.substr(vertex_line.size()));
    }
    ASSERT_GT(header_count, 0u);
    const PointCloud cloud = ReadPointCloud(path);
    EXPECT_EQ(cloud.size(), header_count);
    EXPECT_EQ(cloud.points[0], Eigen::Vector3f(-0.06325f, 0.0359793f, 0.0420873f));
}

TEST(PointCloudIo, RealPcdFilesMatchPclsLoader) {
    std::vector<std::string> files;
    for (const std::string folder : {"pcl-kinect-frames", "gpd-table-mug", "mosd-cylindric"}) {
        const std::string dir = RealData(folder);
        ASSERT_TRUE(std::filesystem::is_directory(dir)) << "no real data at " << dir;
        for (const auto& entry : std::filesystem::directory_iterator(dir)) {
            if (entry.path().extension() == ".pcd") files.push_back(entry.path().string());
        }
    }
    ASSERT_EQ(files.size(), 6u) << "real PCD files under " << PIPEWALL_REAL_DATA_DIR;
    std::sort(files.begin(), files.end());
    // One mosd scene is enough to cover its leading label field.
    files.erase(std::remove_if(files.begin(), files.end(),
                               [](const std::string& f) {
                                   return f.find("mosd-cylindric") != std::string::npos &&
                                          f.find("learn33") == std::string::npos;
                               }),
                files.end());
    for (const std::string& path : files) {
        SCOPED_TRACE(path);
        pcl::PointCloud<pcl::PointXYZ> reference;
        ASSERT_EQ(pcl::io::loadPCDFile(path, reference), 0);
        std::vector<Eigen::Vector3f> finite;
        for (const auto& p : reference) {
            if (pcl::isFinite(p)) finite.push_back(p.getVector3fMap());
        }
        const PointCloud cloud = ReadPointCloud(path);
        ASSERT_EQ(cloud.size(), finite.size());
        for (std::size_t i = 0; i < finite.size(); ++i) {
            ASSERT_EQ(cloud.points[i], finite[i]) << "point " << i;
        }
    }
}

TEST(PointCloudIo, OrganizedPcdKeepsItsGridAsPclsLoaderDoes) {
    const std::string dir = RealData("pcl-kinect-frames");
    std::vector<std::string> files;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
        if (entry.path().extension() == ".pcd") files.push_back(entry.path().string());
    }
    ASSERT_FALSE(files.empty()) << "no real PCD under " << dir;
    for (const std::string& path : files) {
        SCOPED_TRACE(path);
        pcl::PointCloud<pcl::PointXYZ> reference;
        ASSERT_EQ(pcl::io::loadPCDFile(path, reference), 0);
        ASSERT_GT(reference.height, 1u);
        const OrganizedPointCloud cloud = ReadOrganizedPointCloud(path);
        EXPECT_EQ(cloud.width, reference.width);
        EXPECT_EQ(cloud.height, reference.height);
        ASSERT_EQ(cloud.points.size(), reference.size());
        std::size_t missing = 0;
        for (std::size_t i = 0; i < reference.size(); ++i) {
            const Eigen::Vector3f expected = reference[i].getVector3fMap();
            if (!pcl::isFinite(reference[i])) {
                ++missing;
                ASSERT_TRUE(cloud.points[i].array().isNaN().any()) << "pixel " << i;
                continue;
            }
            ASSERT_EQ(cloud.points[i], expected) << "pixel " << i;
        }
        EXPECT_GT(missing, 0u);  // a Kinect frame always has pixels without a return
    }
    // An unorganized cloud keeps its one row; other formats have no grid.
    TempDir tmp;
    const std::string flat = tmp.File("flat.pcd");
    WritePointCloud(flat, RandomCloud(10, false, 3));
    const OrganizedPointCloud row = ReadOrganizedPointCloud(flat);
    EXPECT_EQ(row.width, 10u);
    EXPECT_EQ(row.height, 1u);
    const std::string ply = tmp.File("grid.ply");
    ExpectThrowWithMessage<IoError>([&] { ReadOrganizedPointCloud(ply); }, ply, {"must be a .pcd"});
}

// ---------------------------------------------------------------- bad input

TEST(PointCloudIoErrors, MissingFileAndUnknownExtension) {
    TempDir dir;
    for (const std::string name : {"none.ply", "none.pcd", "none.xyz"}) {
        const std::string path = dir.File(name);
        ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(path); }, path, {"does not exist"});
    }
    const std::string las = dir.File("scan.las");
    WriteBytes(las, "x");
    ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(las); }, las,
                                    {"unsupported point cloud extension '.las'"});
}

std::string PlyHeader(const std::string& format, std::size_t vertices,
                      const std::string& properties =
                          "property float x\nproperty float y\n"
                          "property float z\n") {
    return "ply\nformat " + format + " 1.0\nelement vertex " + std::to_string(vertices) + "\n" +
           properties + "end_header\n";
}

std::string FloatTriples(std::size_t count, float value = 1.0f) {
    std::string bytes;
    for (std::size_t i = 0; i < 3 * count; ++i) AppendBinary<float>(bytes, value);
    return bytes;
}

TEST(PointCloudIoErrors, TruncatedBinaryPly) {
    TempDir dir;
    const std::string path = dir.File("scan.ply");
    // 312 whole vertices and part of the next one.
    WriteBytes(path, PlyHeader("binary_little_endian", 1000) + FloatTriples(312) + "abcd");
    ExpectThrowWithMessage<IoError>(
        [&] { ReadPointCloud(path); }, path,
        {"truncated binary vertex data: expected 1000 vertices, file ends after 312"});
}

TEST(PointCloudIoErrors, TruncatedBinaryPlyInsideListElement) {
    TempDir dir;
    const std::string path = dir.File("grid.ply");
    std::string bytes = PlyHeader("binary_little_endian", 1) + FloatTriples(1);
    bytes.insert(bytes.find("end_header"),
                 "element range_grid 4\nproperty list uchar int vertex_indices\n");
    AppendBinary<std::uint8_t>(bytes, 1);
    AppendBinary<std::int32_t>(bytes, 0);
    AppendBinary<std::uint8_t>(bytes, 3);  // says three ints, holds one
    AppendBinary<std::int32_t>(bytes, 0);
    WriteBytes(path, bytes);
    ExpectThrowWithMessage<IoError>(
        [&] { ReadPointCloud(path); }, path,
        {"truncated binary range_grid data: expected 4 range_grid elements, file ends after 1"});
}

TEST(PointCloudIoErrors, BinaryPlyLongerThanItsHeaderSays) {
    TempDir dir;
    const std::string path = dir.File("scan.ply");
    WriteBytes(path, PlyHeader("binary_little_endian", 2) + FloatTriples(3));
    ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(path); }, path,
                                    {"12 bytes of data after the last element"});
}

TEST(PointCloudIoErrors, AsciiPlyProblems) {
    TempDir dir;
    struct Case {
        std::string body;
        std::size_t vertices;
        std::string message;
    };
    const std::vector<Case> cases = {
        {"1 2 3\n4 5 6\n7 8 9\n", 5,
         "truncated ascii vertex data: expected 5 vertices, file ends after 3"},
        {"1 2 3\n4 5\n", 2, "line 9: vertex 1 has fewer values than its properties"},
        {"1 2 3 4\n", 1, "line 8: vertex 0 has more values than its properties"},
        {"1 2 3\n4 abc 6\n", 2, "line 9: vertex 1: malformed number 'abc'"},
        {"1 2 3\n4 1.5.2 6\n", 2, "malformed number '1.5.2'"},
        {"1 2 3\n4 5 6\n", 1, "line 9: data after the last element"},
    };
    for (std::size_t c = 0; c < cases.size(); ++c) {
        const std::string path = dir.File("case" + std::to_string(c) + ".ply");
        WriteBytes(path, PlyHeader("ascii", cases[c].vertices) + cases[c].body);
        ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(path); }, path, {cases[c].message});
    }
}

TEST(PointCloudIoErrors, MalformedPlyHeaders) {
    TempDir dir;
    const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
    struct Case {
        std::string text;
        std::string message;
    };
    const std::vector<Case> cases = {
        {"solid cube\n", "not a PLY file"},
        {"ply\nformat ascii 1.0\nelement vertex 1\n" + xyz, "no end_header line"},
        {"ply\nelement vertex 1\n" + xyz + "end_header\n", "element before the format line"},
        {"ply\nformat ascii 2.0\nend_header\n", "expected 'format <encoding> 1.0'"},
        {"ply\nformat ascii 1.0\nelement vertex -3\nend_header\n",
         "expected 'element <name> <count>'"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float32 x\nproperty real y\n",
         "header line 5: unknown property type 'real'"},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float "
         "y\nend_header\n1 2\n",
         "vertex element has no 'z' property"},
        {"ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no vertex element"},
        {"ply\nformat ascii 1.0\nbogus line\nend_header\n", "unknown keyword 'bogus'"},
    };
    for (std::size_t c = 0; c < cases.size(); ++c) {
        const std::string path = dir.File("header" + std::to_string(c) + ".ply");
        WriteBytes(path, cases[c].text);
        ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(path); }, path, {cases[c].message});
    }
}

TEST(PointCloudIoErrors, NonFiniteAndEmptyPly) {
    TempDir dir;
    const std::string ascii = dir.File("nan.ply");
    WriteBytes(ascii, PlyHeader("ascii", 3) + "1 2 3\n4 5 6\n7 nan 9\n");
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(ascii); }, ascii,
                                       {"vertex 2 has a non-finite coordinate"});
    const std::string binary = dir.File("inf.ply");
    std::string bytes = PlyHeader("binary_little_endian", 2) + FloatTriples(1);
    AppendBinary<float>(bytes, 1.0f);
    AppendBinary<float>(bytes, std::numeric_limits<float>::infinity());
    AppendBinary<float>(bytes, 1.0f);
    WriteBytes(binary, bytes);
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(binary); }, binary,
                                       {"vertex 1 has a non-finite coordinate"});
    const std::string empty = dir.File("empty.ply");
    WriteBytes(empty, PlyHeader("binary_little_endian", 0));
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(empty); }, empty, {"holds no points"});
    const std::string zero_normal = dir.File("zero_normal.ply");
    WriteBytes(zero_normal, PlyHeader("ascii", 1,
                                      "property float x\nproperty float y\nproperty float z\n"
                                      "property float nx\nproperty float ny\nproperty float nz\n") +
                                "1 2 3 0 0 0\n");
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(zero_normal); }, zero_normal,
                                       {"normal of point 0"});
}

std::string PcdHeader(const std::string& fields, const std::string& sizes, const std::string& types,
                      std::size_t width, std::size_t height, const std::string& data) {
    return "# .PCD v0.7\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " + sizes + "\nTYPE " + types +
           "\nWIDTH " + std::to_string(width) + "\nHEIGHT " + std::to_string(height) +
           "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(width * height) + "\nDATA " +
           data + "\n";
}

TEST(PointCloudIoErrors, TruncatedAndCorruptPcd) {
    TempDir dir;
    const std::string binary = dir.File("short.pcd");
    WriteBytes(binary, PcdHeader("x y z", "4 4 4", "F F F", 100, 1, "binary") + FloatTriples(40));
    ExpectThrowWithMessage<IoError>(
        [&] { ReadPointCloud(binary); }, binary,
        {"truncated binary point data: expected 100 points, file ends after 40"});

    const std::string ascii = dir.File("short_ascii.pcd");
    WriteBytes(ascii, PcdHeader("x y z", "4 4 4", "F F F", 4, 1, "ascii") + "1 2 3\n4 5 6\n");
    ExpectThrowWithMessage<IoError>(
        [&] { ReadPointCloud(ascii); }, ascii,
        {"truncated ascii point data: expected 4 points, file ends after 2"});

    // A real compressed file, cut short and then damaged.
    const std::string good = dir.File("good.pcd");
    SaveWithPcl(good, PclCloud(50, 1, 3), PclEncoding::kBinaryCompressed);
    std::ifstream in(good, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string cut = dir.File("cut.pcd");
    WriteBytes(cut, bytes.substr(0, bytes.size() - 100));
    ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(cut); }, cut,
                                    {"truncated binary_compressed data: expected"});
    const std::size_t data_start = bytes.find("DATA binary_compressed\n") + 23;
    std::string damaged = bytes;
    for (std::size_t i = data_start + 8; i < data_start + 40; ++i) damaged[i] = '\xff';
    const std::string corrupt = dir.File("corrupt.pcd");
    WriteBytes(corrupt, damaged);
    ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(corrupt); }, corrupt,
                                    {"corrupt binary_compressed data"});
}

TEST(PointCloudIoErrors, InconsistentPcdHeaders) {
    TempDir dir;
    struct Case {
        std::string text;
        std::string message;
    };
    const std::vector<Case> cases = {
        {PcdHeader("x y z", "4 4", "F F F", 1, 1, "ascii") + "1 2 3\n",
         "lists 3 FIELDS but 2 SIZE"},
        {PcdHeader("x y intensity", "4 4 4", "F F F", 1, 1, "ascii") + "1 2 3\n", "no 'z' field"},
        {PcdHeader("x y z", "4 4 4", "F F Q", 1, 1, "ascii") + "1 2 3\n", "unsupported TYPE 'Q'"},
        {PcdHeader("x y z", "4 4 4", "F F F", 1, 1, "lzma") + "1 2 3\n",
         "unknown DATA encoding 'lzma'"},
        {"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 3\nDATA "
         "ascii\n",
         "POINTS 3 does not equal WIDTH x HEIGHT = 2 x 1"},
        {"VERSION 0.7\nFIELDS x y z\n", "no DATA line"},
        {PcdHeader("x y z", "4 4 4", "F F F", 2, 1, "ascii") + "1 2 3\n4 five 6\n",
         "line 12: point 1: malformed number 'five'"},
        {PcdHeader("x y z", "4 4 4", "F F F", 1, 1, "ascii") + "1 2 3 4\n",
         "point 0 has more values"},
        {PcdHeader("x y z", "4 4 4", "F F F", 1, 1, "ascii") + "1 2 3\n4 5 6\n",
         "data after the last point"},
    };
    for (std::size_t c = 0; c < cases.size(); ++c) {
        const std::string path = dir.File("header" + std::to_string(c) + ".pcd");
        WriteBytes(path, cases[c].text);
        ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(path); }, path, {cases[c].message});
    }
}

// Issue 13: SIZE x COUNT wrapped around 2^64, so that the record was 4 bytes and y lay 4 bytes
// before it, in the header; the reader took its coordinates from there.
TEST(PointCloudIoErrors, PcdRecordSizesThatOverflowAreABadHeader) {
    TempDir dir;
    const std::string wrapped = dir.File("wrapped.pcd");
    std::string bytes =
        "VERSION 0.7\nFIELDS x a y z\nSIZE 4 8 4 4\nTYPE F F F F\n"
        "COUNT 1 2305843009213693951 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n";
    AppendBinary(bytes, 1.0f);
    AppendBinary(bytes, 2.0f);
    WriteBytes(wrapped, bytes);
    ExpectThrowWithMessage<IoError>(
        [&] { ReadPointCloud(wrapped); }, wrapped,
        {"field 'a': SIZE 8 x COUNT 2305843009213693951 makes a point record over 1048576 bytes",
         "bad header"});

    // The same limit holds for the sum of fields that are each small enough.
    const std::string many = dir.File("many.pcd");
    WriteBytes(many,
               "VERSION 0.7\nFIELDS x a b y z\nSIZE 4 8 8 4 4\nTYPE F F F F F\n"
               "COUNT 1 100000 100000 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 0\n");
    ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(many); }, many,
                                    {"field 'b': SIZE 8 x COUNT 100000", "bad header"});

    const std::string huge_grid = dir.File("huge_grid.pcd");
    WriteBytes(huge_grid,
               "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4294967296\n"
               "HEIGHT 4294967296\nDATA ascii\n");
    ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(huge_grid); }, huge_grid,
                                    {"WIDTH x HEIGHT overflows, got 4294967296 x 4294967296"});
}

TEST(PointCloudIoErrors, NonFiniteAndEmptyPcd) {
    TempDir dir;
    // Height 1: a NaN is not a missing return of an organized grid but bad data.
    const std::string unorganized = dir.File("nan.pcd");
    WriteBytes(unorganized,
               PcdHeader("x y z", "4 4 4", "F F F", 2, 1, "ascii") + "1 2 3\nnan 0 0\n");
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(unorganized); }, unorganized,
                                       {"point 1 has a non-finite coordinate"});
    const std::string all_nan = dir.File("all_nan.pcd");
    WriteBytes(all_nan,
               PcdHeader("x y z", "4 4 4", "F F F", 1, 2, "ascii") + "nan nan nan\nnan 0 0\n");
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(all_nan); }, all_nan,
                                       {"holds no points"});
    const std::string empty = dir.File("empty.pcd");
    WriteBytes(empty, PcdHeader("x y z", "4 4 4", "F F F", 0, 1, "binary"));
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(empty); }, empty, {"holds no points"});
}

TEST(PointCloudIoErrors, BadTextClouds) {
    TempDir dir;
    struct Case {
        std::string text;
        std::string message;
    };
    const std::vector<Case> cases = {
        {"1 2 3\n4 5 6\n7 8 x\n", "line 3: malformed number 'x'"},
        {"x y z\nu v w\n", "line 2: malformed number 'u'"},
        {"1 2 3\n4 5 6 7\n", "line 2: expected 3 or 6 numbers, got 4"},
        {"1 2 3\n4 5 6 0 0 1\n", "line 2: 6 numbers, but earlier lines have 3"},
    };
    for (std::size_t c = 0; c < cases.size(); ++c) {
        const std::string path = dir.File("bad" + std::to_string(c) + ".xyz");
        WriteBytes(path, cases[c].text);
        ExpectThrowWithMessage<IoError>([&] { ReadPointCloud(path); }, path, {cases[c].message});
    }
    const std::string nan = dir.File("nan.csv");
    WriteBytes(nan, "1,2,3\ninf,2,3\n");
    ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(nan); }, nan,
                                       {"point 1 has a non-finite coordinate"});
    for (const std::string text : {"", "# only a comment\n\n", "x y z\n"}) {
        const std::string empty = dir.File("empty.txt");
        WriteBytes(empty, text);
        ExpectThrowWithMessage<InputError>([&] { ReadPointCloud(empty); }, empty,
                                           {"holds no points"});
    }
}

// Every prefix and many random corruptions of valid files either read or throw a pipewall
// error: no crash, no other exception (run under ASan to also rule out out-of-bounds reads).
TEST(PointCloudIoErrors, DamagedFilesNeverCrash) {
    TempDir dir;
    std::vector<std::string> samples;
    const PointCloud cloud = RandomCloud(6, true, 4);
    for (const std::string name : {"s.ply", "s.pcd"}) {
        WritePointCloud(dir.File(name), cloud);
        samples.push_back(dir.File(name));
    }
    const auto pcl_cloud = PclCloud(3, 2, 5);
    SaveWithPcl(dir.File("a.pcd"), pcl_cloud, PclEncoding::kAscii);
    SaveWithPcl(dir.File("c.pcd"), pcl_cloud, PclEncoding::kBinaryCompressed);
    samples.push_back(dir.File("a.pcd"));
    samples.push_back(dir.File("c.pcd"));
    WriteBytes(dir.File("a.ply"), PlyHeader("ascii", 2) + "1 2 3\n4 5 6\n");
    WriteBytes(dir.File("be.ply"), BinaryPly(true));
    WriteBytes(dir.File("t.csv"), "x,y,z\n1,2,3\n4,5,6\n");
    for (const std::string name : {"a.ply", "be.ply", "t.csv"}) samples.push_back(dir.File(name));

    std::mt19937 rng(17);
    for (const std::string& sample : samples) {
        std::ifstream in(sample, std::ios::binary);
        const std::string bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
        const std::string damaged =
            dir.File("damaged" + std::filesystem::path(sample).extension().string());
        const auto try_read = [&](const std::string& content) {
            WriteBytes(damaged, content);
            try {
                ReadPointCloud(damaged);
            } catch (const Error&) {
            } catch (const std::exception& e) {
                ADD_FAILURE() << sample << ": non-pipewall exception " << e.what();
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
