#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall::test {

struct ModelErrors {
    double rmse = 0.0;
    double p99 = 0.0;
    double max = 0.0;
    std::size_t compared = 0;
    std::size_t missing_outside_holes = 0;
};

// Errors against the analytic model at the pixel centres, not against a stored map.
inline ModelErrors AgainstModel(const ThicknessMap& map, const PipeModel& model) {
    ModelErrors e;
    std::vector<double> errors;
    double sum_sq = 0.0;
    for (int i = 0; i < map.grid.n_x; ++i) {
        for (int j = 0; j < map.grid.n_theta; ++j) {
            const double x = map.grid.X(i), theta = map.grid.Theta(j);
            const bool hole = model.InHole(x, theta, Wall::kInner) || model.InHole(x, theta, Wall::kOuter);
            const float t = map.at(i, j);
            if (!std::isfinite(t)) {
                e.missing_outside_holes += !hole;
                continue;
            }
            const double error = std::abs(t - model.Thickness(x, theta));
            errors.push_back(error);
            sum_sq += error * error;
        }
    }
    e.compared = errors.size();
    if (errors.empty()) return e;
    e.rmse = std::sqrt(sum_sq / errors.size());
    std::sort(errors.begin(), errors.end());
    e.p99 = errors[static_cast<std::size_t>(0.99 * (errors.size() - 1))];
    e.max = errors.back();
    return e;
}

}  // namespace pipewall::test
