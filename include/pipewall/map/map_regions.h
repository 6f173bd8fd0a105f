#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "pipewall/map/thickness_map.h"

namespace pipewall {

/// 8-connected regions of map pixels (of no data, or of metal loss): θ (columns) wraps around, x
/// (rows) does not, because the pipe is closed circumferentially but has two open ends.
struct MapRegions {
    /// Region index of each pixel, -1 for pixels in no region; grid.size() entries.
    std::vector<int> label;
    /// Pixel indices of each region, in increasing index order.
    std::vector<std::vector<std::size_t>> pixels;
};

/// Labels the 8-connected regions (θ wrapping) of the pixels for which `member(index)` is true.
MapRegions LabelRegions(const MapGrid& grid, const std::function<bool(std::size_t)>& member);

/// Labels the NaN regions of `values` (grid layout, grid.size() entries).
MapRegions LabelNanRegions(const MapGrid& grid, const std::vector<float>& values);

/// Calls `visit(neighbour_index, kernel_weight)` for each in-map 8-neighbour of pixel (i, j),
/// wrapping θ: weight 2 for the edge neighbours and 1 for the corners (paper §5.1 kernel
/// [1 2 1; 2 0 2; 1 2 1]).
template <typename Visit>
void ForEachNeighbour(const MapGrid& grid, int i, int j, Visit&& visit) {
    for (int di = -1; di <= 1; ++di) {
        const int ni = i + di;
        if (ni < 0 || ni >= grid.n_x) continue;
        for (int dj = -1; dj <= 1; ++dj) {
            if (di == 0 && dj == 0) continue;
            const int nj = (j + dj + grid.n_theta) % grid.n_theta;
            visit(grid.Index(ni, nj), (di == 0 || dj == 0) ? 2.0 : 1.0);
        }
    }
}

}  // namespace pipewall
