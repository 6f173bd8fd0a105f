#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <variant>
#include <vector>

#include "pipewall/filters/outlier_removal.h"
#include "pipewall/filters/pass_through.h"
#include "pipewall/filters/voxel_grid.h"
#include "pipewall/stream/frame.h"

namespace pipewall {

/// Statistical outlier removal scored over a fixed pixel window: the documented approximation of
/// the exact SOR for frames whose depth noise exceeds the pixel spacing (the synthetic Kinect
/// scene at 3 m: sigma ~13 mm against 5.7 mm between pixels), where the exact search must grow
/// the window of 18 % of the points beyond 7 × 7 pixels. A point's mean distance is taken over the
/// K nearest of the (2w + 1)² pixels around it, unproven, whenever that K-th distance shows the
/// true neighbours within 16 pixels of it (the exact filter's window cap, see FilterFrame);
/// every other point (an isolated point, one floating in front of the scene, a point near the
/// camera) gets the exact search. The window can only overestimate a mean distance, and only
/// of points whose neighbours spread beyond it; the threshold and the decisions are then the
/// exact filter's arithmetic. Measured share of keep/remove decisions identical to the exact
/// filter's at K = 10 (tested >= 99.5 %): w = 3: 99.76 - 99.96 % on the real Kinect frames,
/// 99.92 - 99.998 % on the synthetic one (m = 1 and 3); w = 4: >= 99.96 % on all three. PCL's
/// implementation (FilterFrameWithPcl) and unorganized frames run the exact SOR.
struct WindowedOutlierParams {
    StatisticalOutlierParams sor;  ///< K (mean_k > 0) and m as for the exact SOR
    int half_window = 3;           ///< w: the window is (2w + 1)² pixels, in [1, 16]

    /// Throws ConfigError `stream.filter.sorwindow: ...` naming the offending field.
    void Validate() const;
};

/// Parameters of one frame filter; the alternative selects the filter. Lengths in mm. SOR and
/// ROR need explicit parameters (mean_k > 0, radius > 0): the auto rules are for pipe scans.
using FrameFilterParams = std::variant<PassThroughParams, VoxelGridParams, StatisticalOutlierParams,
                                       RadiusOutlierParams, WindowedOutlierParams>;

/// What a frame filter did.
struct FrameFilterResult {
    /// The filtered frame: organized with removed pixels set to NaN for pass-through, SOR
    /// (exact or windowed) and ROR; unorganized (the voxel centroids) for the voxel grid.
    /// Header fields are copied.
    Frame frame;
    std::size_t points_in = 0;   ///< finite points of the input frame
    std::size_t points_out = 0;  ///< finite points of the output frame
    double seconds = 0.0;        ///< wall time, one thread
    /// pipewall SOR/ROR only: points whose pixel window could not prove the answer and which
    /// were settled by the tile-box search instead (an isolated point whose neighbours lie
    /// beyond the window cap, a point near the camera, a point ROR removes at a large radius).
    std::size_t tree_fallbacks = 0;
};

/// Runs one filter on a frame, single-threaded (the streaming sender runs one camera per core).
///
/// The result equals the unorganized filter of pipewall/filters (= PCL's, FilterFrameWithPcl in
/// pipewall/reference/pcl_frame_filters.h) on ToPointCloud(frame), except for the windowed SOR (WindowedOutlierParams), which
/// approximates it as documented there:
/// - pass-through tests each pixel; the voxel grid is VoxelDownsample on the finite points (the
///   same voxels, order and double centroids), run on this thread.
/// - SOR and ROR (pipewall) search a square pixel window around each point instead of a k-d tree.
///   A point q within 3D distance d of p (d < z_p) projects at most
///   fx·d·sqrt(x_p² + z_p²) / ((z_p - d)·z_p) columns (and likewise rows) from p, so once this
///   bound for the window's K-th nearest distance (SOR) or the radius (ROR), plus twice
///   MaxPixelDeviation, is below w + 1 (pixel offsets are whole), the window of half-width w
///   holds the k-d tree's answer. SOR (K < 16) takes the K + 1 smallest distances of the 7 × 7
///   window (and of up to the 17 × 17 one when needed) for eight pixels at once, one SIMD lane
///   each (AVX2 when the CPU has it, chosen at run time, else SSE2; the same float operations),
///   then grows the window ring by ring until the K-th fits the bound; ROR counts, for eight
///   pixels at once as well, a 5 × 7 block first and, for the points it leaves short of K, the
///   widest of their bounds' windows, rows outward, until every one has K neighbours. Points
///   the window cannot settle within 16 pixels (SOR) or 24 pixels (ROR) search the rest of the
///   frame through the bounding boxes of 8 × 8-pixel tiles: ROR skips every tile whose box is
///   farther than the radius; SOR defers these points (and, as soon as its K-th distance so
///   far would need a window twice the cap, a point floating in front of the scene) to after
///   the pass, then takes the tiles of the other points best first, in ascending box distance
///   through boxes of 8 × 8 tiles, until the nearest box lies beyond the current K-th
///   distance, and the deferred points within it from a k-d tree of their own (a tile box
///   holding one would span the depth range between it and the scene).
///   The float arithmetic is the oracle's, so kept points are identical (SOR ties aside, see
///   RemoveStatisticalOutliers).
/// Throws ConfigError on invalid params (SOR: mean_k must be > 0; ROR: radius must be > 0),
/// InputError on a frame without finite points. Unlike RemoveRadiusOutliers, a result without points is not an
/// error here (a stream frame may legitimately come out empty).
FrameFilterResult FilterFrame(const Frame& frame, const FrameFilterParams& params);

/// An implementation of the frame filters: FilterFrame, or one to compare with it
/// (FilterFrameWithPcl).
using FrameFilterFunction =
    std::function<FrameFilterResult(const Frame& frame, const FrameFilterParams& params)>;

/// Throws the ConfigError FilterFrame throws for `params` (see there), if any.
void ValidateFrameFilter(const FrameFilterParams& params);

/// The SOR parameters of the exact or the windowed SOR; nullptr for the other filters.
const StatisticalOutlierParams* SorParamsOf(const FrameFilterParams& params);

/// The result of a filter implemented elsewhere that kept the points `kept` of
/// ToPointCloud(frame) (the finite points in pixel order): those points, in their pixels when the
/// frame is organized; `seconds` stays 0. Throws InputError for a frame without finite points or
/// an index beyond them.
FrameFilterResult KeepFrameSelection(const Frame& frame, const std::vector<std::uint32_t>& kept);

/// The result of a filter implemented elsewhere whose output replaces the frame's points (a voxel
/// grid's centroids): an unorganized frame of `points`; `seconds` stays 0. Throws InputError for
/// a frame without finite points.
FrameFilterResult ReplaceFramePoints(const Frame& frame, std::vector<Eigen::Vector3f> points);

/// Short name of a filter: "passthrough", "voxelgrid", "sor", "ror" or "sorwindow".
std::string FrameFilterName(const FrameFilterParams& params);

/// Parses a filter spec of the CLI: `passthrough:<x|y|z>:<min>:<max>`, `voxelgrid:<leaf>`,
/// `sor:<K>:<m>`, `ror:<r>:<K>` (mm), `sorwindow:<K>:<m>[:<w>]` (w = 3 when omitted). Throws
/// ConfigError `stream.filter: ...` on a bad spec.
FrameFilterParams ParseFrameFilter(const std::string& spec);

}  // namespace pipewall
