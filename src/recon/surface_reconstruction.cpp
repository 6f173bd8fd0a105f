#include "pipewall/recon/surface_reconstruction.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>
#include <utility>

#include "pipewall/error.h"
#include "core/knn.h"
#include "recon/detail/pca_normals.h"
#include "recon/detail/str.h"

namespace pipewall {
namespace {

using detail::Str;

// Unit direction from p to the viewpoint; zero when p is the viewpoint.
Eigen::Vector3d TowardViewpoint(const Eigen::Vector3f& p, const Eigen::Vector3f& viewpoint) {
    const Eigen::Vector3d d = (viewpoint - p).cast<double>();
    const double len = d.norm();
    return len > 0.0 ? Eigen::Vector3d(d / len) : Eigen::Vector3d::Zero();
}

// Local spacing of every sample (see trim_distance_spacing): the nearest-neighbour distance
// averaged over its k nearest samples. Unlike the k-th neighbour distance it is not inflated at
// the boundary of the data, where the neighbourhood is one-sided.
std::vector<float> LocalSpacings(const detail::KNearest& knn) {
    const std::size_t n = knn.indices.size() / knn.k;
    std::vector<float> nearest(n, 0.0f);
    if (knn.k > 1)
        for (std::size_t i = 0; i < n; ++i) nearest[i] = std::sqrt(knn.sq_dists[i * knn.k + 1]);
    std::vector<float> spacing(n);
    for (std::size_t i = 0; i < n; ++i) {
        const std::uint32_t* row = knn.Row(i);
        double sum = 0.0;
        for (int j = 0; j < knn.k; ++j) sum += nearest[row[j]];
        spacing[i] = static_cast<float>(sum / knn.k);
    }
    return spacing;
}

// Drops the triangles with a vertex farther than `factor` local spacings from its nearest sample;
// returns how many. Vertices stay (CleanMesh drops the unreferenced ones).
std::size_t TrimFarTriangles(TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& samples,
                             const std::vector<float>& spacing, double factor) {
    const detail::PointTree tree(samples, detail::kKnnLeafSize);
    std::vector<char> keep(mesh.vertices.size(), 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.vertices.size(), 1024),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t i = r.begin(); i != r.end(); ++i) {
                              std::uint32_t j = 0;
                              float sq = 0.0f;
                              tree.Nearest(mesh.vertices[i], 1, &j, &sq);
                              const double limit = factor * spacing[j];
                              keep[i] = static_cast<double>(sq) <= limit * limit;
                          }
                      });
    const std::size_t before = mesh.triangles.size();
    mesh.triangles.erase(std::remove_if(mesh.triangles.begin(), mesh.triangles.end(),
                                        [&](const Eigen::Vector3i& t) {
                                            return !keep[t[0]] || !keep[t[1]] || !keep[t[2]];
                                        }),
                         mesh.triangles.end());
    return before - mesh.triangles.size();
}

}  // namespace

void SurfaceReconstructionParams::Validate() const {
    normals.Validate();
    rimls.Validate();
    marching_cubes.Validate();
    cleanup.Validate();
    if (!viewpoint.allFinite())
        throw ConfigError("recon.surface: viewpoint must be finite, got (" + Str(viewpoint.x()) +
                          ", " + Str(viewpoint.y()) + ", " + Str(viewpoint.z()) + ")");
    if (!(trim_distance_spacing >= 0.0))
        throw ConfigError("recon.surface: trim_distance_spacing must be >= 0, got " +
                          Str(trim_distance_spacing));
    if (!(cell_size_spacing > 0.0))
        throw ConfigError("recon.surface: cell_size_spacing must be > 0, got " +
                          Str(cell_size_spacing));
}

SurfaceReconstruction ReconstructSurface(const PointCloud& cloud,
                                         const SurfaceReconstructionParams& params) {
    params.Validate();
    const std::size_t n = cloud.size();
    const std::size_t needed = static_cast<std::size_t>(std::max(3, params.rimls.min_neighbors));
    if (n < needed)
        throw InputError("recon.surface: at least " + Str(needed) + " points are needed, got " +
                         Str(n));
    for (std::size_t i = 0; i < n; ++i)
        if (!cloud.points[i].allFinite())
            throw InputError("recon.surface: point " + Str(i) + " is not finite");

    SurfaceReconstruction out;
    PointCloud oriented;
    oriented.points = cloud.points;
    const detail::KNearest knn = detail::FindKNearest(oriented.points, params.normals.k);
    // Coincident neighbours give no plane: the view direction is the best guess left.
    oriented.normals = detail::FitPcaNormals(oriented.points, knn, [&](std::size_t i) {
        return TowardViewpoint(oriented.points[i], params.viewpoint);
    });
    out.normals = detail::OrientByPrior(
        oriented, params.normals.unsure_threshold, knn,
        [&](std::size_t i) { return TowardViewpoint(oriented.points[i], params.viewpoint); });

    const RimlsField field(oriented, params.rimls);
    out.mean_spacing = field.mean_spacing();
    const double s = out.mean_spacing;
    if (!(s > 0.0))
        throw InputError("recon.surface: the points have no spacing (all coincident), got " +
                         Str(s));

    MarchingCubesParams mc = params.marching_cubes;
    mc.cell_size = params.cell_size_spacing * s;
    MarchingCubesResult extracted = ExtractIsoSurface(field, mc);
    out.mc = extracted.report;
    if (params.trim_distance_spacing > 0.0)
        out.trimmed_triangles = TrimFarTriangles(extracted.mesh, oriented.points,
                                                 LocalSpacings(knn), params.trim_distance_spacing);

    MeshCleanupParams cleanup = params.cleanup;
    cleanup.min_component_area = params.cleanup.min_component_area * s * s;
    out.cleanup = CleanMesh(extracted.mesh, cleanup);
    out.mesh = std::move(extracted.mesh);
    return out;
}

}  // namespace pipewall
