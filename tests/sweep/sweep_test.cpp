#include "pipewall/sweep/sweep.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <tuple>

#include "measure/wall_meshes.h"
#include "pipewall/error.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/measure/thickness.h"
#include "plot/plot_test_support.h"

namespace pipewall {
namespace {

using test::TempDir;

constexpr double kInner = 50.0;
constexpr double kOuter = 56.0;
constexpr double kWall = kOuter - kInner;
// Off the voxel lattice, so no mesh vertex sits on a voxel face and the recount is unambiguous.
constexpr double kX0 = 0.0123;
constexpr double kX1 = 40.0123;

PointCloud ScanOfCylinder(double radius, double density, std::mt19937& rng) {
    const double area = 2.0 * M_PI * radius * (kX1 - kX0);
    std::uniform_real_distribution<double> x(kX0, kX1);
    std::uniform_real_distribution<double> theta(0.0, 2.0 * M_PI);
    PointCloud cloud;
    for (int k = 0; k < static_cast<int>(area * density); ++k) {
        const double t = theta(rng);
        cloud.points.emplace_back(static_cast<float>(x(rng)),
                                  static_cast<float>(radius * std::cos(t)),
                                  static_cast<float>(radius * std::sin(t)));
    }
    return cloud;
}

// A cylinder shell "scan": raw points at 3 per mm² on each wall (the filtered cloud, also the
// walls' labelled points, without normals, so the meshes are the upsampled clouds' surface) and
// meshes of 0.25 mm cells.
PreparedWalls ShellWalls() {
    std::mt19937 rng(7);
    PreparedWalls walls;
    walls.source = "shell";
    walls.from_points = true;
    walls.inner = test::CylinderWall(kInner, kX0, kX1, 160, 1256);
    walls.outer = test::CylinderWall(kOuter, kX0, kX1, 160, 1408);
    walls.reconstruction.inner_points = ScanOfCylinder(kInner, 3.0, rng);
    walls.reconstruction.outer_points = ScanOfCylinder(kOuter, 3.0, rng);
    walls.reconstruction.inner_report.mean_spacing = 1.0 / std::sqrt(3.0);
    walls.reconstruction.outer_report.mean_spacing = 1.0 / std::sqrt(3.0);
    walls.filtered = walls.reconstruction.inner_points;
    walls.filtered.points.insert(walls.filtered.points.end(),
                                 walls.reconstruction.outer_points.points.begin(),
                                 walls.reconstruction.outer_points.points.end());
    return walls;
}

// Occupied voxels counted directly: leaf voxels are centred on integer multiples of v.
std::size_t DistinctVoxels(const std::vector<Eigen::Vector3f>& points, double v) {
    std::set<std::tuple<long, long, long>> keys;
    for (const auto& p : points) {
        keys.emplace(std::lround(p.x() / v), std::lround(p.y() / v), std::lround(p.z() / v));
    }
    return keys.size();
}

const SweepRow& RowOf(const SweepResult& result, double v, SweepCloud cloud) {
    for (const SweepRow& row : result.rows) {
        if (row.voxel_resolution == v && row.cloud == cloud) return row;
    }
    throw std::runtime_error("no row");
}

class ShellSweep : public ::testing::Test {
   protected:
    static void SetUpTestSuite() {
        dir_ = new TempDir("sweep");
        walls_ = new PreparedWalls(ShellWalls());
        // The truth on a grid of its own (1 mm, 1°): a constant wall.
        ThicknessMap truth = ThicknessMap::Empty(GridCovering(kX0, kX1, 1.0, 1.0), false);
        std::fill(truth.thickness.begin(), truth.thickness.end(), static_cast<float>(kWall));
        truth.metadata["units"] = "mm";
        WriteThicknessExr(dir_->File("truth.exr"), truth);
        SweepParams params;
        params.voxels = {2.0, 1.0, 0.5};
        params.truth = dir_->File("truth.exr");
        params.crop_theta_deg = {0.0, 30.0};
        result_ = new SweepResult(RunSweep(*walls_, params));
    }
    static void TearDownTestSuite() {
        delete result_;
        delete walls_;
        delete dir_;
    }
    static TempDir* dir_;
    static PreparedWalls* walls_;
    static SweepResult* result_;
};

TempDir* ShellSweep::dir_ = nullptr;
PreparedWalls* ShellSweep::walls_ = nullptr;
SweepResult* ShellSweep::result_ = nullptr;

TEST_F(ShellSweep, OneRowPerVoxelAndCloudOnTheNyquistGrid) {
    const SweepResult& r = *result_;
    ASSERT_EQ(r.rows.size(), 6u);
    ASSERT_EQ(r.mesh.size(), 3u);
    EXPECT_NEAR(r.outer_radius, kOuter, 1e-3);
    // The axial range is the wall points' common extent.
    EXPECT_GE(r.x_min, kX0);
    EXPECT_LT(r.x_min, kX0 + 0.01);
    EXPECT_LE(r.x_max, kX1);
    EXPECT_GT(r.x_max, kX1 - 0.01);
    EXPECT_EQ(r.raw_points, walls_->filtered.size());
    EXPECT_FALSE(r.upsampled_on_field);
    const std::vector<double> v = {2.0, 1.0, 0.5};
    for (std::size_t k = 0; k < v.size(); ++k) {
        const MapGrid grid = NyquistGridForVoxel(r.x_min, r.x_max, v[k], r.outer_radius);
        EXPECT_EQ(r.mesh[k].grid, grid);
        // Per v: raw, then upsampled, both on the mesh row's grid.
        EXPECT_EQ(r.rows[2 * k].cloud, SweepCloud::kRaw);
        EXPECT_EQ(r.rows[2 * k + 1].cloud, SweepCloud::kUpsampled);
        // The upsampled cloud at v/3: a lattice point per (v/3)² of wall, both walls.
        const SweepRow& up = r.rows[2 * k + 1];
        EXPECT_DOUBLE_EQ(up.upsampling_spacing, v[k] / 3.0);
        const double area = 2.0 * M_PI * (kInner + kOuter) * (r.x_max - r.x_min);
        EXPECT_NEAR(up.cloud_points, area / std::pow(v[k] / 3.0, 2), 0.02 * up.cloud_points);
        for (const SweepRow* row : {&r.rows[2 * k], &r.rows[2 * k + 1]}) {
            EXPECT_EQ(row->voxel_resolution, v[k]);
            EXPECT_EQ(row->grid, grid);
            const OctreeStats& o = row->octree;
            EXPECT_EQ(o.rays, grid.size());
            EXPECT_EQ(o.voxel2_count + o.zero_count + o.other_count, o.rays);
            EXPECT_EQ(o.max_possible_intersections, o.leaf_count);
            EXPECT_GT(o.branch_count, 0u);
        }
    }
}

TEST_F(ShellSweep, LeafCountsEqualADirectRecountOfOccupiedVoxels) {
    for (const double v : {2.0, 1.0, 0.5}) {
        UpsamplingParams params;
        params.spacing = v / 3.0;
        const auto walls = UpsampleMeshWalls(walls_->inner, walls_->outer, {}, params);
        std::vector<Eigen::Vector3f> upsampled = walls[0].points.points;
        upsampled.insert(upsampled.end(), walls[1].points.points.begin(),
                         walls[1].points.points.end());
        EXPECT_EQ(RowOf(*result_, v, SweepCloud::kRaw).octree.leaf_count,
                  DistinctVoxels(walls_->filtered.points, v))
            << v;
        EXPECT_EQ(RowOf(*result_, v, SweepCloud::kUpsampled).octree.leaf_count,
                  DistinctVoxels(upsampled, v))
            << v;
    }
}

TEST_F(ShellSweep, MeshErrorDoesNotDependOnVoxelSizeWhileOctreeErrorScalesWithIt) {
    for (const SweepMeshRow& mesh : result_->mesh) {
        // Exact hits on facets 0.25 mm wide: the chord error is below a micrometre.
        EXPECT_LT(mesh.vs_truth.rmse, 0.005) << mesh.voxel_resolution;
        EXPECT_LT(mesh.vs_truth.max_abs, 0.01) << mesh.voxel_resolution;
        EXPECT_GT(mesh.coverage, 0.95) << mesh.voxel_resolution;
    }
    const SweepRow& coarse = RowOf(*result_, 2.0, SweepCloud::kUpsampled);
    const SweepRow& fine = RowOf(*result_, 0.5, SweepCloud::kUpsampled);
    EXPECT_GT(coarse.vs_truth.rmse, 2.0 * fine.vs_truth.rmse);
    for (const SweepRow& row : result_->rows) {
        // Voxel centres are within √3·v/2 of the surface on each wall: the error stays below v.
        EXPECT_LT(row.vs_truth.rmse, row.voxel_resolution) << row.voxel_resolution;
        EXPECT_GT(row.vs_truth.pixels, 0u);
        // The mesh reference is the truth here, so both comparisons agree.
        EXPECT_NEAR(row.vs_mesh.rmse, row.vs_truth.rmse, 0.01);
    }
}

// The sub-voxel estimate on the same voxels: the upsampled clouds' mesh normals and the raw
// cloud's mean depth (it has no normals) both put the walls on the cylinders to well under the
// voxel centres' quantisation.
TEST_F(ShellSweep, SurfaceHitErrorIsFarBelowTheVoxelCentres) {
    for (const SweepRow& row : result_->rows) {
        const double v = row.voxel_resolution;
        // Measured: 0.0073 / 0.0025 / 0.0008 mm (raw) and 0.0043 / 0.0011 / 0.0004 mm
        // (upsampled) at v = 2 / 1 / 0.5, against 0.2 to 0.94 mm from the voxel centres.
        EXPECT_LT(row.surface_vs_truth.rmse, 0.005 * v) << v << SweepCloudName(row.cloud);
        EXPECT_LT(row.surface_vs_truth.rmse, 0.02 * row.vs_truth.rmse) << v;
        EXPECT_NEAR(row.surface_vs_mesh.rmse, row.surface_vs_truth.rmse, 1e-4) << v;
        EXPECT_EQ(row.surface_coverage, row.coverage) << v;
        EXPECT_EQ(row.surface_vs_truth.pixels, row.vs_truth.pixels) << v;
        EXPECT_GT(row.surface_seconds, 0.0);
    }
}

TEST_F(ShellSweep, SparseRawCloudLosesRaysAtFineVoxelsLikeThePaper) {
    // 3 points per mm²: a 2 mm voxel holds 12 of them, a 0.5 mm one 0.75.
    const SweepRow& raw_coarse = RowOf(*result_, 2.0, SweepCloud::kRaw);
    const SweepRow& raw_fine = RowOf(*result_, 0.5, SweepCloud::kRaw);
    const SweepRow& up_fine = RowOf(*result_, 0.5, SweepCloud::kUpsampled);
    EXPECT_GT(raw_fine.octree.zero_count, raw_coarse.octree.zero_count);
    EXPECT_GT(raw_fine.octree.zero_count, up_fine.octree.zero_count);
    EXPECT_LT(raw_fine.coverage, up_fine.coverage);
}

TEST_F(ShellSweep, CropsCoverTheMosaicWindow) {
    for (const SweepRow& row : result_->rows) {
        const MapPatch& crop = row.crop;
        EXPECT_EQ(crop.dx, row.grid.dx);
        EXPECT_EQ(crop.rows, row.grid.n_x);  // the whole x range by default
        EXPECT_NEAR(crop.cols * crop.dtheta, 30.0 * M_PI / 180.0, 2.0 * crop.dtheta);
    }
}

TEST_F(ShellSweep, WritesEveryOutputTogether) {
    TempDir out("sweep_out");
    const std::string dir = out.File("sweep");
    const SweepOutputs files = WriteSweepOutputs(*result_, dir);
    // Five figures, each as PNG, SVG and PDF.
    ASSERT_EQ(files.figures.size(), 15u);
    for (std::size_t k = 0; k < files.figures.size(); k += 3) {
        const std::string& figure = files.figures[k];
        const std::string stem = figure.substr(0, figure.size() - 4);
        EXPECT_EQ(files.figures[k + 1], stem + ".svg");
        EXPECT_EQ(files.figures[k + 2], stem + ".pdf");
        const test::Png png = test::ReadPng(figure);
        EXPECT_GT(png.width, 300) << figure;
        EXPECT_GT(png.height, 200) << figure;
        std::ifstream svg(files.figures[k + 1]);
        std::string line;
        std::getline(svg, line);
        EXPECT_EQ(line.rfind("<?xml", 0), 0u) << files.figures[k + 1];
        std::ifstream pdf(files.figures[k + 2], std::ios::binary);
        std::getline(pdf, line);
        EXPECT_EQ(line.rfind("%PDF-", 0), 0u) << files.figures[k + 2];
    }
    std::ifstream csv(files.csv);
    std::string header;
    std::getline(csv, header);
    const auto columns = std::count(header.begin(), header.end(), ',') + 1;
    EXPECT_NE(header.find("voxel2_count"), std::string::npos);
    // The surface estimate's columns come after every earlier one.
    EXPECT_NE(header.find("mesh_cast_seconds,upsampling_seconds,surface_coverage,"
                          "surface_vs_mesh_rmse"),
              std::string::npos)
        << header;
    int lines = 0;
    for (std::string line; std::getline(csv, line); ++lines) {
        EXPECT_EQ(std::count(line.begin(), line.end(), ',') + 1, columns) << line;
    }
    EXPECT_EQ(lines, 6);
    std::ifstream json_file(files.json);
    const nlohmann::json summary = nlohmann::json::parse(json_file);
    EXPECT_EQ(summary["rows"].size(), 6u);
    EXPECT_EQ(summary["rows"][0]["octree"]["leaf_count"], result_->rows[0].octree.leaf_count);
    EXPECT_EQ(summary["rows"][0]["surface"]["vs_truth"]["rmse"].get<double>(),
              result_->rows[0].surface_vs_truth.rmse);
    EXPECT_TRUE(summary["has_truth"].get<bool>());

    // A file where the directory should be: an IoError naming it, and nothing written.
    const std::string blocked = out.File("blocked");
    std::ofstream(blocked) << "x";
    try {
        WriteSweepOutputs(*result_, blocked);
        ADD_FAILURE() << "expected IoError";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("blocked"), std::string::npos) << e.what();
    }
}

// Wall points with normals: the sweep projects its upsampled clouds onto each wall's rebuilt RIMLS
// field, which lie on the analytic cylinders, not on the meshes' chords (0.03 mm in), and leave
// hardly a ray of the octree without a voxel.
TEST(Sweep, UpsampledCloudsLieOnTheRimlsFieldsOfTheWallPoints) {
    std::mt19937 rng(11);
    PreparedWalls walls;
    walls.source = "shell";
    walls.from_points = true;
    walls.inner = test::CylinderWall(kInner, kX0, kX1, 10, 90);
    walls.outer = test::CylinderWall(kOuter, kX0, kX1, 10, 100);
    for (auto [points, radius, sign] : {std::tuple{&walls.reconstruction.inner_points, kInner, -1.0f},
                                        std::tuple{&walls.reconstruction.outer_points, kOuter, 1.0f}}) {
        *points = ScanOfCylinder(radius, 3.0, rng);
        for (const Eigen::Vector3f& p : points->points)
            points->normals.push_back(sign * Eigen::Vector3f(0.0f, p.y(), p.z()).normalized());
    }
    walls.filtered = walls.reconstruction.inner_points;
    SweepParams params;
    params.voxels = {1.5, 0.6};
    params.mask_mesh_coverage = false;
    const SweepResult result = RunSweep(walls, params);
    EXPECT_TRUE(result.upsampled_on_field);
    for (const double v : params.voxels) {
        const SweepRow& up = RowOf(result, v, SweepCloud::kUpsampled);
        EXPECT_DOUBLE_EQ(up.upsampling_spacing, v / 3.0);
        EXPECT_GT(up.upsampling_seconds, 0.0);
        EXPECT_LE(up.octree.zero_count, up.octree.rays / 100) << v;
        EXPECT_GT(up.coverage, 0.9) << v;
    }
    // The cloud itself, made as the sweep makes it, on the analytic radii.
    RimlsField inner_field(walls.reconstruction.inner_points);
    UpsamplingParams up;
    up.spacing = 0.2;
    const UpsampledWall dense =
        UpsampleWall(walls.inner, &inner_field, MaterialSide(Wall::kInner), up);
    double sum_sq = 0.0;
    for (const Eigen::Vector3f& p : dense.points.points) {
        const double e = std::hypot(double{p.y()}, double{p.z()}) - kInner;
        sum_sq += e * e;
    }
    ASSERT_GT(dense.points.size(), 0u);
    EXPECT_LT(std::sqrt(sum_sq / dense.points.size()), 0.01);
}

TEST(Sweep, MeshInputsSweepOnlyTheUpsampledCloud) {
    PreparedWalls walls;
    walls.source = "meshes";
    walls.inner = test::CylinderWall(kInner, kX0, kX1, 40, 314);
    walls.outer = test::CylinderWall(kOuter, kX0, kX1, 40, 352);
    SweepParams params;
    params.voxels = {2.0};
    const SweepResult result = RunSweep(walls, params);
    ASSERT_EQ(result.rows.size(), 1u);
    EXPECT_EQ(result.rows[0].cloud, SweepCloud::kUpsampled);
    EXPECT_EQ(result.raw_points, 0u);
    EXPECT_FALSE(result.has_truth);
    // Mesh extent on x, median outer radius (vertices on the circle).
    EXPECT_NEAR(result.x_min, kX0, 1e-5);
    EXPECT_NEAR(result.x_max, kX1, 1e-5);
    EXPECT_NEAR(result.outer_radius, kOuter, 1e-4);
    EXPECT_GT(result.rows[0].coverage, 0.9);
    // Outputs without a truth map leave the truth cells empty.
    TempDir out("sweep_out");
    const SweepOutputs files = WriteSweepOutputs(result, out.path());
    std::ifstream csv(files.csv);
    std::string header;
    std::string line;
    std::getline(csv, header);
    std::getline(csv, line);
    EXPECT_NE(line.find(",,,,"), std::string::npos) << line;
}

TEST(Sweep, FixedGridIsUsedForEveryVoxelSize) {
    PreparedWalls walls;
    walls.source = "meshes";
    walls.inner = test::CylinderWall(kInner, kX0, kX1, 40, 314);
    walls.outer = test::CylinderWall(kOuter, kX0, kX1, 40, 352);
    SweepParams params;
    params.voxels = {2.0, 1.5};
    params.map_dx = 1.0;
    params.map_dtheta_deg = 2.0;
    const SweepResult result = RunSweep(walls, params);
    ASSERT_EQ(result.rows.size(), 2u);
    EXPECT_EQ(result.rows[0].grid, result.rows[1].grid);
    EXPECT_EQ(result.rows[0].grid.n_theta, 180);
}

TEST(Sweep, RejectsInvalidParamsNamingTheKey) {
    const auto expect_config_error = [](const SweepParams& p, const std::string& key) {
        try {
            p.Validate();
            ADD_FAILURE() << "expected ConfigError for " << key;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
        }
    };
    SweepParams p;
    p.voxels = {};
    expect_config_error(p, "voxels");
    p.voxels = {1.0, -2.0};
    expect_config_error(p, "-2");
    p.voxels = {1.0, 1.0};
    expect_config_error(p, "distinct");
    p = SweepParams{};
    p.map_dx = 0.5;
    expect_config_error(p, "map_dtheta_deg");
    p.map_dtheta_deg = 0.5;
    p.map_dx = -1.0;
    expect_config_error(p, "map_dx");
    p.map_dx = 0.5;
    p.map_dtheta_deg = 100.0;
    expect_config_error(p, "map_dtheta_deg");
    p = SweepParams{};
    p.crop_theta_deg = {200.0, 100.0};
    expect_config_error(p, "crop_theta_deg");
    p = SweepParams{};
    p.crop_x = {20.0, 10.0};
    expect_config_error(p, "crop_x");
    p = SweepParams{};
    p.x_min = 10.0;
    p.x_max = 5.0;
    expect_config_error(p, "x_min");

    PreparedWalls nothing;
    nothing.source = "empty.ply";
    try {
        RunSweep(nothing, SweepParams{});
        ADD_FAILURE() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("empty.ply"), std::string::npos) << e.what();
    }
    PreparedWalls walls;
    walls.inner = test::CylinderWall(kInner, kX0, kX1, 4, 64);
    walls.outer = test::CylinderWall(kOuter, kX0, kX1, 4, 64);
    SweepParams missing_truth;
    missing_truth.voxels = {2.0};
    missing_truth.truth = "/nonexistent/truth.exr";
    EXPECT_THROW(RunSweep(walls, missing_truth), IoError);
}

}  // namespace
}  // namespace pipewall
