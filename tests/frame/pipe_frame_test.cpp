#include "pipewall/frame/pipe_frame.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <functional>
#include <random>
#include <string>

#include "pipewall/error.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall {
namespace {

constexpr double kPi = 3.14159265358979323846;

SynthParams SmallPipe(std::uint64_t seed) {
    SynthParams p;
    p.length = 150.0;
    p.points = 300000;
    p.ovality = 0.003;
    p.density_ratio = 5.0;
    p.cluster_points_min = 300;
    p.cluster_points_max = 600;
    p.seed = seed;
    return p;
}

FrameInput Input(const PlacedPointCloud& cloud, Wall wall = Wall::kUnknown) {
    return {&cloud.cloud.points, cloud.origin, wall};
}

// The pose's images of the pipe frame's +x and +y, which name the documented axis sign and θ = 0.
FrameParams ParamsMatchingPose(const SynthParams& p) {
    const Eigen::Matrix3d r = p.PoseMatrix().topLeftCorner<3, 3>();
    FrameParams params;
    params.x_direction = r * Eigen::Vector3d::UnitX();
    params.theta_zero = r * Eigen::Vector3d::UnitY();
    return params;
}

// Largest distance between the wall points of the posed scan brought back by `frame` and the
// same points in the pipe frame they were posed from.
double LargestReturnError(const SynthPipe& pipe, const PlacedPointCloud& posed,
                          const PipeFrame& frame) {
    const std::vector<Eigen::Vector3f> back = ToPipeFrame(posed.cloud.points, posed.origin, frame);
    double worst = 0.0;
    const std::size_t walls = std::size_t(pipe.scan.outer_points + pipe.scan.inner_points);
    for (std::size_t i = 0; i < walls; i += 97) {
        worst = std::max(worst, double((back[i] - pipe.scan.cloud.points[i]).norm()));
    }
    return worst;
}

double AxisAngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))) * 180.0 / kPi;
}

void ExpectRefusal(const std::vector<Eigen::Vector3f>& points, const std::string& reason,
                   const FrameParams& params = {}, const UnitsParams& units = {}) {
    PlacedPointCloud cloud;
    cloud.cloud.points = points;
    try {
        FitPipeFrame({Input(cloud)}, params, units);
        ADD_FAILURE() << "accepted; expected a refusal naming '" << reason << "'";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(reason), std::string::npos) << e.what();
    }
}

TEST(FitPipeFrame, InFrameScanKeepsItsFrame) {
    const SynthPipe pipe = GenerateSynthPipe(SmallPipe(3));
    PlacedPointCloud scan{pipe.scan.cloud, Eigen::Vector3d::Zero()};
    const PipeFrame frame = FitPipeFrame({Input(scan)}, {}, {});
    ASSERT_TRUE(frame.fit);
    EXPECT_EQ(frame.units, LengthUnit::kMillimetre);
    EXPECT_FALSE(frame.units_converted);
    EXPECT_LT(frame.tilt_deg, 0.005);
    EXPECT_LT(frame.offset, 0.01);
    EXPECT_NEAR(frame.fit->outer_radius, 275.0, 0.02);
    EXPECT_NEAR(frame.fit->inner_radius, 263.0, 0.02);
    EXPECT_NEAR(frame.fit->ovality, 0.003, 2e-4);
    // x = 0 at the walls' start, the pipe's own x = 0, whatever debris lies beyond it.
    EXPECT_NEAR(frame.fit->axial_end - frame.fit->axial_start, 150.0, 0.02);
    EXPECT_LT(LargestReturnError(pipe, scan, frame), 0.02);
    EXPECT_GT(frame.fit->angular_coverage, 0.99);
    EXPECT_LT(frame.fit->bend, 0.05);
}

struct Pose {
    const char* name;
    Eigen::Vector3d axis;
    double angle_deg;
    Eigen::Vector3d translation;  // mm
};

class PosedScans : public ::testing::TestWithParam<Pose> {};

// The pipe axis ends up near x, y and z of the input, up to 5 km from its origin.
INSTANTIATE_TEST_SUITE_P(
    Poses, PosedScans,
    ::testing::Values(Pose{"tilted_near_x", {0.2, 0.7, 0.4}, 11.0, {1200.0, -300.0, 250.0}},
                      Pose{"near_y_2km", {0.3, 0.1, 0.9}, 93.0, {1.5e6, -1.2e6, 3.0e5}},
                      Pose{"near_z_5km", {0.1, 1.0, 0.05}, -88.0, {-3.0e6, 3.5e6, 1.8e6}},
                      Pose{"oblique", {0.3, 0.8, 0.5}, 59.0, {1.5e6, -2.0e6, 8.0e5}}),
    [](const ::testing::TestParamInfo<Pose>& info) { return std::string(info.param.name); });

TEST_P(PosedScans, FitRecoversThePose) {
    SynthParams p = SmallPipe(5);
    p.pose_axis = GetParam().axis;
    p.pose_angle_deg = GetParam().angle_deg;
    p.pose_translation = GetParam().translation;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const PlacedPointCloud posed = PosedScan(pipe, ScanPart::kAll);
    const PipeFrame frame = FitPipeFrame({Input(posed)}, ParamsMatchingPose(p), {});
    ASSERT_TRUE(frame.fit);
    const Eigen::Matrix4d pose = p.PoseMatrix();
    EXPECT_LT(AxisAngleDeg(frame.fit->axis_direction, pose.topLeftCorner<3, 3>().col(0)), 0.02);
    // The axis passes through the posed pipe origin: its offset from the fitted axis.
    const Eigen::Vector3d true_origin = pose.topRightCorner<3, 1>();
    const Eigen::Vector3d d = frame.fit->axis_direction;
    const Eigen::Vector3d gap = true_origin - frame.fit->axis_point;
    EXPECT_LT((gap - gap.dot(d) * d).norm(), 0.05);
    EXPECT_LT(LargestReturnError(pipe, posed, frame), 0.03);
    // The recorded inverse brings pipe-frame points back into the input.
    const Eigen::Matrix4d round_trip = frame.to_input * frame.to_pipe;
    EXPECT_LT((round_trip - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(FitPipeFrame, DefaultSignAndThetaConventions) {
    SynthParams p = SmallPipe(6);
    p.pose_axis = {0.0, 0.0, 1.0};
    p.pose_angle_deg = 90.0;  // the pipe along the input's +y
    const SynthPipe pipe = GenerateSynthPipe(p);
    const PlacedPointCloud posed = PosedScan(pipe, ScanPart::kAll);
    const PipeFrame frame = FitPipeFrame({Input(posed)}, {}, {});
    ASSERT_TRUE(frame.fit);
    // Signed so that the largest component is positive; θ = 0 along the input's +y carried by
    // the smallest rotation onto x (which maps +y to -x here, since the axis itself is +y).
    EXPECT_GT(frame.fit->axis_direction.y(), 0.9999);
    const Eigen::Vector3d theta_zero = frame.to_input.topLeftCorner<3, 3>().col(1).normalized();
    EXPECT_LT((theta_zero - Eigen::Vector3d(-1.0, 0.0, 0.0)).norm(), 1e-3);

    FrameParams twelve_oclock;
    twelve_oclock.theta_zero = {0.0, 0.0, 1.0};
    const PipeFrame up = FitPipeFrame({Input(posed)}, twelve_oclock, {});
    EXPECT_LT((up.to_input.topLeftCorner<3, 3>().col(1).normalized() - Eigen::Vector3d::UnitZ()).norm(),
              1e-3);
}

TEST(FitPipeFrame, RecognisesMetresAndCentimetresAndAsksAboutInches) {
    for (const LengthUnit unit : {LengthUnit::kMetre, LengthUnit::kCentimetre}) {
        SynthParams p = SmallPipe(7);
        p.units = unit;
        const SynthPipe pipe = GenerateSynthPipe(p);
        const PlacedPointCloud scan = PosedScan(pipe, ScanPart::kAll);
        const PipeFrame frame = FitPipeFrame({Input(scan)}, {}, {});
        EXPECT_EQ(frame.units, unit);
        EXPECT_TRUE(frame.units_converted);
        ASSERT_EQ(frame.warnings.size(), 1u);
        EXPECT_NE(frame.warnings[0].find(std::string("fit ") + UnitName(unit)), std::string::npos)
            << frame.warnings[0];
        EXPECT_LT(LargestReturnError(pipe, scan, frame), 0.02) << UnitName(unit);
    }
    SynthParams p = SmallPipe(7);
    p.units = LengthUnit::kInch;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const PlacedPointCloud scan = PosedScan(pipe, ScanPart::kAll);
    // 275 mm in inches also reads as a 108 mm main in centimetres: asked, not guessed.
    try {
        FitPipeFrame({Input(scan)}, {}, {});
        ADD_FAILURE() << "inches were guessed";
    } catch (const InputError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find("cm ("), std::string::npos) << what;
        EXPECT_NE(what.find("in ("), std::string::npos) << what;
        EXPECT_NE(what.find("--set input.units=in"), std::string::npos) << what;
    }
    UnitsParams inches;
    inches.units = LengthUnit::kInch;
    const PipeFrame frame = FitPipeFrame({Input(scan)}, {}, inches);
    EXPECT_FALSE(frame.units_converted);
    EXPECT_NEAR(frame.fit->outer_radius * 25.4, 275.0, 0.02);
    EXPECT_LT(LargestReturnError(pipe, scan, frame), 0.02);
}

TEST(FitPipeFrame, BoreAndOutsideAsTwoFiles) {
    SynthParams p = SmallPipe(8);
    p.pose_axis = {0.4, -0.3, 0.8};
    p.pose_angle_deg = 37.0;
    p.pose_translation = {5000.0, 200.0, -40.0};
    const SynthPipe pipe = GenerateSynthPipe(p);
    const PlacedPointCloud bore = PosedScan(pipe, ScanPart::kBore);
    PlacedPointCloud outside = PosedScan(pipe, ScanPart::kOutside);
    const PipeFrame frame = FitPipeFrame({Input(bore, Wall::kInner), Input(outside, Wall::kOuter)},
                                         ParamsMatchingPose(p), {});
    ASSERT_TRUE(frame.fit && frame.wall_axis_angle_deg && frame.wall_axis_offset);
    EXPECT_NEAR(frame.fit->inner_radius, 263.0, 0.02);
    EXPECT_NEAR(frame.fit->outer_radius, 275.0, 0.02);
    EXPECT_LT(*frame.wall_axis_angle_deg, 0.02);
    EXPECT_LT(*frame.wall_axis_offset, 0.05);
    EXPECT_TRUE(frame.warnings.empty());

    // The outside scan registered 0.5 mm off: one shared axis, and a warning that says so.
    outside.origin += 0.5 * p.PoseMatrix().topLeftCorner<3, 3>().col(2);
    const PipeFrame shifted = FitPipeFrame(
        {Input(bore, Wall::kInner), Input(outside, Wall::kOuter)}, ParamsMatchingPose(p), {});
    EXPECT_NEAR(*shifted.wall_axis_offset, 0.5, 0.05);
    ASSERT_EQ(shifted.warnings.size(), 1u);
    EXPECT_NE(shifted.warnings[0].find("registered imperfectly"), std::string::npos);

    try {
        FitPipeFrame({Input(outside, Wall::kInner), Input(bore, Wall::kOuter)}, {}, {});
        ADD_FAILURE() << "walls given in the wrong order were accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("bore first"), std::string::npos) << e.what();
    }
}

// ---------------------------------------------------------------- not a pipe

std::vector<Eigen::Vector3f> Shape(std::size_t n, const std::function<Eigen::Vector3d(std::mt19937&)>& f) {
    std::mt19937 rng(11);
    std::vector<Eigen::Vector3f> points(n);
    for (auto& p : points) p = f(rng).cast<float>();
    return points;
}

double Uniform(std::mt19937& rng, double a, double b) {
    return std::uniform_real_distribution<double>(a, b)(rng);
}

// A thick-walled tube r in {inner, outer} around x, over θ in [0, coverage · 2π).
std::vector<Eigen::Vector3f> Tube(std::size_t n, double coverage) {
    return Shape(n, [&](std::mt19937& rng) {
        const double t = Uniform(rng, 0.0, 2.0 * kPi * coverage);
        const double r = Uniform(rng, 0.0, 1.0) < 0.5 ? 263.0 : 275.0;
        return Eigen::Vector3d(Uniform(rng, 0.0, 200.0), r * std::cos(t), r * std::sin(t));
    });
}

TEST(FitPipeFrame, RefusesWhatIsNotAMeasurablePipe) {
    ExpectRefusal(Tube(500, 1.0), "only 500 points");
    ExpectRefusal(Shape(50000, [](std::mt19937& rng) {
                      return Eigen::Vector3d(Uniform(rng, -300, 300), Uniform(rng, -200, 200),
                                             0.02 * Uniform(rng, -1, 1));
                  }),
                  "not a pipe");
    ExpectRefusal(Shape(50000, [](std::mt19937& rng) {
                      Eigen::Vector3d v(Uniform(rng, -1, 1), Uniform(rng, -1, 1), Uniform(rng, -1, 1));
                      return Eigen::Vector3d(275.0 * v.normalized());
                  }),
                  "not a pipe");
    // A square tube of the same size and wall.
    ExpectRefusal(Shape(100000, [](std::mt19937& rng) {
                      const double half = Uniform(rng, 0.0, 1.0) < 0.5 ? 263.0 : 275.0;
                      const double s = Uniform(rng, -half, half);
                      const int side = int(Uniform(rng, 0.0, 4.0));
                      const Eigen::Vector2d yz = side == 0 ? Eigen::Vector2d(half, s)
                                                 : side == 1 ? Eigen::Vector2d(-half, s)
                                                 : side == 2 ? Eigen::Vector2d(s, half)
                                                             : Eigen::Vector2d(s, -half);
                      return Eigen::Vector3d(Uniform(rng, 0.0, 200.0), yz.x(), yz.y());
                  }),
                  "round");
    // Half a pipe seen from one side: its outer surface only.
    ExpectRefusal(Shape(100000, [](std::mt19937& rng) {
                      const double t = Uniform(rng, 0.0, kPi);
                      return Eigen::Vector3d(Uniform(rng, 0.0, 200.0), 275.0 * std::cos(t),
                                             275.0 * std::sin(t));
                  }),
                  "not a pipe");
    // Both walls, but over 180 degrees only.
    ExpectRefusal(Tube(100000, 0.5), "of the circumference");
    // One wall only: a thin shell.
    ExpectRefusal(Shape(100000, [](std::mt19937& rng) {
                      const double t = Uniform(rng, 0.0, 2.0 * kPi);
                      return Eigen::Vector3d(Uniform(rng, 0.0, 200.0), 275.0 * std::cos(t),
                                             275.0 * std::sin(t));
                  }),
                  "one surface");
    // A bend: the tube's axis follows an arc of radius 2 m over 400 mm (10 mm sagitta).
    ExpectRefusal(Shape(200000, [](std::mt19937& rng) {
                      const double bend_radius = 2000.0, phi = Uniform(rng, -0.1, 0.1);
                      const double t = Uniform(rng, 0.0, 2.0 * kPi);
                      const double r = Uniform(rng, 0.0, 1.0) < 0.5 ? 263.0 : 275.0;
                      const Eigen::Vector3d centre(bend_radius * std::sin(phi), 0.0,
                                                   bend_radius * (1.0 - std::cos(phi)));
                      const Eigen::Vector3d along(std::cos(phi), 0.0, std::sin(phi));
                      const Eigen::Vector3d across = Eigen::Vector3d::UnitY();
                      const Eigen::Vector3d third = along.cross(across);
                      return Eigen::Vector3d(centre + r * (std::cos(t) * across + std::sin(t) * third));
                  }),
                  "not straight");
}

TEST(FitPipeFrame, RemovesDebrisBeyondTheEnds) {
    SynthParams p = SmallPipe(9);
    p.end_outlier_clusters = 0;
    const SynthPipe pipe = GenerateSynthPipe(p);
    PointCloud scan = pipe.scan.cloud;
    // Blobs 2 and 4 mm beyond each end, on the outer wall's radius, and 1 mm inside an end.
    std::mt19937 rng(3);
    std::normal_distribution<double> gauss(0.0, 0.3);
    const auto blob = [&](double x, double theta, int count) {
        for (int k = 0; k < count; ++k) {
            scan.points.emplace_back(float(x + gauss(rng)), float(275.0 * std::cos(theta) + gauss(rng)),
                                     float(275.0 * std::sin(theta) + gauss(rng)));
        }
    };
    blob(-2.0, 0.5, 800);
    blob(152.0, 2.5, 800);
    blob(-4.0, 4.0, 800);
    const PlacedPointCloud placed{scan, Eigen::Vector3d::Zero()};
    const PipeFrame frame = FitPipeFrame({Input(placed)}, {}, {});
    PointCloud in_frame;
    in_frame.points = ToPipeFrame(placed.cloud.points, placed.origin, frame);
    const std::vector<Eigen::Vector3f> all = in_frame.points;
    const std::size_t removed = RemoveBeyondEnds(in_frame, frame, 0.5);
    // Every blob point and the sparse outliers beyond the ends (about 35 of 300), nothing else.
    EXPECT_GE(removed, 3u * 800u);
    EXPECT_LT(removed, 3u * 800u + 80u);
    const std::size_t walls = std::size_t(pipe.scan.outer_points + pipe.scan.inner_points);
    ASSERT_GE(in_frame.size(), walls);
    for (std::size_t i = 0; i < walls; ++i) {
        ASSERT_EQ(in_frame.points[i], all[i]) << "wall point " << i << " was removed";
    }
}

TEST(FrameParams, ValidatesItsKeys) {
    FrameParams p;
    p.max_residual = 0.0;
    EXPECT_THROW(p.Validate(), ConfigError);
    p = {};
    p.mode = FrameMode::kMatrix;
    p.matrix(0, 0) = 2.0;  // not a rotation
    try {
        p.Validate();
        ADD_FAILURE();
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("frame.matrix"), std::string::npos);
    }
    UnitsParams u;
    u.expected_wall = {10.0, 5.0};
    EXPECT_THROW(u.Validate(), ConfigError);
}

TEST(FitPipeFrame, GivenMatrixIsUsedAsIs) {
    SynthParams p = SmallPipe(10);
    p.pose_axis = {0.0, 1.0, 0.0};
    p.pose_angle_deg = 30.0;
    p.pose_translation = {100.0, 0.0, 0.0};
    const SynthPipe pipe = GenerateSynthPipe(p);
    const PlacedPointCloud posed = PosedScan(pipe, ScanPart::kAll);
    FrameParams given;
    given.mode = FrameMode::kMatrix;
    given.matrix = p.PoseMatrix().inverse();
    const PipeFrame frame = FitPipeFrame({Input(posed)}, given, {});
    EXPECT_FALSE(frame.fit);
    EXPECT_LT((frame.to_pipe - given.matrix).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT(LargestReturnError(pipe, posed, frame), 1e-3);
}

}  // namespace
}  // namespace pipewall
