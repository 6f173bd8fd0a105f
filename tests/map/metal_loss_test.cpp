#include "pipewall/map/metal_loss.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pipewall/error.h"

namespace pipewall {
namespace {

// A straight pipe with outer radius 150 mm and a 10 mm wall, its pits the synth model's C² bumps
// d·(1 − (s/h)²)³ in the surface distance s on the wall's radius. The region deeper than t is the
// disc s < s_t = h·√(1 − (t/d)^(1/3)): area π·s_t²; with u = (s_t/h)², the depth integrates to
// π h² d [1 − (1 − u)⁴] / 4 over it and the squared depth to π h² d² [1 − (1 − u)⁷] / 7, so the
// annular volume between radius R and R ∓ depth is the first ∓ the second over 2R.
constexpr double kOuter = 150.0, kWall = 10.0, kInner = kOuter - kWall;

struct AnalyticPit {
    bool outer = true;
    double x = 0.0, theta = 0.0, depth = 0.0, half_width = 0.0;

    double Radius() const { return outer ? kOuter : kInner; }
    double At(double px, double ptheta) const {
        double dtheta = std::remainder(ptheta - theta, 2.0 * M_PI);
        const double s2 = (px - x) * (px - x) + std::pow(Radius() * dtheta, 2);
        const double u = 1.0 - s2 / (half_width * half_width);
        return u > 0.0 ? depth * u * u * u : 0.0;
    }
    double ThresholdRadius(double t) const {
        return half_width * std::sqrt(1.0 - std::cbrt(t / depth));
    }
    double Area(double t) const { return M_PI * std::pow(ThresholdRadius(t), 2); }
    double Volume(double t) const {
        const double u = std::pow(ThresholdRadius(t) / half_width, 2);
        const double h2 = half_width * half_width;
        const double first = M_PI * h2 * depth * (1.0 - std::pow(1.0 - u, 4)) / 4.0;
        const double second = M_PI * h2 * depth * depth * (1.0 - std::pow(1.0 - u, 7)) / 7.0;
        return first + (outer ? -1.0 : 1.0) * second / (2.0 * Radius());
    }
};

// 0.25 mm rows; 3770 columns make 0.25 mm of arc on the outer wall.
ThicknessMap PipeMap(const std::vector<AnalyticPit>& pits, double noise = 0.0, int n_x = 240) {
    const MapGrid grid{0.125, 0.25, n_x, 3770};
    ThicknessMap map = ThicknessMap::Empty(grid, true);
    std::mt19937 rng(7);
    std::normal_distribution<double> gauss(0.0, noise > 0.0 ? noise : 1.0);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            double outer = kOuter, inner = kInner;
            for (const AnalyticPit& p : pits) {
                (p.outer ? outer : inner) += (p.outer ? -1.0 : 1.0) * p.At(grid.X(i), grid.Theta(j));
            }
            if (noise > 0.0) outer += gauss(rng);
            const std::size_t k = grid.Index(i, j);
            map.outer_radius[k] = float(outer);
            map.inner_radius[k] = float(inner);
            map.thickness[k] = float(outer - inner);
        }
    }
    return map;
}

const Pit& PitAt(const MetalLossReport& report, double x, double theta_deg) {
    for (const Pit& p : report.pits) {
        if (std::abs(p.x - x) < 1.0 && std::abs(std::remainder(p.theta_deg - theta_deg, 360.0)) < 0.5) {
            return p;
        }
    }
    ADD_FAILURE() << "no pit at x " << x << " θ " << theta_deg;
    static const Pit none;
    return none;
}

// Pit centres on pixel centres: x = 0.125 + 0.25 i, θ = 2π j / 3770.
const AnalyticPit kOuterPit{true, 30.125, 2.0 * M_PI * 600 / 3770, 3.0, 10.0};
const AnalyticPit kInnerPit{false, 15.125, 2.0 * M_PI * 2400 / 3770, 2.0, 8.0};

TEST(MetalLoss, PitsMatchTheirAnalyticDepthAreaVolumeAndExtent) {
    const MetalLossReport report = AnalyseMetalLoss(PipeMap({kOuterPit, kInnerPit}), {});
    EXPECT_NEAR(report.nominal, kWall, 1e-4);
    EXPECT_TRUE(report.nominal_estimated);
    ASSERT_EQ(report.pits.size(), 2u);
    EXPECT_EQ(report.pits[0].id, 1);
    EXPECT_GT(report.pits[0].max_depth, report.pits[1].max_depth);  // deepest first
    for (const AnalyticPit& truth : {kOuterPit, kInnerPit}) {
        SCOPED_TRACE(truth.outer ? "outer pit" : "inner pit");
        const Pit& pit = PitAt(report, truth.x, truth.theta * 180.0 / M_PI);
        const double t = 0.2;
        EXPECT_NEAR(pit.max_depth, truth.depth, 1e-5);
        EXPECT_NEAR(pit.min_remaining, kWall - truth.depth, 1e-5);
        EXPECT_NEAR(pit.area, truth.Area(t), 0.008 * truth.Area(t));
        EXPECT_NEAR(pit.volume, truth.Volume(t), 0.002 * truth.Volume(t));
        EXPECT_NEAR(pit.axial_extent, 2.0 * truth.ThresholdRadius(t), 0.3);
        EXPECT_NEAR(pit.circumferential_extent, 2.0 * truth.ThresholdRadius(t), 0.3);
        EXPECT_EQ(pit.side, truth.outer ? LossSide::kOuter : LossSide::kInner);
    }
}

TEST(MetalLoss, ThresholdShrinksTheRegionAsTheModelSays) {
    MetalLossParams params;
    params.threshold = 1.5;
    params.nominal = kWall;
    const MetalLossReport report = AnalyseMetalLoss(PipeMap({kOuterPit}), params);
    ASSERT_EQ(report.pits.size(), 1u);
    EXPECT_FALSE(report.nominal_estimated);
    EXPECT_NEAR(report.pits[0].area, kOuterPit.Area(1.5), 0.006 * kOuterPit.Area(1.5));
    EXPECT_NEAR(report.pits[0].volume, kOuterPit.Volume(1.5), 0.004 * kOuterPit.Volume(1.5));
}

TEST(MetalLoss, LossThroughBothWallsIsBoth) {
    AnalyticPit inner = kOuterPit;
    inner.outer = false;
    inner.depth = 2.5;
    const MetalLossReport report = AnalyseMetalLoss(PipeMap({kOuterPit, inner}), {});
    ASSERT_EQ(report.pits.size(), 1u);
    EXPECT_EQ(report.pits[0].side, LossSide::kBoth);
    EXPECT_NEAR(report.pits[0].max_depth, 5.5, 1e-5);
}

TEST(MetalLoss, RobustModeIgnoresNoiseAndPits) {
    AnalyticPit wide = kOuterPit;
    wide.half_width = 25.0;
    MetalLossParams params;
    params.threshold = 0.5;  // above the 0.05 mm noise's reach
    const MetalLossReport report = AnalyseMetalLoss(PipeMap({wide}, 0.05), params);
    EXPECT_NEAR(report.nominal, kWall, 0.002);
    ASSERT_EQ(report.pits.size(), 1u);
    EXPECT_NEAR(report.pits[0].area, wide.Area(0.5), 0.005 * wide.Area(0.5));
}

TEST(MetalLoss, SmallRegionsBelowMinAreaAreNotListed) {
    ThicknessMap map = PipeMap({kOuterPit});
    map.thickness[map.grid.Index(200, 100)] = float(kWall - 1.0);  // one 0.0625 mm² pixel
    MetalLossParams params;
    params.min_area = 0.0;
    EXPECT_EQ(AnalyseMetalLoss(map, params).pits.size(), 2u);
    params.min_area = 1.0;
    EXPECT_EQ(AnalyseMetalLoss(map, params).pits.size(), 1u);
}

TEST(MetalLoss, RiverBottomFollowsTheThinnestWallOfEachRow) {
    const ThicknessMap map = PipeMap({kOuterPit});
    const MetalLossReport report = AnalyseMetalLoss(map, {});
    ASSERT_EQ(report.river_bottom.size(), std::size_t(map.grid.n_x));
    for (int i = 0; i < map.grid.n_x; ++i) {
        const RiverBottomPoint& p = report.river_bottom[std::size_t(i)];
        EXPECT_DOUBLE_EQ(p.x, map.grid.X(i));
        // The row's deepest point is on the pit's meridian.
        const double expected = kWall - kOuterPit.At(p.x, kOuterPit.theta);
        ASSERT_NEAR(p.min_thickness, expected, 1e-5) << "row " << i;
    }
    const RiverBottomPoint& centre = report.river_bottom[120];
    EXPECT_NEAR(centre.theta_deg, kOuterPit.theta * 180.0 / M_PI, 1e-6);
    EXPECT_NE(RiverBottomCsv(report).find("\n30.125,7,"), std::string::npos);
}

TEST(MetalLoss, BlockMaximaHoldTheDeepestLossOfEachBlock) {
    MetalLossParams params;
    params.block_length = 20.0;
    params.block_degrees = 90.0;
    const ThicknessMap map = PipeMap({kOuterPit, kInnerPit});
    const MetalLossReport rows = AnalyseMetalLoss(map, params);
    ASSERT_EQ(rows.blocks.size(), 3u * 4u);  // 60 mm in 20 mm rows, four quadrants
    EXPECT_DOUBLE_EQ(rows.blocks.back().x_max, 60.0);
    EXPECT_DOUBLE_EQ(rows.blocks.back().theta_min, 270.0);
    // One row of quadrants: each pit lies wholly inside one.
    params.block_length = 60.0;
    const MetalLossReport report = AnalyseMetalLoss(map, params);
    ASSERT_EQ(report.blocks.size(), 4u);
    for (const BlockMaximum& b : report.blocks) {
        const double centre_x[] = {kOuterPit.x, kInnerPit.x};
        const double centre_deg[] = {kOuterPit.theta * 180 / M_PI, kInnerPit.theta * 180 / M_PI};
        const double depth[] = {kOuterPit.depth, kInnerPit.depth};
        double expected = 0.0;
        for (int n = 0; n < 2; ++n) {
            if (centre_x[n] >= b.x_min && centre_x[n] < b.x_max && centre_deg[n] >= b.theta_min &&
                centre_deg[n] < b.theta_max) {
                expected = depth[n];
            }
        }
        EXPECT_NEAR(b.max_depth, expected, 1e-5) << b.x_min << " " << b.theta_min;
        EXPECT_DOUBLE_EQ(b.measured_share, 1.0);
    }
}

TEST(MetalLoss, HolesInsideAPitSplitNothingAndCountNowhere) {
    ThicknessMap map = PipeMap({kOuterPit});
    const MetalLossReport whole = AnalyseMetalLoss(map, {});
    for (int i = 118; i <= 122; ++i) map.thickness[map.grid.Index(i, 600)] = NAN;  // a scratch
    const MetalLossReport holed = AnalyseMetalLoss(map, {});
    ASSERT_EQ(holed.pits.size(), 1u);
    EXPECT_EQ(holed.pits[0].pixels, whole.pits[0].pixels - 5);
    EXPECT_LT(holed.pits[0].max_depth, kOuterPit.depth);
}

TEST(MetalLoss, RefusesMapsItCannotMeasureAndBadParams) {
    ThicknessMap flat = ThicknessMap::Empty(MapGrid{0.5, 1.0, 4, 8}, false);
    for (float& t : flat.thickness) t = 10.0f;
    EXPECT_THROW(AnalyseMetalLoss(flat, {}), InputError);  // no radius layers
    ThicknessMap empty = ThicknessMap::Empty(MapGrid{0.5, 1.0, 4, 8}, true);
    EXPECT_THROW(AnalyseMetalLoss(empty, {}), InputError);
    const auto message = [](MetalLossParams p) {
        try {
            p.Validate();
        } catch (const ConfigError& e) {
            return std::string(e.what());
        }
        return std::string();
    };
    MetalLossParams p;
    p.threshold = 0.0;
    EXPECT_NE(message(p).find("metal_loss.threshold"), std::string::npos);
    p = {};
    p.nominal = -3.0;
    EXPECT_NE(message(p).find("metal_loss.nominal"), std::string::npos);
    p = {};
    p.block_degrees = 0.5;
    EXPECT_NE(message(p).find("metal_loss.block_degrees"), std::string::npos);
    p = {};
    p.block_length = std::nan("");
    EXPECT_NE(message(p).find("metal_loss.block_length"), std::string::npos);
}

TEST(MetalLoss, TablesCarryEveryPit) {
    const MetalLossReport report = AnalyseMetalLoss(PipeMap({kOuterPit, kInnerPit}), {});
    const std::string csv = PitTableCsv(report);
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 3);
    EXPECT_NE(csv.find(",outer\n"), std::string::npos);
    EXPECT_NE(csv.find(",inner\n"), std::string::npos);
    const std::string json = PitTableJson(report);
    EXPECT_NE(json.find("\"max_depth_mm\": 3"), std::string::npos);
    EXPECT_NE(json.find("\"nominal_estimated\": true"), std::string::npos);
}

}  // namespace
}  // namespace pipewall
