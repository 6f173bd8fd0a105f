#include "pipewall/map/crop_map.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(CropMap, KeepsThePixelsWhoseCentresLieInTheWindow) {
    const MapGrid grid{0.5, 1.0, 10, 36};  // rows at x = 0.5, 1.5, ...; columns every 10°
    std::vector<float> values(grid.size());
    for (std::size_t p = 0; p < values.size(); ++p) values[p] = static_cast<float>(p);
    const MapPatch patch = CropMap(grid, values, 2.0, 5.0, 15.0 * kDeg, 45.0 * kDeg);
    EXPECT_EQ(patch.rows, 3);  // x = 2.5, 3.5, 4.5
    EXPECT_EQ(patch.cols, 3);  // θ = 20°, 30°, 40°
    EXPECT_DOUBLE_EQ(patch.x_start, 2.5);
    EXPECT_DOUBLE_EQ(patch.dx, 1.0);
    EXPECT_NEAR(patch.theta_start, 20.0 * kDeg, 1e-12);
    EXPECT_NEAR(patch.dtheta, 10.0 * kDeg, 1e-12);
    ASSERT_EQ(patch.values.size(), 9u);
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            EXPECT_EQ(patch.values[r * 3 + c], values[grid.Index(2 + r, 2 + c)]);
        }
    }
    // A window edge exactly on a pixel centre includes that pixel.
    EXPECT_EQ(CropMap(grid, values, 2.5, 2.5 + 1e-9, 0.0, 2.0 * M_PI).rows, 1);
    EXPECT_EQ(CropMap(grid, values, 0.0, 100.0, 0.0, 2.0 * M_PI).cols, 36);
}

TEST(CropMap, RejectsBadWindowsAndLayers) {
    const MapGrid grid{0.5, 1.0, 10, 36};
    const std::vector<float> values(grid.size(), 1.0f);
    EXPECT_THROW(CropMap(grid, std::vector<float>(5), 0.0, 5.0, 0.0, 1.0), InputError);
    EXPECT_THROW(CropMap(grid, values, 5.0, 2.0, 0.0, 1.0), ConfigError);
    try {
        CropMap(grid, values, 0.0, 5.0, 1.0, 0.5);
        ADD_FAILURE() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("theta"), std::string::npos) << e.what();
    }
    EXPECT_THROW(CropMap(grid, values, 0.0, 5.0, -0.1, 0.5), ConfigError);
    EXPECT_THROW(CropMap(grid, values, 20.0, 30.0, 0.0, 1.0), InputError);  // beyond the map
}

}  // namespace
}  // namespace pipewall
