// The per-pixel σ, provenance, normal thickness and metal loss of a run, against the analytic pipe.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/synth/synth_pipe.h"
#include "scratch_dir.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

struct Case {
    double noise;
    unsigned seed;
};

class RunSigma : public ::testing::TestWithParam<Case> {
   protected:
    void SetUp() override {
        dir_ = test::ScratchDir("pipewall_sigma_test");
        fs::remove_all(dir_);
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }
    fs::path dir_;
};

// σ is a claim about the error: held to it on scans of known noise, pixel by pixel.
TEST_P(RunSigma, ErrorsStayWithinThreeSigmaAndSigmaIsNotWide) {
    SynthParams p;
    p.length = 40.0;
    p.outer_radius = 120.0;
    p.points = 250000;
    p.noise = GetParam().noise;
    p.seed = GetParam().seed;
    p.outer_pits = 3;
    p.inner_pits = 2;
    p.holes = 2;
    p.hole_radius_min = 2.0;
    p.hole_radius_max = 4.0;
    p.ovality = 0.002;
    const SynthPipe pipe = GenerateSynthPipe(p);
    const std::string scan = (dir_ / "scan.ply").string();
    WritePointCloud(scan, pipe.scan.cloud);
    RunOptions options;
    options.inputs = {scan};
    options.output_dir = (dir_ / "out").string();
    const PipelineConfig config = LoadPipelineConfig(
        "", {"map.x_min=0", "map.x_max=40", "map.dx=0.5", "map.dtheta_deg=0.25"});
    const RunReport report = RunPipeline(config, options);
    const ThicknessMap map = ReadThicknessExr(report.map_path);
    ASSERT_EQ(map.sigma.size(), map.grid.size());
    ASSERT_EQ(map.provenance.size(), map.grid.size());

    std::size_t compared = 0, within = 0, filled = 0, filled_within = 0;
    double sum_sq = 0.0;
    std::vector<float> sigmas;
    for (int i = 0; i < map.grid.n_x; ++i)
        for (int j = 0; j < map.grid.n_theta; ++j) {
            const std::size_t k = map.grid.Index(i, j);
            const auto source = static_cast<PixelSource>(map.provenance[k]);
            ASSERT_EQ(std::isfinite(map.thickness[k]),
                      source == PixelSource::kMeasured || source == PixelSource::kHoleFilled);
            ASSERT_EQ(map.filled[k] != 0, source == PixelSource::kHoleFilled);
            if (!std::isfinite(map.thickness[k])) continue;
            ASSERT_TRUE(std::isfinite(map.sigma[k])) << "pixel " << i << ", " << j;
            const double error = map.thickness[k] - pipe.model.Thickness(map.grid.X(i), map.grid.Theta(j));
            const bool ok = std::abs(error) <= 3.0 * map.sigma[k];
            ++compared;
            within += ok;
            sum_sq += error * error;
            sigmas.push_back(map.sigma[k]);
            if (source == PixelSource::kHoleFilled) {
                ++filled;
                filled_within += ok;
            }
        }
    ASSERT_GT(compared, map.grid.size() * 9 / 10);
    EXPECT_GE(double(within) / compared, 0.99);
    const double rmse = std::sqrt(sum_sq / compared);
    std::nth_element(sigmas.begin(), sigmas.begin() + sigmas.size() / 2, sigmas.end());
    const double median_sigma = sigmas[sigmas.size() / 2];
    // Measured: 1.03-1.16 × RMSE at noise 0.02-0.1 mm.
    EXPECT_LE(median_sigma, 2.0 * rmse);
    EXPECT_GE(median_sigma, 0.7 * rmse);
    ASSERT_GT(filled, 0u);
    EXPECT_GE(double(filled_within) / filled, 0.95);

    std::ifstream summary_file(report.summary_path);
    const nlohmann::json summary = nlohmann::json::parse(summary_file);
    // The noise of the voxel-grid points, each the mean of a few scan points.
    const double outer_noise = summary["sigma"]["outer_noise"].get<double>();
    EXPECT_LT(outer_noise, p.noise);
    EXPECT_GT(outer_noise, p.noise / 4.0);
    EXPECT_EQ(summary["provenance_pixels"]["hole-filled"].get<std::size_t>(), filled);
}

INSTANTIATE_TEST_SUITE_P(Noise, RunSigma,
                         ::testing::Values(Case{0.02, 21}, Case{0.05, 22}, Case{0.1, 23}),
                         [](const auto& info) { return "seed" + std::to_string(info.param.seed); });

}  // namespace
}  // namespace pipewall
