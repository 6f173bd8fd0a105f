#include "pipewall/synth/synth_pipe.h"

namespace pipewall {
namespace {

TriangleMesh MergeWalls(const TriangleMesh& first, const TriangleMesh& second) {
    TriangleMesh merged = first;
    const int offset = static_cast<int>(first.vertices.size());
    merged.vertices.insert(merged.vertices.end(), second.vertices.begin(), second.vertices.end());
    merged.triangles.reserve(first.triangles.size() + second.triangles.size());
    for (const Eigen::Vector3i& t : second.triangles) {
        merged.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
    }
    return merged;
}

}  // namespace

SynthPipe GenerateSynthPipe(const SynthParams& params) {
    params.Validate();
    PipeModel model = MakePipeModel(params);
    DensityField density(params.length, params.density_ratio, params.seed);
    SynthScan scan = SampleScan(model, density, params);
    TriangleMesh outer =
        TessellateWall(model, Wall::kOuter, params.mesh_dx, params.mesh_dtheta_deg);
    TriangleMesh inner =
        TessellateWall(model, Wall::kInner, params.mesh_dx, params.mesh_dtheta_deg);
    TriangleMesh walls = MergeWalls(outer, inner);
    ThicknessMap truth =
        TruthMap(model, GridCovering(0.0, params.length, params.map_dx, params.map_dtheta_deg));
    truth.metadata["seed"] = std::to_string(params.seed);
    return SynthPipe{params,           std::move(model), std::move(density), std::move(scan),
                     std::move(walls), std::move(inner), std::move(outer),   std::move(truth)};
}

}  // namespace pipewall
