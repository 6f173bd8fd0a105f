#pragma once

#include "pipewall/filters/filter_result.h"
#include "pipewall/types.h"

namespace pipewall {

/// The field a pass-through filter tests.
enum class PassThroughField {
    kX,      ///< x, the pipe axis, mm
    kY,      ///< y, mm
    kZ,      ///< z, mm
    kRadius  ///< distance from the pipe axis, sqrt(y² + z²), mm
};

/// Range filter on one field ("filters.passthrough", paper 2's Pass Through).
struct PassThroughParams {
    /// Field whose value is tested.
    PassThroughField field = PassThroughField::kX;
    /// Lower bound of the kept range, inclusive, mm; must be <= `max`.
    double min = -1000.0;
    /// Upper bound of the kept range, inclusive, mm.
    double max = 1000.0;
    /// false: keep min <= value <= max; true: keep the points outside that range.
    bool negative = false;

    /// Throws ConfigError `filters.passthrough: ...` when a bound is NaN or min > max.
    void Validate() const;
};

/// The value a pass-through tests at `p`: one coordinate, or the distance from the x axis, in
/// double.
double PassThroughFieldValue(const Eigen::Vector3f& p, PassThroughField field);

/// Whether a pass-through keeps a point whose field value is `value`: inside [min, max], or
/// outside it when `negative`.
inline bool PassThroughKeeps(const PassThroughParams& params, double value) {
    return (value >= params.min && value <= params.max) != params.negative;
}

/// Keeps the points whose field value lies in [min, max] (or outside it when `negative`), in
/// input order. The value is evaluated in double. Throws ConfigError on invalid params,
/// InputError on an empty cloud or a non-finite point. An empty result is not an error.
FilterResult PassThrough(const PointCloud& cloud, const PassThroughParams& params = {});

}  // namespace pipewall
