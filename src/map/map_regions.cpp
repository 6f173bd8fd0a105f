#include "pipewall/map/map_regions.h"

#include <algorithm>
#include <cmath>

namespace pipewall {

MapRegions LabelRegions(const MapGrid& grid, const std::function<bool(std::size_t)>& member) {
    MapRegions regions;
    regions.label.assign(grid.size(), -1);
    std::vector<bool> seen(grid.size(), false);
    std::vector<std::size_t> stack;
    for (std::size_t start = 0; start < grid.size(); ++start) {
        if (seen[start] || !member(start)) continue;
        const int id = static_cast<int>(regions.pixels.size());
        std::vector<std::size_t>& members = regions.pixels.emplace_back();
        seen[start] = true;
        stack.push_back(start);
        while (!stack.empty()) {
            const std::size_t p = stack.back();
            stack.pop_back();
            regions.label[p] = id;
            members.push_back(p);
            const int i = static_cast<int>(p / grid.n_theta);
            const int j = static_cast<int>(p % grid.n_theta);
            ForEachNeighbour(grid, i, j, [&](std::size_t q, double) {
                if (!seen[q] && member(q)) {
                    seen[q] = true;
                    stack.push_back(q);
                }
            });
        }
        std::sort(members.begin(), members.end());
    }
    return regions;
}

MapRegions LabelNanRegions(const MapGrid& grid, const std::vector<float>& values) {
    return LabelRegions(grid, [&](std::size_t k) { return !std::isfinite(values[k]); });
}

}  // namespace pipewall
