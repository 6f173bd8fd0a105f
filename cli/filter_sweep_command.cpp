// `pipewall filter-sweep`: the evaluation of Dziubich et al. (paper 2, Figs. 4-9) — cloud size
// and processing frequency of each frame filter over its parameter, pipewall and PCL side by side.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

#include "commands.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/reference/pcl_frame_filters.h"
#include "pipewall/plot/line_plot.h"
#include "pipewall/stream/filter_sweep_settings.h"
#include "pipewall/stream/organized_filters.h"
#include "pipewall/stream/synthetic_frame.h"
#include "setting_flags.h"

namespace pipewall::cli {

namespace {

constexpr double kCameraHz = 30.0;

struct SweepOptions {
    std::string output;
    std::vector<std::string> frames;
    FilterSweepParams params;
};

struct Sweep {
    std::string name;       // file stem
    std::string parameter;  // swept parameter, with unit
    std::vector<double> values;
    FrameFilterParams (*make)(double);
};

const std::vector<Sweep>& Sweeps() {
    static const std::vector<Sweep> sweeps = {
        {"voxelgrid_leaf", "leaf size [mm]", {5, 10, 20, 50, 100, 200, 500},
         [](double v) -> FrameFilterParams { return VoxelGridParams{v}; }},
        {"passthrough_range", "z_max of range [0, z_max] [mm]",
         {500, 750, 1000, 1250, 1500, 2000, 2500, 3000, 4000},
         [](double v) -> FrameFilterParams {
             return PassThroughParams{PassThroughField::kZ, 0.0, v, false};
         }},
        {"sor_m_k10", "multiplier m (K = 10)", {0.05, 0.1, 0.25, 0.5, 1, 1.5, 2, 3},
         [](double v) -> FrameFilterParams {
             StatisticalOutlierParams p;
             p.mean_k = 10;
             p.multiplier = v;
             return p;
         }},
        {"ror_r_k25", "radius r [mm] (K = 25)", {5, 10, 20, 30, 50, 70, 100},
         [](double v) -> FrameFilterParams {
             RadiusOutlierParams p;
             p.radius = v;
             p.min_neighbors = 25;
             return p;
         }},
        {"ror_k_r50", "neighbours K (r = 50 mm)", {5, 10, 25, 50, 100, 200},
         [](double v) -> FrameFilterParams {
             RadiusOutlierParams p;
             p.radius = 50;
             p.min_neighbors = static_cast<int>(v);
             return p;
         }},
        {"ror_k_r100", "neighbours K (r = 100 mm)", {5, 10, 25, 50, 100, 200},
         [](double v) -> FrameFilterParams {
             RadiusOutlierParams p;
             p.radius = 100;
             p.min_neighbors = static_cast<int>(v);
             return p;
         }},
    };
    return sweeps;
}

// A frame and the name its rows and series go by.
using NamedFrame = std::pair<std::string, Frame>;

std::vector<NamedFrame> LoadSweepFrames(const SweepOptions& options) {
    std::vector<NamedFrame> frames;
    for (const auto& path : options.frames) {
        frames.emplace_back(std::filesystem::path(path).stem().string(), ReadFrame(path));
    }
    for (int i = 0; i < options.params.synthetic; ++i) {
        SyntheticFrameParams params;
        params.seed = static_cast<std::uint32_t>(i + 1);
        frames.emplace_back("synthetic_" + std::to_string(i), MakeSyntheticFrame(params));
    }
    if (frames.empty()) throw ConfigError("filter-sweep: no frames, got 0 (use --frame or --synthetic)");
    return frames;
}

std::ofstream OpenSweepCsv(const std::filesystem::path& path) {
    std::ofstream csv(path);
    if (!csv) throw IoError("filter-sweep: cannot write " + path.string() + ", got no file");
    csv << "sweep,parameter,value,implementation,frame,points_in,points_out,size_pct,seconds,hz,"
           "frequency_pct,tree_fallbacks\n";
    return csv;
}

struct Implementation {
    FrameFilterFunction filter;
    std::string name;  // "pcl" or "pipewall"
};

std::vector<Implementation> Implementations(const SweepOptions& options) {
    std::vector<Implementation> implementations = {{FrameFilterFunction(FilterFrame), "pipewall"}};
    if (!options.params.no_pcl) implementations.push_back({FilterFrameWithPcl, "pcl"});
    return implementations;
}

// One filter run `repeats` times on one frame; on an InputError, ok is false and the fields
// hold what the runs before it left.
struct SweepPoint {
    FrameFilterResult result;
    double seconds = 0.0;  // per run
    double size_pct = std::numeric_limits<double>::quiet_NaN();
    bool ok = true;
};

SweepPoint MeasurePoint(const Sweep& sweep, double value, const Implementation& implementation,
                        const Frame& frame, int repeats) {
    const FrameFilterParams params = sweep.make(value);
    SweepPoint point;
    try {
        for (int r = 0; r < repeats; ++r) {
            point.result = implementation.filter(frame, params);
            point.seconds += point.result.seconds;
        }
        point.seconds /= repeats;
        point.size_pct = 100.0 * point.result.points_out / point.result.points_in;
    } catch (const InputError& e) {
        std::cerr << sweep.name << " " << value << " " << implementation.name << ": " << e.what()
                  << "\n";
        point.ok = false;
    }
    return point;
}

// Series name -> y values, one per swept value.
using SweepCurves = std::map<std::string, std::vector<double>>;

struct SweepResults {
    SweepCurves size, frequency;
};

// Measures every implementation on every frame over the sweep's values; writes a CSV row and
// a progress line per point.
SweepResults MeasureSweep(const Sweep& sweep, const std::vector<Implementation>& implementations,
                          const std::vector<NamedFrame>& frames, const SweepOptions& options,
                          std::ostream& csv) {
    SweepResults results;
    for (const Implementation& implementation : implementations) {
        const bool pcl = implementation.name == "pcl";
        for (std::size_t f = 0; f < frames.size(); ++f) {
            if (pcl && options.params.pcl_frames >= 0 &&
                f >= static_cast<std::size_t>(options.params.pcl_frames)) {
                break;
            }
            const auto& [frame_name, frame] = frames[f];
            const std::string series = implementation.name + " " + frame_name;
            for (double value : sweep.values) {
                // PCL is slow on the outlier filters: one run is enough to rank it.
                const SweepPoint point = MeasurePoint(sweep, value, implementation, frame,
                                                      pcl ? 1 : options.params.repeats);
                const double hz =
                    point.ok ? 1.0 / point.seconds : std::numeric_limits<double>::quiet_NaN();
                const double frequency_pct = std::min(100.0, 100.0 * hz / kCameraHz);
                results.size[series].push_back(point.size_pct);
                results.frequency[series].push_back(point.ok ? frequency_pct : hz);
                // The parameter label holds commas: quoted.
                csv << sweep.name << ",\"" << sweep.parameter << "\"," << value << ","
                    << implementation.name << "," << frame_name << "," << point.result.points_in
                    << "," << point.result.points_out << "," << point.size_pct << ","
                    << point.seconds << "," << hz << "," << frequency_pct << ","
                    << point.result.tree_fallbacks << std::endl;
                std::cout << sweep.name << " " << value << " " << series << ": size "
                          << point.size_pct << " %, " << hz << " Hz\n";
            }
        }
    }
    return results;
}

std::vector<PlotSeries> PlotSeriesOf(const Sweep& sweep, const SweepCurves& curves) {
    std::vector<PlotSeries> series;
    for (const auto& [name, y] : curves) {
        PlotSeries s;
        s.name = name;
        s.x = sweep.values;
        s.y = y;
        if (name.rfind("pcl", 0) == 0) s.style = LineStyle::kDashed;
        series.push_back(std::move(s));
    }
    return series;
}

// The sweep's size and frequency charts.
void WriteSweepCharts(const Sweep& sweep, const SweepResults& results, const std::string& output) {
    for (int chart = 0; chart < 2; ++chart) {
        const std::vector<PlotSeries> series =
            PlotSeriesOf(sweep, chart == 0 ? results.size : results.frequency);
        LinePlotOptions plot;
        plot.title = sweep.name + (chart == 0 ? ": cloud size" : ": processing frequency");
        plot.x_label = sweep.parameter;
        plot.y_label = chart == 0 ? "size [% of unfiltered]" : "frequency [% of 30 Hz]";
        plot.width_px = 1100;
        plot.y_min = 0.0;
        plot.y_max = 105.0;
        const std::string stem = sweep.name + (chart == 0 ? "_size" : "_frequency");
        // SVG and PDF beside the PNG: these charts go into papers.
        for (const FigureFormat format :
             {FigureFormat::kPng, FigureFormat::kSvg, FigureFormat::kPdf}) {
            plot.format = format;
            WriteLinePlot(
                (std::filesystem::path(output) / (stem + FigureExtension(format))).string(),
                series, plot);
        }
    }
}

int RunFilterSweep(const SweepOptions& options) {
    const std::vector<NamedFrame> frames = LoadSweepFrames(options);
    CreateOutputDirectory(options.output);
    // Rows are flushed as they come so that a long run can be followed (and is not lost);
    // the complete file is renamed into place at the end.
    const std::filesystem::path csv_path =
        std::filesystem::path(options.output) / "filter_sweep.csv";
    const std::filesystem::path partial_path = csv_path.string() + ".partial";
    std::ofstream csv = OpenSweepCsv(partial_path);
    const std::vector<Implementation> implementations = Implementations(options);
    for (const Sweep& sweep : Sweeps()) {
        const SweepResults results = MeasureSweep(sweep, implementations, frames, options, csv);
        WriteSweepCharts(sweep, results, options.output);
    }
    csv.close();
    if (!csv) throw IoError("filter-sweep: writing " + partial_path.string() + " failed, got a short file");
    std::filesystem::rename(partial_path, csv_path);
    std::cout << "wrote " << options.output << "/filter_sweep.csv and 12 charts, each as PNG, SVG and PDF\n";
    return 0;
}

}  // namespace

Action AddFilterSweepCommand(CLI::App& app) {
    CLI::App* cmd = app.add_subcommand(
        "filter-sweep", "Paper 2's filter evaluation: size and frequency over each parameter");
    auto options = std::make_shared<SweepOptions>();
    cmd->add_option("-o,--output", options->output, "Output directory")->required();
    cmd->add_option("--frame", options->frames,
                    "Frame file (organized .pcd or 16-bit depth image), repeatable");
    auto settings = std::make_shared<CommandSettings>(*cmd, FilterSweepSettings(),
                                                      "Filter-sweep settings JSON");
    return [options, settings] {
        options->params = LoadFilterSweepParams(settings->file(), settings->Assignments());
        return RunFilterSweep(*options);
    };
}

}  // namespace pipewall::cli
