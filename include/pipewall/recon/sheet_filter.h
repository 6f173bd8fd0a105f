#pragma once

#include <cstddef>

#include "pipewall/types.h"

namespace pipewall {

/// Parameters of RemoveOffSheetPoints.
struct SheetFilterParams {
    bool enabled = true;
    /// A point farther than this from its wall's local surface, on the open side, is debris, mm,
    /// > 0. The surface is a quadric height field fitted, robustly, to the wall points of the
    /// 3 x 3 cells around the point's cell; scanner noise stays far below it.
    double max_distance = 0.5;
    /// Cell edge, in units of the wall's mean point spacing, >= 1: the 3 x 3 window then holds
    /// about 9 × cell_spacing² points, enough to outnumber a debris cluster's share of it.
    double cell_spacing = 3.0;

    /// Throws ConfigError naming `reconstruction.sheet.<key>`.
    void Validate() const;
};

/// What RemoveOffSheetPoints did.
struct SheetFilterReport {
    std::size_t points = 0;   ///< points examined
    std::size_t removed = 0;  ///< points off their wall's sheet
    double cell_size = 0.0;   ///< mm
    double seconds = 0.0;
};

/// Removes from one wall's points (pipe frame, mm; `wall` inner or outer) those that lie off the
/// wall's sheet: debris clusters hovering near the wall, at any size, which fuse with the wall's
/// implicit surface and move it if left in (DESIGN §5). A wall seen from the axis is a height
/// field r(x, θ): in each cell of an (x, arc length) grid the sheet is the thin, dense layer of
/// radii, found as the densest radial window of the surrounding cells and refined by an
/// iteratively reweighted (Tukey) quadric fit; a debris cluster is spread in radius and is cut
/// off. Only points on the open side of the wall go (toward the axis from the inner wall, away
/// from it off the outer wall): pits lie on the material side, and a pit sharper than the quadric
/// keeps its points. A cluster that grows out of the wall without a step (a tubercle) is part of
/// the height field and stays. Normals are kept in step. Deterministic. Throws ConfigError on bad
/// params or wall == kUnknown.
SheetFilterReport RemoveOffSheetPoints(PointCloud& wall_points, Wall wall,
                                       const SheetFilterParams& params = {});

}  // namespace pipewall
