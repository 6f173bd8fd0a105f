#include "pipewall/recon/wall_reconstruction.h"

#include <tbb/parallel_invoke.h>

#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>

#include "core/timing.h"
#include "pipewall/error.h"
#include "recon/detail/wall_normals.h"

namespace pipewall {
namespace {

using Clock = std::chrono::steady_clock;

MarchingCubesParams ExtractorParams(const ReconstructionParams& params, double mean_spacing) {
    MarchingCubesParams mc = params.marching_cubes;
    if (params.grid_resolution > 0) {
        mc.grid_resolution = params.grid_resolution;
        mc.cell_size = 0.0;
    } else {
        mc.cell_size = std::isnan(params.cell_size) ? params.cell_size_spacing * mean_spacing
                                                    : params.cell_size;
    }
    return mc;
}

TriangleMesh ReconstructWall(PointCloud& points, Wall wall, const ReconstructionParams& params,
                             const UpsamplingParams* upsampling,
                             const ReconstructionProgress& progress,
                             WallReconstructionReport& report, PointCloud& upsampled) {
    const auto report_progress = [&](double fraction) {
        if (progress) progress("wall", fraction);
    };
    report_progress(0.0);
    report.sheet = RemoveOffSheetPoints(points, wall, params.sheet);
    report.points = points.size();
    auto t = Clock::now();
    detail::KNearest neighbours;
    report.normals = detail::EstimateWallNormals(points, wall, params.normals, neighbours);
    report.normals_seconds = detail::SecondsSince(t);
    report_progress(0.1);

    t = Clock::now();
    const RimlsField field(points, params.rimls, neighbours);
    report.field_seconds = detail::SecondsSince(t);
    report.mean_spacing = field.mean_spacing();
    report.mean_h = field.mean_h();

    const double extract_share = upsampling ? 0.6 : 0.85;
    MarchingCubesResult extracted = ExtractIsoSurface(
        field, ExtractorParams(params, field.mean_spacing()),
        [&](double fraction) { report_progress(0.1 + extract_share * fraction); });
    report.marching_cubes = extracted.report;
    report.cleanup = CleanMesh(extracted.mesh, params.cleanup);
    // While the field still exists: rebuilding it later would cost as much as its first build.
    if (upsampling && !extracted.mesh.empty()) {
        UpsampledWall dense = UpsampleWall(extracted.mesh, &field, MaterialSide(wall), *upsampling,
                                           [&](double f) { report_progress(0.7 + 0.3 * f); });
        report.upsampling = dense.report;
        upsampled = std::move(dense.points);
    }
    report_progress(1.0);
    return std::move(extracted.mesh);
}

// Both walls' progress as one stage: they are reconstructed at the same time.
class WallsProgress {
   public:
    explicit WallsProgress(const ReconstructionProgress& progress) : progress_(progress) {}

    ReconstructionProgress For(int wall) {
        if (!progress_) return {};
        return [this, wall](const std::string&, double fraction) {
            const std::lock_guard<std::mutex> lock(mutex_);
            fractions_[wall] = fraction;
            progress_("walls", 0.5 * (fractions_[0] + fractions_[1]));
        };
    }

   private:
    const ReconstructionProgress& progress_;
    std::mutex mutex_;
    double fractions_[2] = {0.0, 0.0};
};

// The walls are processed separately so that opposite-facing samples never share a support, and
// side by side: each wall's serial steps (tree builds, its field's grid, the mesh clean-up) then
// overlap the other's parallel ones.
void ReconstructBothWalls(WallReconstruction& result, const ReconstructionParams& params,
                          const ReconstructionProgress& progress,
                          const UpsamplingParams* upsampling) {
    result.upsampled = upsampling != nullptr;
    WallsProgress walls_progress(progress);
    // Each wall's failure is kept, so that the inner wall's is reported first whichever thread
    // fails first.
    std::exception_ptr inner_error, outer_error;
    const auto reconstruct = [&](PointCloud& points, Wall wall, int slot,
                                 WallReconstructionReport& report, PointCloud& upsampled,
                                 TriangleMesh& mesh, std::exception_ptr& error) {
        try {
            mesh = ReconstructWall(points, wall, params, upsampling, walls_progress.For(slot),
                                   report, upsampled);
        } catch (...) {
            error = std::current_exception();
        }
    };
    tbb::parallel_invoke(
        [&] {
            reconstruct(result.inner_points, Wall::kInner, 0, result.inner_report,
                        result.inner_upsampled, result.inner, inner_error);
        },
        [&] {
            reconstruct(result.outer_points, Wall::kOuter, 1, result.outer_report,
                        result.outer_upsampled, result.outer, outer_error);
        });
    if (inner_error) std::rethrow_exception(inner_error);
    if (outer_error) std::rethrow_exception(outer_error);
    if (result.inner.empty() || result.outer.empty()) {
        throw InputError(std::string("reconstruction: the ") +
                         (result.inner.empty() ? "inner" : "outer") +
                         " wall produced no surface; are both walls in the scan?");
    }
}

}  // namespace

void ReconstructionParams::Validate() const {
    classify.Validate();
    sheet.Validate();
    normals.Validate();
    rimls.Validate();
    marching_cubes.Validate();
    cleanup.Validate();
    if (!std::isnan(cell_size) && !(cell_size > 0)) {
        throw ConfigError("reconstruction.cell_size: must be > 0 or null, got " +
                          std::to_string(cell_size));
    }
    if (!(cell_size_spacing > 0)) {
        throw ConfigError("reconstruction.cell_size_spacing: must be > 0, got " +
                          std::to_string(cell_size_spacing));
    }
    if (grid_resolution < 0) {
        throw ConfigError("reconstruction.grid_resolution: must be >= 0, got " +
                          std::to_string(grid_resolution));
    }
}

WallReconstruction ReconstructWalls(const PointCloud& filtered, const ReconstructionParams& params,
                                    const ReconstructionProgress& progress,
                                    const UpsamplingParams* upsampling) {
    params.Validate();
    if (upsampling) upsampling->Validate();
    WallReconstruction result;
    auto t = Clock::now();
    if (progress) progress("classify", 0.0);
    WallLabels labels = ClassifyWallPoints(filtered, params.classify);
    std::tie(result.inner_points, result.outer_points) = SplitByWall(filtered, labels);
    labels.labels.clear();
    labels.labels.shrink_to_fit();
    result.labels_summary = std::move(labels);
    result.classify_seconds = detail::SecondsSince(t);
    if (progress) progress("classify", 1.0);

    ReconstructBothWalls(result, params, progress, upsampling);
    return result;
}

WallReconstruction ReconstructGivenWalls(PointCloud inner, PointCloud outer,
                                         const ReconstructionParams& params,
                                         const ReconstructionProgress& progress,
                                         const UpsamplingParams* upsampling) {
    params.Validate();
    if (upsampling) upsampling->Validate();
    WallReconstruction result;
    result.labels_summary.inner_count = inner.size();
    result.labels_summary.outer_count = outer.size();
    result.inner_points = std::move(inner);
    result.outer_points = std::move(outer);
    ReconstructBothWalls(result, params, progress, upsampling);
    return result;
}

}  // namespace pipewall
