#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pipewall/error.h"
#include "stream/detail/frame_selection.h"
#include "stream/detail/frame_window.h"
#include "stream/detail/organized_runs.h"
#include "stream/detail/window_kernels.h"

namespace pipewall::detail {
namespace {

#if defined(__SSE2__)
// The window count as two SSE2 runs of four.
void CountCloserOfGroup(const float* x, const float* y, const float* z, std::ptrdiff_t stride,
                        int half_rows, int half_columns, float limit, float enough,
                        float* counts) {
    detail::CountCloserOfRun<Sse2Lanes>(x, y, z, stride, half_rows, half_columns, limit, enough,
                                        counts);
    detail::CountCloserOfRun<Sse2Lanes>(x + 4, y + 4, z + 4, stride, half_rows, half_columns,
                                        limit, enough, counts + 4);
}

detail::CountCloserOfGroupFunction SelectCountCloser(bool avx2) {
    return avx2 ? detail::CountCloserOfGroupAvx2() : &CountCloserOfGroup;
}

#endif

}  // namespace

void RunRadiusOrganized(const Frame& frame, const RadiusOutlierParams& params,
                        FrameFilterResult& result) {
    const PixelBounds bounds(frame);
    const int width = frame.width, height = frame.height;
    const Eigen::Vector3f* points = frame.points.data();
    const PaddedFrame& padded = ThreadPaddedFrame(frame);
    const std::size_t k = static_cast<std::size_t>(params.min_neighbors) + 1;
    const double squared_radius = params.radius * params.radius;
    // double(d²) <= r² for a float d² exactly when d² < `below` (the float after r² rounded
    // down), so the SIMD comparison in float decides as the oracle does in double.
    float at_most = static_cast<float>(squared_radius);
    if (double(at_most) > squared_radius) {
        at_most = std::nextafter(at_most, -std::numeric_limits<float>::infinity());
    }
    const float below = std::nextafter(at_most, std::numeric_limits<float>::infinity());
    // counts[lane] += pixels of the window of half-size rows × columns around the group's lane
    // closer than `below` (CountCloserOfRun), stopping once every lane has K + 1.
#if defined(__SSE2__)
    const detail::CountCloserOfGroupFunction count_closer = SelectCountCloser(HasAvx2());
    const auto count_group = [&](std::size_t index, int half_rows, int half_columns,
                                 float* counts) {
        count_closer(padded.x() + index, padded.y() + index, padded.z() + index, padded.stride(),
                     half_rows, half_columns, below, float(k), counts);
    };
#else
    const auto count_group = [&](std::size_t index, int half_rows, int half_columns,
                                 float* counts) {
        for (int lane = 0; lane < kGroupLanes; ++lane) {
            const float q[3] = {padded.x()[index + lane], padded.y()[index + lane],
                                padded.z()[index + lane]};
            for (int dy = -half_rows; dy <= half_rows; ++dy) {
                for (int dx = -half_columns; dx <= half_columns; ++dx) {
                    const std::size_t other = index + lane + dy * padded.stride() + dx;
                    counts[lane] += padded.Distance(other, q) < below ? 1.0f : 0.0f;
                }
            }
        }
    };
#endif
    std::optional<TileBoxes> tiles;
    std::vector<std::uint8_t> keep(frame.points.size(), 0);
    // A first block of 5 rows × 7 columns settles most inliers of the paper's K = 25; the
    // lanes it leaves short of K count their proven windows (the widest of the group's) from
    // scratch, eight pixels at a time either way.
    constexpr int kBlockRows = 2, kBlockColumns = 3;
    const float enough = float(k);
    for (int v = 0; v < height; ++v) {
        for (int u = 0; u < width; u += kGroupLanes) {
            const int lanes = std::min(kGroupLanes, width - u);
            const std::size_t index = padded.Index(u, v);
            // A lane without a point starts at K + 1 so that it never holds the others up.
            float counts[kGroupLanes];
            unsigned finite = 0;
            for (int lane = 0; lane < kGroupLanes; ++lane) {
                const bool valid =
                    lane < lanes && IsFinite(points[std::size_t(v) * width + u + lane]);
                finite |= unsigned(valid) << lane;
                counts[lane] = valid ? 0.0f : enough;
            }
            if (finite == 0) continue;
            count_group(index, kBlockRows, kBlockColumns, counts);
            int window = 0;
            double needed[kGroupLanes];
            bool bounded[kGroupLanes];
            unsigned open = 0;
            for (int lane = 0; lane < lanes; ++lane) {
                if (!(finite >> lane & 1u) || counts[lane] >= enough) continue;
                open |= 1u << lane;
                const Eigen::Vector3f& p = points[std::size_t(v) * width + u + lane];
                needed[lane] = bounds.Of(p, u + lane, v).Window(params.radius);
                const int whole_image =
                    std::max({u + lane, width - 1 - (u + lane), v, height - 1 - v});
                // Pixel offsets are whole: a neighbour lies at most floor(needed) pixels away.
                const bool fits = needed[lane] < kMaxRadiusWindow + 1;
                bounded[lane] = fits || whole_image <= kMaxRadiusWindow;
                window = std::max(window, std::min(whole_image,
                                                   fits ? static_cast<int>(std::floor(needed[lane]))
                                                        : kMaxRadiusWindow));
            }
            if (open != 0) {
                // Rows beyond the image are the padded frame's invalid border; a lane may count
                // beyond its own window, which only adds true neighbours.
                for (int lane = 0; lane < kGroupLanes; ++lane) {
                    counts[lane] = (open >> lane & 1u) ? 0.0f : enough;
                }
                count_group(index, window, window, counts);
            }
            for (int lane = 0; lane < lanes; ++lane) {
                if (!(finite >> lane & 1u)) continue;
                const std::size_t pixel = std::size_t(v) * width + u + lane;
                std::size_t count = static_cast<std::size_t>(counts[lane]);
                if ((open >> lane & 1u) && count < k && !bounded[lane]) {
                    // Unbounded: its window was the cap, which the tiles skip.
                    ++result.tree_fallbacks;
                    if (!tiles) tiles.emplace(frame, padded);
                    const Eigen::Vector3f p = points[pixel];
                    const double lane_needed = needed[lane];
                    tiles->Search(
                        p, u + lane, v, kMaxRadiusWindow,
                        [&] { return count < k ? squared_radius : -1.0; },
                        [&](int ring) { return count >= k || ring > lane_needed; },
                        [&](std::size_t other) {
                            // NaN (invalid pixel) distances do not count: NaN <= x is false.
                            if (double(SquaredDistance(p, points[other])) <= squared_radius) {
                                ++count;
                            }
                        });
                }
                keep[pixel] = count >= k;
            }
        }
    }
    MaskFrame(frame, result, [&](std::size_t pixel) { return keep[pixel] != 0; });
}

}  // namespace pipewall::detail
