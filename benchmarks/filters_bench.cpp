// Filters of paper 1 §2.2–2.3 against their PCL counterparts on one synthetic pipe scan.
// BM_<Filter>_Pipewall runs pipewall's filter, BM_<Filter>_Pcl the PCL filter it must equal.
#include <benchmark/benchmark.h>
#include <pcl/filters/crop_box.h>
#include <pcl/filters/passthrough.h>
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>

#include <cmath>
#include <random>

#include "pipewall/filters/crop_box.h"
#include "pipewall/filters/outlier_removal.h"
#include "pipewall/filters/pass_through.h"
#include "pipewall/filters/point_resolution.h"
#include "pipewall/filters/voxel_grid.h"

namespace {

using pipewall::PointCloud;
using PclCloud = pcl::PointCloud<pcl::PointXYZ>;

constexpr float kRorRadius = 2.0f;  // mm
constexpr int kRorMinNeighbors = 4;
constexpr int kSorMeanK = 10;  // paper 2
constexpr double kSorMultiplier = 2.0;
constexpr float kLeaf = 1.0f;  // mm, paper 1

// 1.5M points on a 1500 mm pipe of radius 275 mm (about 0.6 mm spacing, 0.2 mm noise) plus
// 2,000 scattered outliers.
const PointCloud& Scan() {
    static const PointCloud cloud = [] {
        std::mt19937 rng(1);
        std::uniform_real_distribution<double> unit(0.0, 1.0);
        std::normal_distribution<double> noise(0.0, 0.2);
        PointCloud c;
        for (int i = 0; i < 1500000; ++i) {
            const double x = 1500.0 * unit(rng), t = 2.0 * M_PI * unit(rng), r = 275.0 + noise(rng);
            c.points.emplace_back(x, r * std::cos(t), r * std::sin(t));
        }
        for (int i = 0; i < 2000; ++i) {
            c.points.emplace_back(-50 + 1600 * unit(rng), -330 + 660 * unit(rng),
                                  -330 + 660 * unit(rng));
        }
        return c;
    }();
    return cloud;
}

const PclCloud::Ptr& PclScan() {
    static const PclCloud::Ptr cloud = [] {
        PclCloud::Ptr c(new PclCloud);
        for (const auto& p : Scan().points) c->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
        c->is_dense = true;
        return c;
    }();
    return cloud;
}

void Finish(benchmark::State& state, std::size_t points_out) {
    state.SetItemsProcessed(state.iterations() * std::int64_t(Scan().size()));
    state.counters["points_out"] = double(points_out);
}

void BM_CropBox_Pipewall(benchmark::State& state) {
    pipewall::CropBoxParams params;
    params.min = Eigen::Vector3f(0, -300, -300);
    params.max = Eigen::Vector3f(1500, 300, 300);
    std::size_t out = 0;
    for (auto _ : state) out = pipewall::CropBox(Scan(), params).points_out;
    Finish(state, out);
}
void BM_CropBox_Pcl(benchmark::State& state) {
    pcl::CropBox<pcl::PointXYZ> crop;
    crop.setInputCloud(PclScan());
    crop.setMin(Eigen::Vector4f(0, -300, -300, 1));
    crop.setMax(Eigen::Vector4f(1500, 300, 300, 1));
    PclCloud out;
    for (auto _ : state) crop.filter(out);
    Finish(state, out.size());
}

void BM_PassThrough_Pipewall(benchmark::State& state) {
    pipewall::PassThroughParams params;
    params.field = pipewall::PassThroughField::kX;
    params.min = 100.0;
    params.max = 1400.0;
    std::size_t out = 0;
    for (auto _ : state) out = pipewall::PassThrough(Scan(), params).points_out;
    Finish(state, out);
}
void BM_PassThrough_Pcl(benchmark::State& state) {
    pcl::PassThrough<pcl::PointXYZ> pass;
    pass.setInputCloud(PclScan());
    pass.setFilterFieldName("x");
    pass.setFilterLimits(100.0f, 1400.0f);
    PclCloud out;
    for (auto _ : state) pass.filter(out);
    Finish(state, out.size());
}

void BM_VoxelGrid_Pipewall(benchmark::State& state) {
    pipewall::VoxelGridParams params;
    params.leaf_size = kLeaf;
    std::size_t out = 0;
    for (auto _ : state) out = pipewall::VoxelDownsample(Scan(), params).points_out;
    Finish(state, out);
}
void BM_VoxelGrid_Pcl(benchmark::State& state) {
    pcl::VoxelGrid<pcl::PointXYZ> grid;
    grid.setInputCloud(PclScan());
    grid.setLeafSize(kLeaf, kLeaf, kLeaf);
    PclCloud out;
    for (auto _ : state) grid.filter(out);
    Finish(state, out.size());
}

// Includes the k-d tree build, as PCL's filter() does.
void BM_RadiusOutlier_Pipewall(benchmark::State& state) {
    pipewall::RadiusOutlierParams params;
    params.radius = kRorRadius;
    params.min_neighbors = kRorMinNeighbors;
    std::size_t out = 0;
    for (auto _ : state) out = pipewall::RemoveRadiusOutliers(Scan(), params).points_out;
    Finish(state, out);
}
void BM_RadiusOutlier_Pcl(benchmark::State& state) {
    pcl::RadiusOutlierRemoval<pcl::PointXYZ> ror;
    ror.setInputCloud(PclScan());
    ror.setRadiusSearch(kRorRadius);
    ror.setMinNeighborsInRadius(kRorMinNeighbors);
    pcl::Indices out;
    for (auto _ : state) ror.filter(out);
    Finish(state, out.size());
}

void BM_StatisticalOutlier_Pipewall(benchmark::State& state) {
    pipewall::StatisticalOutlierParams params;
    params.mean_k = kSorMeanK;
    params.multiplier = kSorMultiplier;
    std::size_t out = 0;
    for (auto _ : state) out = pipewall::RemoveStatisticalOutliers(Scan(), params).points_out;
    Finish(state, out);
}
void BM_StatisticalOutlier_Pcl(benchmark::State& state) {
    pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
    sor.setInputCloud(PclScan());
    sor.setMeanK(kSorMeanK);
    sor.setStddevMulThresh(kSorMultiplier);
    pcl::Indices out;
    for (auto _ : state) sor.filter(out);
    Finish(state, out.size());
}

void BM_PointResolution_Pipewall(benchmark::State& state) {
    double resolution = 0.0;
    for (auto _ : state) resolution = pipewall::EstimatePointResolution(Scan());
    state.counters["resolution_mm"] = resolution;
    state.SetItemsProcessed(state.iterations() * std::int64_t(Scan().size()));
}

// Build both inputs before any timing starts.
const bool kWarm = (Scan(), PclScan(), true);

BENCHMARK(BM_CropBox_Pipewall)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CropBox_Pcl)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PassThrough_Pipewall)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PassThrough_Pcl)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_VoxelGrid_Pipewall)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_VoxelGrid_Pcl)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RadiusOutlier_Pipewall)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RadiusOutlier_Pcl)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StatisticalOutlier_Pipewall)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StatisticalOutlier_Pcl)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PointResolution_Pipewall)->Unit(benchmark::kMillisecond);

}  // namespace
