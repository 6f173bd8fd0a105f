// Real-world scans (issue: any pose, any units, walls in separate files, debris in the bore): the
// map of a posed, rescaled, split or debris-laden scan against the analytic pipe it came from.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/synth/synth_pipe.h"
#include "model_errors.h"
#include "scratch_dir.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

class RealScan : public ::testing::Test {
   protected:
    void SetUp() override {
        dir_ = test::ScratchDir("pipewall_real_scan_test");
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    std::string Path(const std::string& name) const { return (dir_ / name).string(); }
    fs::path dir_;
};

// The bundled sample's size (60 mm, Ø 550, wall 12, 300,000 points) with ovality, large debris
// clusters 2-20 mm from the walls and the ends, pits and holes.
SynthParams Pipe(std::uint64_t seed) {
    SynthParams p;
    p.length = 60.0;
    p.points = 300000;
    p.ovality = 0.003;
    p.outer_pits = 3;
    p.inner_pits = 2;
    p.holes = 2;
    p.cluster_points_min = 600;
    p.cluster_points_max = 1000;
    p.cluster_wall_distance_min = 2.0;
    p.cluster_wall_distance_max = 20.0;
    p.cluster_end_distance_min = 2.0;
    p.cluster_end_distance_max = 20.0;
    p.seed = seed;
    return p;
}

// The truth's grid, no hole filling, and the pose's images of +x and +y as the documented axis
// sign and θ = 0, so that pixels compare one to one with the pipe the scan was posed from.
std::vector<std::string> OnTruthGrid(const SynthParams& p) {
    const Eigen::Matrix3d r = p.PoseMatrix().topLeftCorner<3, 3>();
    const auto vector = [](const Eigen::Vector3d& v) {
        char text[128];
        std::snprintf(text, sizeof text, "[%.15g,%.15g,%.15g]", v.x(), v.y(), v.z());
        return std::string(text);
    };
    return {"map.x_min=0", "map.x_max=" + std::to_string(p.length),
            "map.dx=" + std::to_string(p.map_dx), "map.dtheta_deg=" + std::to_string(p.map_dtheta_deg),
            "hole_filling.enabled=false", "output.meshes=false", "output.png=false",
            "frame.x_direction=" + vector(r.col(0)), "frame.theta_zero=" + vector(r.col(1))};
}

// In-frame figures of this pipe on this machine: RMSE 0.024, p99 0.07, max 0.19 mm; the bounds
// below hold for every case of this file.
void ExpectInFrameAccuracy(const test::ModelErrors& e, std::size_t pixels, const std::string& what) {
    EXPECT_LT(e.rmse, 0.035) << what;
    EXPECT_LT(e.p99, 0.1) << what;
    EXPECT_LT(e.max, 0.3) << what;
    EXPECT_EQ(e.missing_outside_holes, 0u) << what;
    EXPECT_GT(e.compared, pixels * 9 / 10) << what;
}

struct Case {
    const char* name;
    Eigen::Vector3d axis;
    double angle_deg;
    Eigen::Vector3d translation;  // mm
    LengthUnit units;
    bool units_given;  // inches read as centimetres too: the run must be told
};

class PosedScans : public RealScan, public ::testing::WithParamInterface<Case> {};

INSTANTIATE_TEST_SUITE_P(
    Cases, PosedScans,
    ::testing::Values(
        Case{"in_frame", {0, 0, 1}, 0.0, {0, 0, 0}, LengthUnit::kMillimetre, false},
        Case{"km_away_in_metres", {0.3, 0.8, 0.5}, 59.0, {1.5e6, -2.0e6, 8.0e5}, LengthUnit::kMetre, false},
        Case{"vertical_in_centimetres", {1, 0, 0.2}, 90.0, {-4200, 900, 120}, LengthUnit::kCentimetre, false},
        Case{"inches_told", {0.1, 1, 0.3}, -140.0, {3.0e5, 2.0e5, -1.0e6}, LengthUnit::kInch, true}),
    [](const ::testing::TestParamInfo<Case>& info) { return std::string(info.param.name); });

TEST_P(PosedScans, MapMatchesTheAnalyticPipe) {
    const Case& c = GetParam();
    SynthParams p = Pipe(21);
    p.pose_axis = c.axis;
    p.pose_angle_deg = c.angle_deg;
    p.pose_translation = c.translation;
    p.units = c.units;
    const SynthPipe pipe = GenerateSynthPipe(p);
    WritePlacedPointCloud(Path("scan.ply"), PosedScan(pipe, ScanPart::kAll));
    std::vector<std::string> sets = OnTruthGrid(p);
    if (c.units_given) sets.push_back(std::string("input.units=") + UnitName(c.units));
    RunOptions options;
    options.inputs = {Path("scan.ply")};
    options.output_dir = Path("out");
    std::vector<std::string> warnings;
    options.warn = [&](const std::string& w) { warnings.push_back(w); };
    const RunReport report = RunPipeline(LoadPipelineConfig("", sets), options);

    EXPECT_EQ(report.frame.units, c.units);
    const bool converted = c.units != LengthUnit::kMillimetre && !c.units_given;
    ASSERT_EQ(warnings.size(), converted ? 1u : 0u);
    if (converted) {
        EXPECT_NE(warnings[0].find(std::string("fit ") + UnitName(c.units) + " ("),
                  std::string::npos) << warnings[0];
        EXPECT_NE(warnings[0].find("scan.ply"), std::string::npos) << warnings[0];
    }
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    ASSERT_EQ(map.grid, pipe.truth.grid);
    ExpectInFrameAccuracy(test::AgainstModel(map, pipe.model), map.grid.size(), c.name);
    // The map's header carries the transform back to the scan's coordinates.
    EXPECT_EQ(map.metadata.at("frame_units"), UnitName(c.units));
    EXPECT_FALSE(map.metadata.at("frame_to_input").empty());
}

TEST_F(RealScan, BoreAndOutsideFilesGiveTheSameMap) {
    SynthParams p = Pipe(22);
    p.pose_axis = {0.2, 0.3, 1.0};
    p.pose_angle_deg = 33.0;
    p.pose_translation = {800.0, -60.0, 2500.0};
    const SynthPipe pipe = GenerateSynthPipe(p);
    WritePlacedPointCloud(Path("bore.ply"), PosedScan(pipe, ScanPart::kBore));
    WritePlacedPointCloud(Path("outside.ply"), PosedScan(pipe, ScanPart::kOutside));
    RunOptions options;
    options.inputs = {Path("bore.ply"), Path("outside.ply")};
    options.output_dir = Path("out");
    const RunReport report = RunPipeline(LoadPipelineConfig("", OnTruthGrid(p)), options);
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    ExpectInFrameAccuracy(test::AgainstModel(map, pipe.model), map.grid.size(), "two files");
    ASSERT_TRUE(report.frame.wall_axis_angle_deg);
    EXPECT_LT(*report.frame.wall_axis_angle_deg, 0.05);
    std::ifstream summary(report.summary_path);
    const std::string text((std::istreambuf_iterator<char>(summary)), {});
    EXPECT_NE(text.find("bore and outside point clouds"), std::string::npos);
    EXPECT_NE(text.find("wall_axes"), std::string::npos);
}

class DebrisDistance : public RealScan, public ::testing::WithParamInterface<double> {};

INSTANTIATE_TEST_SUITE_P(Millimetres, DebrisDistance, ::testing::Values(2.0, 5.0, 10.0, 20.0),
                         [](const ::testing::TestParamInfo<double>& info) {
                             return std::to_string(int(info.param)) + "mm";
                         });

// Six clusters (two in the bore, two outside, two beyond the ends) of 1,000-1,500 points, each
// centred the given distance from its wall or beyond its end: no wall may move.
TEST_P(DebrisDistance, MovesNoWall) {
    SynthParams p = Pipe(30 + std::uint64_t(GetParam()));
    p.cluster_points_min = 1000;
    p.cluster_points_max = 1500;
    p.cluster_sigma_min = 0.3;
    p.cluster_sigma_max = 0.6;
    p.cluster_wall_distance_min = p.cluster_wall_distance_max = GetParam();
    p.cluster_end_distance_min = p.cluster_end_distance_max = GetParam();
    const SynthPipe pipe = GenerateSynthPipe(p);
    WritePointCloud(Path("scan.ply"), pipe.scan.cloud);
    RunOptions options;
    options.inputs = {Path("scan.ply")};
    options.output_dir = Path("out");
    const RunReport report = RunPipeline(LoadPipelineConfig("", OnTruthGrid(p)), options);
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    ExpectInFrameAccuracy(test::AgainstModel(map, pipe.model), map.grid.size(),
                          std::to_string(GetParam()) + " mm");
}

// A tubercle grows out of the bore's wall without a step and is part of it; a blob of the same
// size hovering 2.5 mm off the wall is debris. Both near x = 30 mm, on opposite sides.
TEST_F(RealScan, TuberculeIsWallDebrisIsNot) {
    SynthParams p;
    p.length = 60.0;
    p.points = 300000;
    p.outer_pits = 0;
    p.inner_pits = 0;
    p.holes = 0;
    p.end_outlier_clusters = 0;
    const double tubercle_theta = 1.0, blob_theta = 4.0;
    // A negative inner pit raises the bore's wall toward the axis: 2.5 mm high, 24 mm across
    // (its top's radius of curvature, (w/2)² / (6 h) = 9.6 mm, is a smooth mound's).
    SynthPit tubercle;
    tubercle.wall = Wall::kInner;
    tubercle.x = 30.0;
    tubercle.theta = tubercle_theta;
    tubercle.depth = -2.5;
    tubercle.width = 24.0;
    const PipeModel model(p.length, p.outer_radius, p.wall, 0.0, {tubercle}, {});
    const DensityField density(p.length, p.density_ratio, p.seed);
    SynthScan scan = SampleScan(model, density, p);
    std::mt19937 rng(4);
    std::normal_distribution<double> gauss(0.0, 0.5);
    const double r = model.InnerRadius(30.0, blob_theta) - 2.5;
    for (int k = 0; k < 1500; ++k) {
        scan.cloud.points.emplace_back(float(30.0 + gauss(rng)),
                                       float(r * std::cos(blob_theta) + gauss(rng)),
                                       float(r * std::sin(blob_theta) + gauss(rng)));
    }
    WritePointCloud(Path("scan.ply"), scan.cloud);
    RunOptions options;
    options.inputs = {Path("scan.ply")};
    options.output_dir = Path("out");
    const RunReport report = RunPipeline(LoadPipelineConfig("", OnTruthGrid(p)), options);
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    const test::ModelErrors e = test::AgainstModel(map, model);
    EXPECT_LT(e.max, 0.3);
    EXPECT_EQ(e.missing_outside_holes, 0u);
    const MapGrid& g = map.grid;
    const int row = int(std::lround((30.0 - g.x_start) / g.dx));
    const int tubercle_column = int(std::lround(tubercle_theta / g.dtheta()));
    const int blob_column = int(std::lround(blob_theta / g.dtheta()));
    EXPECT_NEAR(map.at(row, tubercle_column), 14.5, 0.1) << "the tubercle is measured";
    EXPECT_NEAR(map.at(row, blob_column), 12.0, 0.1) << "the blob is not";
}

TEST_F(RealScan, NearEmptyMapIsAnErrorUnlessAllowed) {
    SynthParams p = Pipe(23);
    p.points = 100000;
    const SynthPipe pipe = GenerateSynthPipe(p);
    WritePointCloud(Path("scan.ply"), pipe.scan.cloud);
    RunOptions options;
    options.inputs = {Path("scan.ply")};
    options.output_dir = Path("out");
    // The map asked for runs 3 pipe lengths: a third of it can be measured.
    const std::vector<std::string> long_map = {"map.x_min=0", "map.x_max=180"};
    try {
        RunPipeline(LoadPipelineConfig("", long_map), options);
        ADD_FAILURE() << "a map two-thirds empty was written";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("map.min_coverage"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("scan.ply"), std::string::npos) << e.what();
    }
    EXPECT_TRUE(!fs::exists(Path("out")) || fs::is_empty(Path("out")));
    std::vector<std::string> allowed = long_map;
    allowed.push_back("map.min_coverage=0.2");
    const RunReport report = RunPipeline(LoadPipelineConfig("", allowed), options);
    EXPECT_NEAR(report.before_filling.coverage, 1.0 / 3.0, 0.03);
}

// Real sensor data: table-top Kinect and stereo scenes of cups, bowls, cans and a mug (metres,
// arbitrary pose, objects seen from one side) are not measurable pipes, and say why.
TEST(RealSensorData, SceneWithCylindersIsRefusedWithItsReason) {
    const std::string real = PIPEWALL_REAL_DATA_DIR;
    for (const char* relative :
         {"mosd-cylindric/learn33.pcd", "gpd-table-mug/table_mug.pcd",
          "pcl-mug-stereo/table_scene_mug_stereo_textured.pcd",
          "pcl-kinect-frames/milk_cartoon_all_small_clorox.pcd"}) {
        const std::string path = real + "/" + relative;
        const PlacedPointCloud cloud = ReadPlacedPointCloud(path);
        try {
            FitPipeFrame({{&cloud.cloud.points, cloud.origin, Wall::kUnknown}}, {}, {});
            ADD_FAILURE() << relative << " was taken for a pipe";
        } catch (const InputError& e) {
            const std::string what = e.what();
            EXPECT_TRUE(what.find("not a pipe") != std::string::npos ||
                        what.find("input.units") != std::string::npos)
                << relative << ": " << what;
        }
    }
}

}  // namespace
}  // namespace pipewall
