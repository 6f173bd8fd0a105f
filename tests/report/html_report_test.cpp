#include "pipewall/report/html_report.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>

#include "pipewall/error.h"
#include "pipewall/plot/figure.h"
#include "pipewall/version.h"
#include "plot/plot_test_support.h"

namespace pipewall {
namespace {

using test::Png;
using test::ReadPng;
using test::TempDir;

// A 60 mm × 360° wall of 8 mm (inner radius 100 mm) with one pit on the outer wall, 2 mm deep
// over x 25-30 mm, θ 100-120°, a no-data patch and a hole-filled patch.
ThicknessMap PittedMap() {
    ThicknessMap map = ThicknessMap::Empty(MapGrid{0.25, 0.5, 120, 360}, true);
    map.normal_thickness.resize(map.grid.size());
    for (int i = 0; i < map.grid.n_x; ++i) {
        for (int j = 0; j < map.grid.n_theta; ++j) {
            const std::size_t p = map.grid.Index(i, j);
            const bool pit = i >= 50 && i < 60 && j >= 100 && j < 120;
            map.inner_radius[p] = 100.0f;
            map.outer_radius[p] = pit ? 106.0f : 108.0f;
            map.thickness[p] = map.outer_radius[p] - map.inner_radius[p];
            if (i >= 90 && i < 100 && j >= 200 && j < 230) {
                map.thickness[p] = map.inner_radius[p] = map.outer_radius[p] = NAN;
            }
            if (i >= 10 && i < 20 && j >= 300 && j < 320) map.filled[p] = 1;
            map.normal_thickness[p] = map.thickness[p] - 0.05f;
        }
    }
    return map;
}

ReportInputs InputsFor(const ThicknessMap& map) {
    ReportInputs inputs;
    inputs.title = "Scan <script>alert(1)</script> & co";
    inputs.metal_loss = AnalyseMetalLoss(map);
    PixelProvenance provenance;
    provenance.measured = 42000;
    provenance.hole_filled = 200;
    provenance.no_data = 300;
    provenance.outside_coverage = 700;
    provenance.note = "counted <here>";
    inputs.provenance = provenance;
    inputs.summary_json = R"({"seconds_total": 1.5, "warnings": ["frame <tilted>"]})";
    inputs.config_json = R"({"map": {"dx": 0.5}, "note": "</pre><script>x()</script>"})";
    return inputs;
}

std::string DecodeBase64(const std::string& text) {
    std::string out;
    std::uint32_t bits = 0;
    int count = 0;
    for (const char c : text) {
        int v = -1;
        if (c >= 'A' && c <= 'Z') v = c - 'A';
        if (c >= 'a' && c <= 'z') v = c - 'a' + 26;
        if (c >= '0' && c <= '9') v = c - '0' + 52;
        if (c == '+') v = 62;
        if (c == '/') v = 63;
        if (v < 0) continue;  // '=' padding
        bits = (bits << 6) | static_cast<std::uint32_t>(v);
        count += 6;
        if (count >= 8) {
            count -= 8;
            out += static_cast<char>((bits >> count) & 0xff);
        }
    }
    return out;
}

TEST(HtmlReport, IsOneEscapedPageWithItsFiguresEmbedded) {
    const ThicknessMap map = PittedMap();
    const ReportInputs inputs = InputsFor(map);
    ASSERT_EQ(inputs.metal_loss->pits.size(), 1u);
    const std::string html = RenderHtmlReport(map, inputs);
    EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
    // No text becomes markup: the page has no script at all.
    EXPECT_EQ(html.find("<script"), std::string::npos);
    EXPECT_NE(html.find("Scan &lt;script&gt;alert(1)&lt;/script&gt; &amp; co"), std::string::npos);
    EXPECT_NE(html.find("&lt;/pre&gt;&lt;script&gt;x()&lt;/script&gt;"), std::string::npos);
    EXPECT_NE(html.find("frame &lt;tilted&gt;"), std::string::npos);
    EXPECT_NE(html.find("counted &lt;here&gt;"), std::string::npos);
    // Nothing is fetched: every source is a data URI, no address appears.
    EXPECT_EQ(html.find("http://"), std::string::npos);
    EXPECT_EQ(html.find("https://"), std::string::npos);
    EXPECT_EQ(html.find("href="), std::string::npos);
    std::vector<std::string> images;
    for (std::size_t k = html.find("src=\""); k != std::string::npos;
         k = html.find("src=\"", k + 1)) {
        const std::size_t begin = k + 5;
        const std::string uri = html.substr(begin, html.find('"', begin) - begin);
        ASSERT_EQ(uri.rfind("data:image/png;base64,", 0), 0u) << uri.substr(0, 40);
        images.push_back(uri.substr(std::string("data:image/png;base64,").size()));
    }
    // Thickness map, normal-thickness map, histogram, river bottom: each a PNG that decodes.
    ASSERT_EQ(images.size(), 4u);
    TempDir dir("report");
    for (std::size_t k = 0; k < images.size(); ++k) {
        const std::string path = dir.File(std::to_string(k) + ".png");
        std::ofstream(path, std::ios::binary) << DecodeBase64(images[k]);
        const Png png = ReadPng(path);
        EXPECT_GT(png.width, 300) << k;
        EXPECT_GT(png.height, 300) << k;
    }
    // The pit's row: id 1 at its deepest pixel's x, 2 mm deep, 6 mm left, area on the outer
    // wall's 108 mm radius: 5 mm × (20° of 108 mm).
    const Pit& pit = inputs.metal_loss->pits.front();
    EXPECT_NEAR(pit.max_depth, 2.0, 1e-6);
    EXPECT_NE(html.find("<td>1</td><td>" + std::to_string(pit.x).substr(0, 5)), std::string::npos);
    EXPECT_NE(html.find("<td>2.000</td><td>6.000</td>"), std::string::npos);
    EXPECT_NEAR(pit.area, 5.0 * 20.0 * M_PI / 180.0 * 108.0, 1.0);
    // Statistics, provenance, config and version.
    EXPECT_NE(html.find("seconds_total"), std::string::npos);
    EXPECT_NE(html.find("42000 ("), std::string::npos);
    EXPECT_NE(html.find("700 ("), std::string::npos);
    EXPECT_NE(html.find("&quot;dx&quot;: 0.5"), std::string::npos);
    EXPECT_NE(html.find(std::string("pipewall ") + kVersion), std::string::npos);
}

TEST(HtmlReport, LeavesOutWhatIsNotGiven) {
    ThicknessMap map = PittedMap();
    map.normal_thickness.clear();
    ReportInputs inputs;
    const std::string html = RenderHtmlReport(map, inputs);
    // Only the thickness map and its histogram.
    std::size_t images = 0;
    for (std::size_t k = html.find("<img"); k != std::string::npos; k = html.find("<img", k + 1)) {
        ++images;
    }
    EXPECT_EQ(images, 2u);
    EXPECT_EQ(html.find("Normal thickness map"), std::string::npos);
    EXPECT_EQ(html.find("<h2>Pits</h2>"), std::string::npos);
    EXPECT_NE(html.find("Not recorded"), std::string::npos);
}

TEST(HtmlReport, RejectsLayersOffTheGridAndTextThatIsNotJson) {
    ThicknessMap map = PittedMap();
    map.normal_thickness.assign(5, 1.0f);
    ReportInputs inputs;
    EXPECT_THROW(RenderHtmlReport(map, inputs), InputError);
    map = PittedMap();
    inputs.config_json = "{not json";
    try {
        RenderHtmlReport(map, inputs);
        ADD_FAILURE() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("config_json"), std::string::npos) << e.what();
    }
    TempDir dir("report");
    EXPECT_THROW(WriteHtmlReport(dir.File("no_dir/report.html"), map, ReportInputs{}), IoError);
}

// Loads `page` in headless chromium and returns its console messages (one per line of
// chromium's log); the screenshot goes to `screenshot`.
std::string RenderInChromium(const TempDir& dir, const std::string& page,
                             const std::string& screenshot) {
    const std::string log = dir.File("chromium.log");
    const std::string command =
        std::string("timeout 120 '") + PIPEWALL_CHROMIUM +
        "' --headless --disable-gpu --no-sandbox --enable-logging=stderr --v=0 "
        "--hide-scrollbars --user-data-dir='" + dir.File("profile") + "' --screenshot='" +
        screenshot + "' --window-size=1400,1800 'file://" + page + "' > /dev/null 2> '" + log +
        "'";
    EXPECT_EQ(std::system(command.c_str()), 0) << command;
    std::ifstream in(log);
    std::string console;
    for (std::string line; std::getline(in, line);) {
        if (line.find(":CONSOLE") != std::string::npos) console += line + "\n";
    }
    return console;
}

// The colours within 3 steps per channel of a viridis entry, as a lookup table of 2^24 flags.
class ViridisColours {
   public:
    ViridisColours() : table_(1u << 24, false) {
        for (int k = 0; k <= 255; ++k) {
            const PlotColour v = Viridis(k / 255.0);
            for (int r = v[0] - 3; r <= v[0] + 3; ++r) {
                for (int g = v[1] - 3; g <= v[1] + 3; ++g) {
                    for (int b = v[2] - 3; b <= v[2] + 3; ++b) {
                        if (r >= 0 && r < 256 && g >= 0 && g < 256 && b >= 0 && b < 256) {
                            table_[Key({r, g, b})] = true;
                        }
                    }
                }
            }
        }
    }
    bool Contains(const std::array<int, 3>& c) const { return table_[Key(c)]; }

   private:
    static std::size_t Key(const std::array<int, 3>& c) {
        return (static_cast<std::size_t>(c[0]) << 16) | (c[1] << 8) | c[2];
    }
    std::vector<bool> table_;
};

TEST(HtmlReport, ChromiumRendersTheMapWithoutConsoleErrors) {
    ASSERT_STRNE(PIPEWALL_CHROMIUM, "")
        << "chromium was not found when CMake ran: this test needs Debian's chromium "
           "(apt-get install chromium, or scripts/dev.sh test) and re-running cmake";
    TempDir dir("report_browser");
    // The check sees console messages at all: a page that logs an error is caught.
    const std::string control = dir.File("control.html");
    std::ofstream(control) << "<!DOCTYPE html><html><body><script>console.error('control "
                              "message')</script></body></html>\n";
    EXPECT_NE(RenderInChromium(dir, control, dir.File("control.png")).find("control message"),
              std::string::npos);

    const ThicknessMap map = PittedMap();
    const std::string page = dir.File("report.html");
    WriteHtmlReport(page, map, InputsFor(map));
    const std::string screenshot = dir.File("report.png");
    // Also a CSP violation (anything the page tried to fetch) would be a console error.
    EXPECT_EQ(RenderInChromium(dir, page, screenshot), "");

    const Png png = ReadPng(screenshot);
    ASSERT_EQ(png.width, 1400);
    ASSERT_EQ(png.height, 1800);
    // The thickness map is the first figure: a large block of viridis colours under the heading,
    // with the pit's dark end of the scale (2 mm below the nominal 8 mm) in it.
    std::size_t viridis = 0;
    std::size_t pit = 0;
    int top = png.height;
    int bottom = 0;
    const PlotColour thinnest = Viridis(0.0);
    const ViridisColours viridis_colours;
    for (int y = 0; y < png.height; ++y) {
        for (int x = 0; x < png.width; ++x) {
            const auto c = png.At(x, y);
            if (!viridis_colours.Contains(c)) continue;
            ++viridis;
            top = std::min(top, y);
            bottom = std::max(bottom, y);
            pit += std::abs(c[0] - thinnest[0]) <= 3 && std::abs(c[1] - thinnest[1]) <= 3 &&
                   std::abs(c[2] - thinnest[2]) <= 3;
        }
    }
    EXPECT_GT(viridis, 200000u);
    EXPECT_GT(pit, 500u);
    EXPECT_LT(top, 300);
}

}  // namespace
}  // namespace pipewall
