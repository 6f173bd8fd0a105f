#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "pipewall/map/thickness_map.h"

namespace pipewall::detail {

/// The four pixels of a grid around (x, θ) and their bilinear weights in (x, θ), θ wrapping
/// around; weights of 0 mark taps that do not count.
struct BilinearTaps {
    std::size_t index[4] = {0, 0, 0, 0};
    double weight[4] = {0.0, 0.0, 0.0, 0.0};
};

/// Fills `taps` for (x, θ) on `grid` (θ in radians, any value) and returns true, or returns false
/// when x lies outside the rows' range [X(0), X(n_x − 1)] (rows exactly on the first or last row
/// count as inside, despite rounding in (x − x0)/dx).
inline bool BilinearTapsAt(const MapGrid& grid, double x, double theta, BilinearTaps& taps) {
    constexpr double kTolerance = 1e-9;
    const double u = (x - grid.x_start) / grid.dx;
    if (!(u >= -kTolerance && u <= (grid.n_x - 1) + kTolerance)) return false;
    const int i0 = std::clamp(static_cast<int>(std::floor(u)), 0, std::max(0, grid.n_x - 2));
    const double fu = grid.n_x == 1 ? 0.0 : std::clamp(u - i0, 0.0, 1.0);
    const double w = theta / grid.dtheta();
    const double wf = std::floor(w);
    const double fw = w - wf;
    const int j0 = static_cast<int>(((static_cast<long long>(wf) % grid.n_theta) + grid.n_theta) %
                                    grid.n_theta);
    const int j1 = (j0 + 1) % grid.n_theta;
    const int i1 = std::min(i0 + 1, grid.n_x - 1);
    taps.index[0] = grid.Index(i0, j0);
    taps.index[1] = grid.Index(i0, j1);
    taps.index[2] = grid.Index(i1, j0);
    taps.index[3] = grid.Index(i1, j1);
    taps.weight[0] = (1 - fu) * (1 - fw);
    taps.weight[1] = (1 - fu) * fw;
    taps.weight[2] = fu * (1 - fw);
    taps.weight[3] = fu * fw;
    return true;
}

}  // namespace pipewall::detail
