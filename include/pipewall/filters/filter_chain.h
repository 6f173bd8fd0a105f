#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "pipewall/filters/crop_box.h"
#include "pipewall/filters/filter_result.h"
#include "pipewall/filters/outlier_removal.h"
#include "pipewall/filters/pass_through.h"
#include "pipewall/filters/voxel_grid.h"
#include "pipewall/types.h"

namespace pipewall {

/// The params of one filter stage; the alternative selects the filter.
using FilterParams = std::variant<CropBoxParams, PassThroughParams, VoxelGridParams,
                                  RadiusOutlierParams, StatisticalOutlierParams>;

/// One stage of a filter list, PDAL style.
struct FilterStage {
    /// Dotted stage type: "filters.crop", "filters.passthrough", "filters.voxelgrid",
    /// "filters.ror" or "filters.sor"; must match the alternative held by `params`.
    std::string type;
    /// Parameters of the stage.
    FilterParams params;

    /// Throws ConfigError when `type` is unknown or does not match `params`, or when the params
    /// are invalid.
    void Validate() const;
};

/// The stage type name of a params alternative, e.g. "filters.voxelgrid".
std::string_view FilterTypeName(const FilterParams& params);

/// A stage whose type matches `params`.
FilterStage MakeFilterStage(FilterParams params);

/// A stage of the given type with default params, for config loaders. Throws ConfigError
/// `filters: unknown stage type, got "<type>"` listing the known types.
FilterStage MakeDefaultFilterStage(std::string_view type);

/// What one stage did.
struct FilterStageReport {
    std::string type;            ///< the stage's type name
    std::size_t points_in = 0;   ///< points entering the stage
    std::size_t points_out = 0;  ///< points leaving the stage
    double seconds = 0.0;        ///< wall time of the stage
    std::string detail;          ///< parameters actually used (e.g. the auto radius)
};

/// The filtered cloud and one report per stage, in stage order.
struct FilterChainResult {
    PointCloud cloud;
    std::vector<FilterStageReport> stages;
};

/// Validates every stage, then runs them in order, each on the previous stage's output. An empty
/// list returns the input unchanged (after the input checks). Errors of a stage propagate with the
/// stage's type prefix; a stage whose output is empty makes the next stage throw InputError.
FilterChainResult RunFilterChain(const PointCloud& cloud, const std::vector<FilterStage>& stages);

}  // namespace pipewall
