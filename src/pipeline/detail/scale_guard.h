#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/pipeline/pipeline.h"

namespace pipewall::detail {

/// Where points lie in the pipe frame, for estimating what a run will need from them.
struct PipeExtent {
    double x_min = 0.0;
    double x_max = 0.0;
    double outer_radius = 0.0;  ///< 90th percentile of the points' distance from the axis
    double mid_radius = 0.0;    ///< median distance from the axis
    double points = 0.0;
};

/// Whether the run decimates the meshes it writes (output.meshes and output.mesh_tolerance > 0).
bool Decimates(const PipelineConfig& config);

/// The extent of all the points of `clouds` (each in the pipe frame).
PipeExtent MeasureExtent(const std::vector<const std::vector<Eigen::Vector3f>*>& clouds);

/// summary.json's `scale_estimate`.
nlohmann::json ScaleEstimateJson(const ScaleEstimate& estimate);

/// Estimates the map from `extent` (a scan's points or a mesh's vertices in the pipe frame) and
/// the config's map settings, and throws ConfigError naming the map key, the estimate and the
/// limit when it exceeds `limits.memory_gib`; then the same, naming output.mesh_tolerance, for the
/// map and meshes plus the decimation of `estimate.decimated_triangles`.
void CheckMapScale(const PipelineConfig& config, const PipeExtent& extent, double default_dx,
                   ScaleEstimate& estimate);

/// The same for the exact grid, once it is resolved (before any ray is cast).
void CheckMapGrid(const PipelineConfig& config, const MapGrid& grid, ScaleEstimate& estimate);

/// Estimates the marching cubes of both walls from the filtered points' extent and the
/// reconstruction settings; throws ConfigError naming the reconstruction key when the estimate
/// exceeds `limits.memory_gib`, or output.mesh_tolerance when decimating the meshes it estimates
/// would.
void CheckReconstructionScale(const PipelineConfig& config, const PipeExtent& filtered,
                              ScaleEstimate& estimate);

}  // namespace pipewall::detail
