#pragma once

#include "core/knn.h"
#include "pipewall/recon/normals.h"

namespace pipewall::detail {

/// EstimateWallNormals, also handing back the kept points' k nearest neighbours (params.k, self
/// first, FindKNearest's layout) so that the wall's RIMLS field need not search them again.
NormalsReport EstimateWallNormals(PointCloud& wall_points, Wall wall, const NormalParams& params,
                                  KNearest& kept_neighbours);

}  // namespace pipewall::detail
