#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/map/thickness_map.h"

namespace pipewall {

/// Parameters of AnalyseMetalLoss (the `metal_loss` config section).
struct MetalLossParams {
    bool enabled = true;
    /// The nominal wall thickness, mm; NaN = the map's robust mode (the most common thickness in
    /// 0.01 mm bins, smoothed over ±2 bins), which pits and ovality do not move.
    double nominal = std::numeric_limits<double>::quiet_NaN();
    /// A pixel whose loss (nominal − thickness) exceeds this belongs to a pit, mm, > 0.
    double threshold = 0.2;
    /// Pits smaller than this are not listed (a lone noisy pixel), mm², >= 0.
    double min_area = 1.0;
    /// Blocks for extreme-value statistics: axial length (mm, > 0) and angular width (degrees,
    /// dividing 360 into at most 360 sectors).
    double block_length = 50.0;
    double block_degrees = 45.0;

    /// Throws ConfigError naming `metal_loss.<key>`.
    void Validate() const;
};

/// Which wall a pit took metal from, judged by which radius left its column's typical value.
enum class LossSide { kOuter, kInner, kBoth };

/// One pit: a connected region (8-neighbours, θ wrapping) of pixels losing more than the threshold.
struct Pit {
    int id = 0;  ///< 1-based, deepest first
    /// The deepest pixel: axial position (mm) and angle (degrees, [0, 360)).
    double x = 0.0;
    double theta_deg = 0.0;
    double max_depth = 0.0;      ///< nominal − thinnest wall, mm
    double min_remaining = 0.0;  ///< thinnest wall, mm
    /// Area (mm²) and volume of lost metal (mm³, the sum of loss × pixel area), on the radius of
    /// the wall the loss is on.
    double area = 0.0;
    double volume = 0.0;
    /// Extent of the region along x and around the circumference (on that radius), mm.
    double axial_extent = 0.0;
    double circumferential_extent = 0.0;
    std::size_t pixels = 0;
    LossSide side = LossSide::kOuter;
};

/// The thinnest wall of one map row: the river-bottom path of B31G/RSTRENG assessments.
struct RiverBottomPoint {
    double x = 0.0;
    double min_thickness = std::numeric_limits<double>::quiet_NaN();  ///< NaN: no data in the row
    double theta_deg = std::numeric_limits<double>::quiet_NaN();
};

/// The deepest loss of one block of the map, for extreme-value statistics (block maxima).
struct BlockMaximum {
    double x_min = 0.0, x_max = 0.0;          ///< mm, the block's edges
    double theta_min = 0.0, theta_max = 0.0;  ///< degrees, the block's edges
    double max_depth = std::numeric_limits<double>::quiet_NaN();  ///< mm; NaN: no data
    double x = 0.0, theta_deg = 0.0;  ///< where
    double measured_share = 0.0;      ///< of the block's pixels
};

struct MetalLossReport {
    double nominal = 0.0;
    bool nominal_estimated = false;
    double threshold = 0.0;
    std::vector<Pit> pits;
    std::vector<RiverBottomPoint> river_bottom;
    std::vector<BlockMaximum> blocks;
};

/// The map's metal loss: the nominal wall (given or estimated), the pits with their depth, area,
/// volume and extent, the river-bottom profile (thinnest wall per row) and the block maxima.
/// Areas lie on the undamaged surface of the wall the loss is on (each column's median radius of
/// that wall; mid-wall for a pit through both), volumes are the annular sectors between that
/// surface and the corroded one. Hole-filled pixels count as data. Throws InputError when
/// the map has no finite pixel or no radius layers, and ConfigError on bad params.
MetalLossReport AnalyseMetalLoss(const ThicknessMap& map, const MetalLossParams& params = {});

/// The pit table as CSV (id, x_mm, theta_deg, max_depth_mm, min_remaining_mm, area_mm2,
/// volume_mm3, axial_extent_mm, circumferential_extent_mm, pixels, side) and as a JSON array.
std::string PitTableCsv(const MetalLossReport& report);
std::string PitTableJson(const MetalLossReport& report);
/// x_mm, min_thickness_mm, theta_deg, loss_mm per row (empty fields where a row has no data).
std::string RiverBottomCsv(const MetalLossReport& report);
/// The blocks: x_min_mm, x_max_mm, theta_min_deg, theta_max_deg, max_depth_mm, x_mm,
/// theta_deg, measured_share.
std::string BlockMaximaCsv(const MetalLossReport& report);

/// "outer", "inner" or "both".
const char* LossSideName(LossSide side);

}  // namespace pipewall
