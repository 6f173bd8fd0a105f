#pragma once

// Temporary directories and PNG read-back for the plot and sweep tests.

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace pipewall::test {

/// A fresh directory under the system temp dir, removed with everything in it on destruction.
class TempDir {
   public:
    explicit TempDir(const std::string& tag) {
        static int counter = 0;
        path_ = std::filesystem::temp_directory_path() /
                ("pipewall_" + tag + "_" + std::to_string(::getpid()) + "_" +
                 std::to_string(counter++));
        std::filesystem::create_directories(path_);
    }
    ~TempDir() {
        std::error_code ignored;
        std::filesystem::remove_all(path_, ignored);
    }
    std::string File(const std::string& name) const { return (path_ / name).string(); }
    std::string path() const { return path_.string(); }
    std::size_t EntryCount() const {
        return static_cast<std::size_t>(
            std::distance(std::filesystem::directory_iterator(path_), {}));
    }

   private:
    std::filesystem::path path_;
};

/// An 8-bit image read back with OpenImageIO.
struct Png {
    int width = 0;
    int height = 0;
    int channels = 0;
    std::vector<std::uint8_t> pixels;

    std::array<int, 3> At(int x, int y) const {
        const std::size_t p = (static_cast<std::size_t>(y) * width + x) * channels;
        return {pixels[p], pixels[p + 1], pixels[p + 2]};
    }
};

inline Png ReadPng(const std::string& path) {
    Png png;
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << OIIO::geterror();
    if (!in) return png;
    EXPECT_EQ(std::string(in->format_name()), "png");
    png.width = in->spec().width;
    png.height = in->spec().height;
    png.channels = in->spec().nchannels;
    png.pixels.resize(static_cast<std::size_t>(png.width) * png.height * png.channels);
    EXPECT_TRUE(in->read_image(0, 0, 0, png.channels, OIIO::TypeDesc::UINT8, png.pixels.data()));
    return png;
}

/// A file's bytes as text.
inline std::string ReadText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

/// An SVG file's text with PLplot's character references decoded: its SVG driver writes each
/// character of a label as one, e.g. "&#x31;" for "1".
inline std::string DecodedSvgText(const std::string& path) {
    const std::string svg = ReadText(path);
    std::string text;
    for (std::size_t k = 0; k < svg.size(); ++k) {
        if (svg.compare(k, 3, "&#x") == 0) {
            const std::size_t end = svg.find(';', k);
            text += static_cast<char>(std::stoi(svg.substr(k + 3, end - k - 3), nullptr, 16));
            k = end;
        } else {
            text += svg[k];
        }
    }
    return text;
}

}  // namespace pipewall::test
