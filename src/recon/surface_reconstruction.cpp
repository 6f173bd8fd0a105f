#include "pipewall/recon/surface_reconstruction.h"

#include <algorithm>
#include <sstream>
#include <string>
#include <utility>

#include "pipewall/error.h"
#include "recon/detail/knn.h"
#include "recon/detail/pca_normals.h"

namespace pipewall {
namespace {

template <class T>
std::string Str(T v) {
    std::ostringstream s;
    s << v;
    return s.str();
}

// Unit direction from p to the viewpoint; zero when p is the viewpoint.
Eigen::Vector3d TowardViewpoint(const Eigen::Vector3f& p, const Eigen::Vector3f& viewpoint) {
    const Eigen::Vector3d d = (viewpoint - p).cast<double>();
    const double len = d.norm();
    return len > 0.0 ? Eigen::Vector3d(d / len) : Eigen::Vector3d::Zero();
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

    MeshCleanupParams cleanup = params.cleanup;
    cleanup.min_component_area = params.cleanup.min_component_area * s * s;
    out.cleanup = CleanMesh(extracted.mesh, cleanup);
    out.mesh = std::move(extracted.mesh);
    return out;
}

}  // namespace pipewall
