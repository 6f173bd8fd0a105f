#include "pipewall/map/resample_map.h"

#include <cmath>
#include <string>

#include "pipewall/error.h"

namespace pipewall {

ThicknessMap ResampleMap(const ThicknessMap& source, const MapGrid& grid) {
    ValidateGrid(grid, "resample");
    const MapGrid& s = source.grid;
    ValidateGrid(s, "resample: source");
    if (source.thickness.size() != s.size()) {
        throw InputError("resample: source thickness has " +
                         std::to_string(source.thickness.size()) + " values but its grid " +
                         std::to_string(s.size()) + " pixels");
    }
    const bool holes = source.hole_mask.size() == s.size();
    ThicknessMap out = ThicknessMap::Empty(grid, false);
    out.metadata = source.metadata;
    if (holes) out.hole_mask.assign(grid.size(), 0);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            BilinearTaps taps;
            // Outside the source rows' x range the whole target row stays no data.
            if (!BilinearTapsAt(s, grid.X(i), grid.Theta(j), taps)) break;
            double value = 0.0;
            bool finite = true;
            bool in_hole = false;
            for (int t = 0; t < 4; ++t) {
                if (taps.weight[t] == 0.0) continue;
                const float v = source.thickness[taps.index[t]];
                finite = finite && std::isfinite(v);
                value += taps.weight[t] * v;
                in_hole = in_hole || (holes && source.hole_mask[taps.index[t]]);
            }
            const std::size_t p = grid.Index(i, j);
            if (finite) out.thickness[p] = static_cast<float>(value);
            if (holes) out.hole_mask[p] = in_hole ? 1 : 0;
        }
    }
    return out;
}

}  // namespace pipewall
