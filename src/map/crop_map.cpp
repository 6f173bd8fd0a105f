#include "pipewall/map/crop_map.h"

#include <algorithm>
#include <cmath>

#include "core/format.h"
#include "pipewall/error.h"

namespace pipewall {

MapPatch CropMap(const MapGrid& grid, const std::vector<float>& values, double x_min, double x_max,
                 double theta_min, double theta_max) {
    ValidateGrid(grid, "crop");
    if (values.size() != grid.size()) {
        throw InputError("crop: layer has " + std::to_string(values.size()) +
                         " values but the grid " + std::to_string(grid.size()) + " pixels");
    }
    if (!std::isfinite(x_min) || !std::isfinite(x_max) || !(x_min < x_max)) {
        throw ConfigError("crop: x window must be finite with x_min < x_max, got [" +
                          detail::FormatNumber(x_min) + ", " + detail::FormatNumber(x_max) +
                          "] mm");
    }
    const double kTurn = 2.0 * M_PI;
    if (!(theta_min >= 0.0) || !(theta_max <= kTurn * (1.0 + 1e-12)) || !(theta_min < theta_max)) {
        throw ConfigError(
            "crop: theta window must satisfy 0 <= theta_min < theta_max <= 360 deg, "
            "got [" +
            detail::FormatNumber(theta_min * 180.0 / M_PI) + ", " +
            detail::FormatNumber(theta_max * 180.0 / M_PI) + "] deg");
    }
    const int i0 =
        std::max(0, static_cast<int>(std::ceil((x_min - grid.x_start) / grid.dx - 1e-9)));
    const int i1 = std::min(grid.n_x - 1,
                            static_cast<int>(std::floor((x_max - grid.x_start) / grid.dx + 1e-9)));
    const double dtheta = grid.dtheta();
    const int j0 = std::max(0, static_cast<int>(std::ceil(theta_min / dtheta - 1e-9)));
    const int j1 =
        std::min(grid.n_theta - 1, static_cast<int>(std::floor(theta_max / dtheta + 1e-9)));
    if (i0 > i1 || j0 > j1) {
        throw InputError("crop: no map pixel lies in the window x [" + detail::FormatNumber(x_min) +
                         ", " + detail::FormatNumber(x_max) + "] mm, theta [" +
                         detail::FormatNumber(theta_min * 180.0 / M_PI) + ", " +
                         detail::FormatNumber(theta_max * 180.0 / M_PI) + "] deg");
    }
    MapPatch patch;
    patch.x_start = grid.X(i0);
    patch.dx = grid.dx;
    patch.theta_start = grid.Theta(j0);
    patch.dtheta = dtheta;
    patch.rows = i1 - i0 + 1;
    patch.cols = j1 - j0 + 1;
    patch.values.reserve(static_cast<std::size_t>(patch.rows) * patch.cols);
    for (int i = i0; i <= i1; ++i) {
        for (int j = j0; j <= j1; ++j) patch.values.push_back(values[grid.Index(i, j)]);
    }
    return patch;
}

}  // namespace pipewall
