#pragma once

#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/plot/map_figure.h"

namespace pipewall {

/// The pixels of `values` (one layer on `grid`) whose centres lie in [x_min, x_max] ×
/// [theta_min, theta_max] (mm, radians; 0 <= theta_min < theta_max <= 2π, the window does not
/// wrap through θ = 0). Throws InputError when `values` does not match the grid or no pixel centre
/// lies in the window, ConfigError for an empty or out-of-range window.
MapPatch CropMap(const MapGrid& grid, const std::vector<float>& values, double x_min, double x_max,
                 double theta_min, double theta_max);

}  // namespace pipewall
