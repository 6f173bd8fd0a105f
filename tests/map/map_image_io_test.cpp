#include "pipewall/map/map_image_io.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <stdexcept>
#include <string>

#include "pipewall/error.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

class TempDir {
   public:
    TempDir() {
        static int counter = 0;
        path_ = fs::temp_directory_path() / ("pipewall_map_test_" + std::to_string(::getpid()) +
                                             "_" + std::to_string(counter++));
        fs::create_directories(path_);
    }
    ~TempDir() {
        std::error_code ignored;
        fs::remove_all(path_, ignored);
    }
    std::string File(const std::string& name) const { return (path_ / name).string(); }
    std::size_t EntryCount() const {
        return static_cast<std::size_t>(std::distance(fs::directory_iterator(path_), {}));
    }

   private:
    fs::path path_;
};

ThicknessMap FullMap() {
    // x_start and dx that a float attribute or a %g string would not carry exactly.
    ThicknessMap m = ThicknessMap::Empty(MapGrid{0.1 + 0.2, 1.0 / 3.0, 7, 12}, true);
    for (std::size_t p = 0; p < m.grid.size(); ++p) {
        m.thickness[p] = 10.0f + 0.001f * static_cast<float>(p * p) / 7.0f;
        m.inner_radius[p] = 90.0f + std::sin(static_cast<float>(p));
        m.outer_radius[p] = m.inner_radius[p] + m.thickness[p];
        m.filled[p] = p % 5 == 0;
    }
    m.thickness[3] = NAN;
    m.outer_radius[4] = NAN;
    m.hole_mask.assign(m.grid.size(), 0);
    m.hole_mask[3] = 1;
    m.normal_thickness.resize(m.grid.size());
    m.sigma.resize(m.grid.size());
    m.provenance.resize(m.grid.size());
    for (std::size_t p = 0; p < m.grid.size(); ++p) {
        m.normal_thickness[p] = m.thickness[p] * (1.0f - 0.001f * static_cast<float>(p % 4));
        m.sigma[p] = 0.01f + 0.0001f * static_cast<float>(p);
        m.provenance[p] = static_cast<std::uint8_t>(p % 4);
    }
    m.metadata = {{"units", "mm"},
                  {"mode", "embree"},
                  {"config_hash", "abc123"},
                  {"frame", "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"}};
    return m;
}

void ExpectSameLayer(const std::vector<float>& a, const std::vector<float>& b) {
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t p = 0; p < a.size(); ++p) {
        if (std::isnan(a[p])) {
            EXPECT_TRUE(std::isnan(b[p])) << p;
        } else {
            EXPECT_EQ(a[p], b[p]) << p;  // float32 stored as float32: bit-exact
        }
    }
}

TEST(ThicknessExr, RoundTripIsExact) {
    TempDir dir;
    const ThicknessMap m = FullMap();
    const std::string path = dir.File("map.exr");
    WriteThicknessExr(path, m);
    EXPECT_EQ(dir.EntryCount(), 1u);  // no temporary left behind
    const ThicknessMap r = ReadThicknessExr(path);
    EXPECT_EQ(r.grid.x_start, m.grid.x_start);
    EXPECT_EQ(r.grid.dx, m.grid.dx);
    EXPECT_EQ(r.grid.n_x, m.grid.n_x);
    EXPECT_EQ(r.grid.n_theta, m.grid.n_theta);
    ExpectSameLayer(m.thickness, r.thickness);
    ExpectSameLayer(m.inner_radius, r.inner_radius);
    ExpectSameLayer(m.outer_radius, r.outer_radius);
    EXPECT_EQ(m.filled, r.filled);
    EXPECT_EQ(m.hole_mask, r.hole_mask);
    ExpectSameLayer(m.normal_thickness, r.normal_thickness);
    ExpectSameLayer(m.sigma, r.sigma);
    EXPECT_EQ(m.provenance, r.provenance);
    EXPECT_EQ(m.metadata, r.metadata);
}

// The image as OpenImageIO reads it: its spec and each channel's values by name.
struct OiioImage {
    OIIO::ImageSpec spec;
    std::map<std::string, std::vector<float>> channels;
};

OiioImage ReadWithOiio(const std::string& path) {
    OiioImage image;
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << OIIO::geterror();
    if (!in) return image;
    image.spec = in->spec();
    const int nch = image.spec.nchannels;
    std::vector<float> pixels(std::size_t(image.spec.width) * image.spec.height * nch);
    EXPECT_TRUE(in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, pixels.data()));
    for (int c = 0; c < nch; ++c) {
        std::vector<float>& layer = image.channels[image.spec.channelnames[c]];
        for (std::size_t p = c; p < pixels.size(); p += nch) layer.push_back(pixels[p]);
    }
    return image;
}

std::vector<float> AsFloats(const std::vector<std::uint8_t>& layer) {
    return std::vector<float>(layer.begin(), layer.end());
}

// tests/data/maps/oiio_run_thickness.exr: a run's map from the OpenImageIO-based writer (ZIP, as
// it compressed then), which every map written before the OpenEXR writer is.
TEST(ThicknessExr, AMapWrittenThroughOpenImageIOReadsAsOpenImageIOReadsIt) {
    const std::string path = std::string(PIPEWALL_TEST_DATA_DIR) + "/maps/oiio_run_thickness.exr";
    const ThicknessMap map = ReadThicknessExr(path);
    EXPECT_EQ(map.grid.x_start, 2.0114164943806827);
    EXPECT_EQ(map.grid.dx, 3.0);
    EXPECT_EQ(map.grid.n_theta, 30);
    EXPECT_EQ(map.grid.n_x, 13);
    EXPECT_EQ(map.metadata.at("units"), "mm");
    EXPECT_EQ(map.metadata.at("mode"), "embree");
    EXPECT_EQ(map.metadata.at("version"), "0.1.0");
    EXPECT_EQ(map.metadata.at("config_hash"), "e23129d3d747a71f");
    EXPECT_EQ(map.metadata.at("frame_fit_residual_mm"), "0.050279");
    EXPECT_EQ(
        map.metadata.count("x_start") + map.metadata.count("dx") + map.metadata.count("n_theta"),
        0u);
    EXPECT_EQ(map.metadata.size(), 11u);  // the file's 14 pipewall: attributes less the grid's
    // Pixel (0, 0) and (9, 3) as oiiotool --dumpdata prints them.
    EXPECT_FLOAT_EQ(map.thickness[0], 12.000823975f);
    EXPECT_FLOAT_EQ(map.inner_radius[0], 263.018249512f);
    EXPECT_FLOAT_EQ(map.sigma[0], 0.044238113f);
    EXPECT_EQ(map.provenance[0], 1);
    EXPECT_TRUE(std::isnan(map.thickness[3 * 30 + 9]));
    EXPECT_FLOAT_EQ(map.outer_radius[3 * 30 + 9], 274.974822998f);
    EXPECT_EQ(map.provenance[3 * 30 + 9], 0);
    EXPECT_TRUE(map.hole_mask.empty());  // the file has no such channel

    const OiioImage oiio = ReadWithOiio(path);
    ASSERT_EQ(oiio.channels.size(), 7u);
    ExpectSameLayer(oiio.channels.at("thickness"), map.thickness);
    ExpectSameLayer(oiio.channels.at("inner_radius"), map.inner_radius);
    ExpectSameLayer(oiio.channels.at("outer_radius"), map.outer_radius);
    ExpectSameLayer(oiio.channels.at("normal_thickness"), map.normal_thickness);
    ExpectSameLayer(oiio.channels.at("sigma"), map.sigma);
    ExpectSameLayer(oiio.channels.at("filled"), AsFloats(map.filled));
    ExpectSameLayer(oiio.channels.at("provenance"), AsFloats(map.provenance));
}

// The other way: OpenImageIO, which wrote every older map, reads a map written now as it wrote
// them: FLOAT channels of the same names, the same windows and string attributes, PIZ.
TEST(ThicknessExr, OpenImageIOReadsAWrittenMapAsItWroteMaps) {
    TempDir dir;
    const ThicknessMap m = FullMap();
    const std::string path = dir.File("map.exr");
    WriteThicknessExr(path, m);
    const OiioImage oiio = ReadWithOiio(path);
    const OIIO::ImageSpec& spec = oiio.spec;
    EXPECT_EQ(spec.width, m.grid.n_theta);
    EXPECT_EQ(spec.height, m.grid.n_x);
    EXPECT_EQ(spec.x, 0);
    EXPECT_EQ(spec.y, 0);
    EXPECT_EQ(spec.full_x, 0);
    EXPECT_EQ(spec.full_y, 0);
    EXPECT_EQ(spec.full_width, spec.width);
    EXPECT_EQ(spec.full_height, spec.height);
    EXPECT_EQ(spec.format, OIIO::TypeDesc::FLOAT);
    EXPECT_EQ(spec.get_string_attribute("compression"), "piz");
    EXPECT_EQ(spec.get_string_attribute("pipewall:x_start"), "0.30000000000000004");
    EXPECT_EQ(spec.get_string_attribute("pipewall:dx"), "0.33333333333333331");
    EXPECT_EQ(spec.get_string_attribute("pipewall:n_theta"), "12");
    EXPECT_EQ(spec.get_string_attribute("pipewall:units"), "mm");
    EXPECT_EQ(spec.get_string_attribute("pipewall:mode"), "embree");
    EXPECT_EQ(spec.get_string_attribute("pipewall:frame"), m.metadata.at("frame"));
    EXPECT_EQ(spec.get_string_attribute("DateTime").size(), 19u);  // "YYYY:MM:DD hh:mm:ss"
    ASSERT_EQ(oiio.channels.size(), 8u);
    ExpectSameLayer(oiio.channels.at("thickness"), m.thickness);
    ExpectSameLayer(oiio.channels.at("inner_radius"), m.inner_radius);
    ExpectSameLayer(oiio.channels.at("outer_radius"), m.outer_radius);
    ExpectSameLayer(oiio.channels.at("normal_thickness"), m.normal_thickness);
    ExpectSameLayer(oiio.channels.at("sigma"), m.sigma);
    ExpectSameLayer(oiio.channels.at("filled"), AsFloats(m.filled));
    ExpectSameLayer(oiio.channels.at("hole_mask"), AsFloats(m.hole_mask));
    ExpectSameLayer(oiio.channels.at("provenance"), AsFloats(m.provenance));
}

TEST(ThicknessExr, ProvenanceBeyondTheCodesIsRefused) {
    TempDir dir;
    ThicknessMap m = FullMap();
    m.provenance[2] = 4;
    EXPECT_THROW(WriteThicknessExr(dir.File("map.exr"), m), InputError);
    EXPECT_EQ(dir.EntryCount(), 0u);
}

TEST(ThicknessExr, ThicknessOnlyMapKeepsAbsentLayersEmpty) {
    TempDir dir;
    ThicknessMap m;
    m.grid = MapGrid{-5.0, 0.5, 3, 4};
    m.thickness = {1, 2, 3, 4, 5, 6, NAN, 8, 9, 10, 11, 12};
    const std::string path = dir.File("thin.exr");
    WriteThicknessExr(path, m);
    const ThicknessMap r = ReadThicknessExr(path);
    ExpectSameLayer(m.thickness, r.thickness);
    EXPECT_TRUE(r.inner_radius.empty());
    EXPECT_TRUE(r.outer_radius.empty());
    EXPECT_TRUE(r.filled.empty());
    EXPECT_TRUE(r.hole_mask.empty());
    EXPECT_EQ(r.metadata.at("units"), "mm");  // always written
}

void ExpectIoErrorNaming(const std::string& path, const std::string& also) {
    try {
        ReadThicknessExr(path);
        FAIL() << "no throw for " << path;
    } catch (const IoError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(path), std::string::npos) << what;
        EXPECT_NE(what.find(also), std::string::npos) << what;
    }
}

TEST(ThicknessExr, MissingTruncatedAndCorruptFilesAreIoErrors) {
    TempDir dir;
    ExpectIoErrorNaming(dir.File("absent.exr"), "absent.exr");

    const std::string good = dir.File("good.exr");
    ThicknessMap big = ThicknessMap::Empty(MapGrid{0.0, 0.5, 200, 360}, true);
    for (std::size_t p = 0; p < big.grid.size(); ++p) {
        big.thickness[p] = std::sin(0.37f * p);  // incompressible enough for a real truncation
        big.inner_radius[p] = std::cos(0.11f * p);
    }
    WriteThicknessExr(good, big);
    std::ifstream in(good, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 10000u);

    const std::string truncated = dir.File("truncated.exr");
    std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    ExpectIoErrorNaming(truncated, "truncated.exr");

    const std::string corrupt = dir.File("corrupt.exr");
    std::ofstream(corrupt, std::ios::binary) << std::string(4096, '\x5a');
    ExpectIoErrorNaming(corrupt, "corrupt.exr");
}

// Found by fuzzing the map reader: OpenEXR allocated a string attribute at the 1.8 GB its header
// claimed, in a 1 KB file.
TEST(ThicknessExr, AHeaderAttributeLargerThanTheFileIsRefusedBeforeOpenExrReadsIt) {
    TempDir dir;
    const std::string path = dir.File("claims.exr");
    std::string bytes = std::string("\x76\x2f\x31\x01\x02", 5) + std::string(3, '\0') + "capDate" +
                        '\0' + "string" + '\0';
    const std::int32_t size = 0x6E7A4E09;
    bytes.append(reinterpret_cast<const char*>(&size), 4);
    bytes += "2026:12:13";
    std::ofstream(path, std::ios::binary) << bytes;
    try {
        ReadThicknessExr(path);
        ADD_FAILURE() << "read";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(
                      "EXR header attribute 'capDate' claims 1853509129 bytes, got a file of 37"),
                  std::string::npos)
            << e.what();
    }
}

TEST(ThicknessExr, ForeignExrLacksGridOrThickness) {
    TempDir dir;
    const auto write = [](const std::string& path, const std::vector<std::string>& channels,
                          bool with_grid) {
        OIIO::ImageSpec spec(4, 2, static_cast<int>(channels.size()), OIIO::TypeDesc::FLOAT);
        spec.channelnames = channels;
        if (with_grid) {
            spec.attribute("pipewall:x_start", "0");
            spec.attribute("pipewall:dx", "1");
            spec.attribute("pipewall:n_theta", "4");
        }
        std::vector<float> pixels(8 * channels.size(), 1.0f);
        auto out = OIIO::ImageOutput::create(path);
        ASSERT_TRUE(out && out->open(path, spec) &&
                    out->write_image(OIIO::TypeDesc::FLOAT, pixels.data()) && out->close());
    };
    const std::string no_grid = dir.File("no_grid.exr");
    write(no_grid, {"thickness"}, false);
    ExpectIoErrorNaming(no_grid, "pipewall:x_start");
    const std::string no_thickness = dir.File("no_thickness.exr");
    write(no_thickness, {"R", "G", "B"}, true);
    ExpectIoErrorNaming(no_thickness, "thickness");
}

// Issue 13: the reader allocated width x height x channels as the header said. This header says
// 10^7 x 1000 pixels (270 GB to read) in a file of a few hundred KB.
TEST(ThicknessExr, AHeaderClaimingMoreThanTheMemoryLimitIsRefusedBeforeAllocating) {
    TempDir dir;
    const std::string path = dir.File("hostile.exr");
    constexpr int kWidth = 10'000'000;
    OIIO::ImageSpec spec(kWidth, 1, 1, OIIO::TypeDesc::FLOAT);
    spec.channelnames = {"thickness"};
    spec.attribute("compression", "zip");
    spec.attribute("pipewall:x_start", "0");
    spec.attribute("pipewall:dx", "1");
    spec.attribute("pipewall:n_theta", std::to_string(kWidth));
    {
        std::vector<float> pixels(kWidth, 1.0f);
        auto out = OIIO::ImageOutput::create(path);
        ASSERT_TRUE(out && out->open(path, spec) &&
                    out->write_image(OIIO::TypeDesc::FLOAT, pixels.data()) && out->close());
    }
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    in.close();
    // dataWindow is a box2i: name, type, a 4-byte size, then xMin yMin xMax yMax.
    const std::string window = std::string("dataWindow") + '\0' + "box2i" + '\0';
    const std::size_t at = bytes.find(window);
    ASSERT_NE(at, std::string::npos);
    const std::int32_t y_max = 999;
    std::memcpy(&bytes[at + window.size() + 4 + 12], &y_max, sizeof y_max);
    std::ofstream(path, std::ios::binary) << bytes;
    try {
        ReadThicknessExr(path);
        ADD_FAILURE() << "read";
    } catch (const IoError& e) {
        // Refused from the header alone: OpenEXR sizes its line buffers from the data window.
        const std::string what = e.what();
        EXPECT_EQ(what.rfind(path + ": the EXR header's data window is 10000000 x 1000 pixels of 1 "
                                    "channels, about 37.3 GiB, not a map within the memory limit of ",
                             0),
                  0u)
            << what;
    }
    // Within the header check's bound (4 bytes a channel) but not the reader's, which counts the
    // map's layers too: refused before the pixels are allocated.
    try {
        ReadThicknessExr(path, 40.0);
        ADD_FAILURE() << "read";
    } catch (const IoError& e) {
        const std::string what = e.what();
        EXPECT_EQ(what.rfind(path + ": a map of 10000000 x 1000 pixels and 1 channels needs about "
                                    "251 GiB to read, above the memory limit of 40 GiB",
                             0),
                  0u)
            << what;
        EXPECT_NE(what.find(", got that size from the file's header"), std::string::npos) << what;
    }
    // The same limit, given explicitly, refuses an ordinary map.
    const std::string small = dir.File("small.exr");
    WriteThicknessExr(small, FullMap());
    EXPECT_THROW(ReadThicknessExr(small, 1e-6), IoError);
    EXPECT_NO_THROW(ReadThicknessExr(small, 1.0));
}

// A small map's bytes as written, and where its "channels" attribute's size field sits.
struct WrittenMap {
    std::string bytes;
    std::size_t size_at = 0;  ///< offset of the attribute's int32 size
    std::int32_t size = 0;    ///< the channel list's stated size

    explicit WrittenMap(const std::string& path) {
        ThicknessMap map = ThicknessMap::Empty(MapGrid{0.0, 1.0, 4, 8}, false);
        map.thickness.assign(map.grid.size(), 10.0f);
        WriteThicknessExr(path, map);
        std::ifstream in(path, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        const std::string channels = std::string("channels") + '\0' + "chlist" + '\0';
        const std::size_t at = bytes.find(channels);
        if (at == std::string::npos) throw std::runtime_error(path + ": no channel list");
        size_at = at + channels.size();
        std::memcpy(&size, &bytes[size_at], sizeof size);
    }
    std::string List() const { return bytes.substr(size_at + 4, size); }
};

void ExpectShortListRefused(const std::string& path, const std::string& attribute,
                            std::int32_t short_size) {
    try {
        ReadThicknessExr(path);
        ADD_FAILURE() << "read";
    } catch (const IoError& e) {
        EXPECT_EQ(std::string(e.what()), path + ": EXR header attribute '" + attribute +
                                             "' states " + std::to_string(short_size) +
                                             " bytes, but its channel list has no end within them")
            << e.what();
    }
}

// Found by fuzzing the map reader: OpenEXR reads a channel list up to its closing \0, whatever
// size the attribute states; one stated a byte short hid the data window behind it from the
// header check, and OpenEXR sized its buffers from that window (2.16 GB).
TEST(ThicknessExr, AChannelListEndingElsewhereThanItsSizeIsRefused) {
    TempDir dir;
    const std::string path = dir.File("short_list.exr");
    WrittenMap written(path);
    ASSERT_EQ(written.List().back(), '\0');  // the list's own end
    const std::int32_t short_size = written.size - 1;
    std::memcpy(&written.bytes[written.size_at], &short_size, sizeof short_size);
    std::ofstream(path, std::ios::binary) << written.bytes;
    ExpectShortListRefused(path, "channels", short_size);
}

// Found by fuzzing the map reader: a second channel list, under another name, stated a byte short
// (a 1.7 KB file); OpenEXR read past it into a string attribute it then sized at 1.85 GB.
TEST(ThicknessExr, AnyChannelListEndingElsewhereThanItsSizeIsRefused) {
    TempDir dir;
    const std::string path = dir.File("second_list.exr");
    WrittenMap written(path);
    // A copy of the list, one byte short by its stated size, as an attribute "extra" before it.
    std::string extra = std::string("extra") + '\0' + "chlist" + '\0';
    const std::int32_t short_size = written.size - 1;
    extra.append(reinterpret_cast<const char*>(&short_size), sizeof short_size);
    extra += written.List();
    const std::size_t attribute_at =
        written.size_at - std::string("channels").size() - 1 - std::string("chlist").size() - 1;
    written.bytes.insert(attribute_at, extra);
    std::ofstream(path, std::ios::binary) << written.bytes;
    ExpectShortListRefused(path, "extra", short_size);
}

TEST(ThicknessExr, UnwritablePathIsIoErrorNamingFile) {
    TempDir dir;
    const std::string path = dir.File("missing_dir/map.exr");
    try {
        WriteThicknessExr(path, FullMap());
        FAIL() << "no throw";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
}

struct Png {
    int width = 0;
    int height = 0;
    int channels = 0;
    std::vector<std::uint8_t> pixels;
    std::size_t Count(std::uint8_t r, std::uint8_t g, std::uint8_t b) const {
        std::size_t n = 0;
        for (std::size_t p = 0; p + 2 < pixels.size(); p += 3) {
            n += pixels[p] == r && pixels[p + 1] == g && pixels[p + 2] == b;
        }
        return n;
    }
};

Png ReadPng(const std::string& path) {
    Png png;
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << OIIO::geterror();
    if (!in) return png;
    png.width = in->spec().width;
    png.height = in->spec().height;
    png.channels = in->spec().nchannels;
    png.pixels.resize(static_cast<std::size_t>(png.width) * png.height * png.channels);
    EXPECT_TRUE(in->read_image(0, 0, 0, png.channels, OIIO::TypeDesc::UINT8, png.pixels.data()));
    return png;
}

TEST(MapPng, SmallMapIsMagnifiedWithGreyNoData) {
    TempDir dir;
    const MapGrid grid{0.0, 1.0, 20, 50};
    std::vector<float> values(grid.size());
    for (std::size_t p = 0; p < values.size(); ++p) values[p] = 8.0f + 0.01f * p;
    for (int j = 10; j < 15; ++j) values[grid.Index(5, j)] = NAN;  // 5 no-data pixels
    std::vector<std::uint8_t> filled(grid.size(), 0);
    filled[grid.Index(10, 10)] = 1;
    const std::string path = dir.File("map.png");
    WriteMapPng(path, grid, values, filled, MapImageOptions{});
    EXPECT_EQ(dir.EntryCount(), 1u);
    const Png png = ReadPng(path);
    EXPECT_EQ(png.channels, 3);
    // θ runs up: 50 columns are magnified 20 times to 1000 px, the 20 rows (x, across) to
    // 400 px, plus axes and the colour bar panel on the right.
    EXPECT_GT(png.width, 400 + 60);
    EXPECT_LT(png.width, 1000);
    EXPECT_GT(png.height, 1000);
    EXPECT_LT(png.height, 1200);
    // 5 NaN map pixels of 20 x 20 screen pixels each, plus the "no data" legend swatch.
    EXPECT_GE(png.Count(0x80, 0x80, 0x80), 5u * 400u);
}

TEST(MapPng, LargeMapIsDownsampledToAbout1000Pixels) {
    TempDir dir;
    const MapGrid grid{0.0, 0.5, 300, 4000};
    std::vector<float> values(grid.size());
    for (std::size_t p = 0; p < values.size(); ++p) values[p] = std::sin(0.001f * p);
    const std::string path = dir.File("big.png");
    MapImageOptions options;
    options.diverging = true;
    options.label = "B - A [mm]";
    WriteMapPng(path, grid, values, {}, options);
    const Png png = ReadPng(path);
    // 4000 columns shown on 1000 px up, 300 rows on the narrowest map (333 px) across.
    EXPECT_GT(png.height, 1000);
    EXPECT_LT(png.height, 1200);
    EXPECT_GT(png.width, 333 + 60);
    EXPECT_LT(png.width, 700);
}

TEST(MapPng, RejectsMismatchedSizesAndBadRange) {
    TempDir dir;
    const MapGrid grid{0.0, 1.0, 2, 2};
    EXPECT_THROW(WriteMapPng(dir.File("a.png"), grid, {1, 2, 3}, {}, {}), InputError);
    MapImageOptions options;
    options.value_min = 5;
    options.value_max = 1;
    EXPECT_THROW(WriteMapPng(dir.File("b.png"), grid, {1, 2, 3, 4}, {}, options), ConfigError);
    EXPECT_EQ(dir.EntryCount(), 0u);
}

}  // namespace
}  // namespace pipewall
