#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "pipewall/types.h"

namespace pipewall {

/// Parameters of ClassifyWallPoints. Points are binned by axial position x and angle
/// theta = atan2(z, y) (pipe frame, axis = x); each bin is split where its sorted radii show the
/// gap between the two walls, checked against the neighbouring bins.
struct WallClassifyParams {
    /// Axial length of a bin, mm, > 0.
    double bin_length = 20.0;
    /// Angular width of a bin, degrees, in (0, 90]; rounded so that whole bins fill 360°.
    double bin_angle_deg = 2.0;
    /// Smallest radial gap between sorted radii that can separate the walls, mm, > 0. Must stay
    /// below the thinnest remaining wall (nominal wall minus the pits on both sides).
    double min_gap = 2.0;
    /// Fewest points on each side of a bin's split, and fewest points of a wall in a bin for the
    /// bin's own wall radius to be used, >= 1.
    int min_points = 5;
    /// Half-width, in bins along x and theta, of the window whose median split validates a bin's
    /// own split and fills bins where only one wall was scanned, >= 1.
    int neighborhood_bins = 2;
    /// A point farther than this from its wall's local level (the densest radial window of the
    /// wall's points in the bin, width 2 × cluster_gap) is an outlier (kUnknown), mm, > 0. Must
    /// exceed the deepest pit.
    double outlier_distance = 6.0;
    /// Within one wall's side of a bin, the points beyond an empty radial gap at least this wide,
    /// seen from the wall's level toward the bore (inner wall) or away from the pipe (outer
    /// wall), are an outlier cluster (kUnknown), however many they are, mm, > 0. Pits do not
    /// trigger it: they lie on the material side of their wall, and a sampled pit flank fills the
    /// radii between the wall and the pit bottom.
    double cluster_gap = 0.6;

    /// Throws ConfigError naming the first field out of range.
    void Validate() const;
};

/// Per-point wall labels with counts.
struct WallLabels {
    /// One label per input point, in input order.
    std::vector<Wall> labels;
    std::size_t inner_count = 0;    ///< points labelled kInner
    std::size_t outer_count = 0;    ///< points labelled kOuter
    std::size_t unknown_count = 0;  ///< outliers and non-finite points
    /// Bins holding points, and among them those whose split came from neighbouring bins
    /// (one wall missing there, or their own gap disagreed with the neighbourhood).
    std::size_t occupied_bins = 0;
    std::size_t borrowed_split_bins = 0;
};

/// Labels every point of `cloud` (pipe frame, mm) inner wall, outer wall or unknown. Robust to
/// ovality, pits shallower than `outlier_distance`, density changes, holes in one wall, pipe ends
/// and sparse outliers. Deterministic. Throws ConfigError on bad params and InputError when the
/// cloud is empty or no bin shows both walls (nothing to learn the split from).
WallLabels ClassifyWallPoints(const PointCloud& cloud, const WallClassifyParams& params = {});

/// Splits `cloud` by `labels` into (inner, outer) clouds, keeping normals when present; kUnknown
/// points are dropped. Throws InputError when the label count differs from the point count.
std::pair<PointCloud, PointCloud> SplitByWall(const PointCloud& cloud, const WallLabels& labels);

}  // namespace pipewall
