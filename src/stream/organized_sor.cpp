#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/kd_tree.h"
#include "core/sor_threshold.h"
#include "pipewall/error.h"
#include "stream/detail/frame_selection.h"
#include "stream/detail/frame_window.h"
#include "stream/detail/organized_runs.h"
#include "stream/detail/window_kernels.h"

namespace pipewall::detail {
namespace {

#if defined(__SSE2__)
// slots[s * kGroupLanes + lane] = the s-th smallest squared distance of lane `lane`.
using GroupSlots = float[kMaxSlots * kGroupLanes];

// The group as two SSE2 runs of four.
template <int kSlots>
void NearestOfGroup(const float* x, const float* y, const float* z, const std::ptrdiff_t* offsets,
                    std::size_t count, float* slots) {
    detail::NearestOfRun<Sse2Lanes, kSlots>(x, y, z, offsets, count, slots);
    detail::NearestOfRun<Sse2Lanes, kSlots>(x + 4, y + 4, z + 4, offsets, count, slots + 4);
}

// NearestOfGroup<k> for k = 1 .. kMaxSlots: the slot count must be a constant for the slots to
// stay in registers.
template <std::size_t... I>
constexpr std::array<NearestOfGroupFunction, sizeof...(I)> NearestOfGroupTable(
    std::index_sequence<I...>) {
    return {&NearestOfGroup<int(I) + 1>...};
}


NearestOfGroupFunction SelectNearestOfGroup(std::size_t slots, bool avx2) {
    static constexpr auto kPlain = NearestOfGroupTable(std::make_index_sequence<kMaxSlots>());
    return avx2 ? detail::NearestOfGroupAvx2Kernels()[slots - 1] : kPlain[slots - 1];
}

// RemoveStatisticalOutliers' mean distance of the slots 1 .. k - 1 of lanes 0 .. 3 of `slots`
// (double square roots summed in ascending order, divided by mean_k, rounded to float), two
// lanes per SIMD double.
void MeanOfFour(const float* slots, std::size_t k, int mean_k, float* mean) {
    __m128d low = _mm_setzero_pd(), high = _mm_setzero_pd();
    for (std::size_t j = 1; j < k; ++j) {
        const __m128 squared = _mm_loadu_ps(slots + j * kGroupLanes);
        low = _mm_add_pd(low, _mm_sqrt_pd(_mm_cvtps_pd(squared)));
        high = _mm_add_pd(high, _mm_sqrt_pd(_mm_cvtps_pd(_mm_movehl_ps(squared, squared))));
    }
    const __m128d divisor = _mm_set1_pd(double(mean_k));
    _mm_storeu_ps(mean, _mm_movelh_ps(_mm_cvtpd_ps(_mm_div_pd(low, divisor)),
                                      _mm_cvtpd_ps(_mm_div_pd(high, divisor))));
}

// MeanOfFour for all kGroupLanes lanes, four per AVX double run: the same double operations.
__attribute__((target("avx2"))) void MeanOfGroupAvx2(const float* slots, std::size_t k,
                                                     int mean_k, float* mean) {
    __m256d low = _mm256_setzero_pd(), high = _mm256_setzero_pd();
    for (std::size_t j = 1; j < k; ++j) {
        low = _mm256_add_pd(low,
                            _mm256_sqrt_pd(_mm256_cvtps_pd(_mm_loadu_ps(slots + j * kGroupLanes))));
        high = _mm256_add_pd(
            high, _mm256_sqrt_pd(_mm256_cvtps_pd(_mm_loadu_ps(slots + j * kGroupLanes + 4))));
    }
    const __m256d divisor = _mm256_set1_pd(double(mean_k));
    _mm_storeu_ps(mean, _mm256_cvtpd_ps(_mm256_div_pd(low, divisor)));
    _mm_storeu_ps(mean + 4, _mm256_cvtpd_ps(_mm256_div_pd(high, divisor)));
}
#endif

}  // namespace

void RunStatisticalOrganized(const Frame& frame, const StatisticalOutlierParams& params,
                             int window, FrameFilterResult& result) {
    const std::size_t n = result.points_in;
    const std::size_t k = static_cast<std::size_t>(params.mean_k) + 1;
    if (n < k) {
        throw InputError("stream.filter.sor: need more than mean_k = " +
                         std::to_string(params.mean_k) + " points, got " + std::to_string(n));
    }
    const PixelBounds bounds(frame);
    const int width = frame.width, height = frame.height;
    const Eigen::Vector3f* points = frame.points.data();
    PaddedFrame& padded = ThreadPaddedFrame(frame);
    std::vector<float> mean_distance(frame.points.size(), 0.0f);
    // The k smallest squared distances seen so far, ascending; +inf = not yet filled. Invalid
    // pixels never enter: their distance is NaN and NaN < x is false.
    std::vector<float> nearest(k);
    constexpr float kInf = std::numeric_limits<float>::infinity();
    const auto limit = [&] { return nearest[k - 1]; };
    const auto insert = [&](float squared) {
        std::size_t i = k - 1;
        for (; i > 0 && nearest[i - 1] > squared; --i) nearest[i] = nearest[i - 1];
        nearest[i] = squared;
    };
    // Every point first gets the window of half-width kBlock, which settles most of them (82 %
    // of the noisy synthetic scene's at K = 10; a block of 2 measured slower): for K < kMaxSlots
    // it is searched kGroupLanes pixels at a time (NearestOfGroup), the rings beyond and larger
    // K one pixel at a time.
    constexpr int kBlock = 3;
    // The rings after the block up to this one are searched kGroupLanes pixels at a time too,
    // one ring at a time while at least kMinOpen of them need it (the synthetic scene settles
    // 15 % of its points at ring 4, 1.5 % at ring 5).
    constexpr int kLastGroupRing = 8;
    constexpr int kMinOpen = 2;
    static_assert(kBlock < kLastGroupRing && kLastGroupRing <= kMaxWindow,
                  "the rings searched by groups must fit the window cap");
    // Rings 1 .. kBlock, then up to kLastGroupRing or the approximation's window; ring_end[r] =
    // offsets of rings 1 .. r.
    const int last_ring = std::max(kLastGroupRing, window);
    std::vector<std::ptrdiff_t> offsets;
    std::vector<std::size_t> ring_end(last_ring + 1, 0);
    for (int ring = 1; ring <= last_ring; ++ring) {
        const int side = 2 * last_ring + 1;
        VisitRing(side, side, last_ring, last_ring, ring, [&](int x, int y) {
            offsets.push_back(std::ptrdiff_t(y - last_ring) * padded.stride() + (x - last_ring));
        });
        ring_end[ring] = offsets.size();
    }
    // The approximation accepts a window's K-th distance that proves the true neighbours within
    // the cap (window == 0: never).
    const int accept_from = window > 0 ? window : std::numeric_limits<int>::max();
#if defined(__SSE2__)
    GroupSlots slots;
    // Slot 0 is the pixel itself at distance 0, which no other distance displaces (an equal one
    // goes after it): the SIMD search keeps slots 1 .. k - 1 only.
    const bool avx2 = HasAvx2();
    const NearestOfGroupFunction nearest_of_group =
        k <= std::size_t(kMaxSlots) ? SelectNearestOfGroup(k - 1, avx2) : nullptr;
    float* const other_slots = slots + kGroupLanes;
#endif
    const auto store_mean = [&](std::size_t pixel) {
        double sum = 0.0;
        for (std::size_t j = 1; j < k; ++j) sum += std::sqrt(double(nearest[j]));
        mean_distance[pixel] = static_cast<float>(sum / params.mean_k);
    };
    // The points the window cannot settle, with their window's k nearest, searched through the
    // tiles after the pass (see below).
    struct Deferred {
        std::size_t pixel;
        int u, v, ring;
    };
    std::vector<Deferred> deferred;
    std::vector<float> deferred_nearest;
    const auto search = [&](int u, int v, int first_ring) {
        const std::size_t pixel = std::size_t(v) * width + u;
        const Eigen::Vector3f p = points[pixel];
        const float q[3] = {p.x(), p.y(), p.z()};
        const PixelBound bound = bounds.Of(p, u, v);
        // Settled once every point at least `ring` pixels away is provably farther than the
        // k-th nearest so far.
        const auto settled_beyond = [&](int ring) {
            return nearest[k - 1] != kInf && bound.Excludes(nearest[k - 1], ring - 1);
        };
        const int whole_image = std::max({u, width - 1 - u, v, height - 1 - v});
        int ring = first_ring;
        const auto accepted = [&] {
            return ring >= accept_from && nearest[k - 1] != kInf &&
                   bound.Excludes(nearest[k - 1], kMaxWindow);
        };
        bool settled = settled_beyond(ring + 1) || accepted();
        // A k-th distance that would need twice the cap is hopeless for the window (a point
        // floating in front of the scene): it is deferred to the tiles from the current ring.
        const auto hopeless = [&] {
            return ring > kBlock && !(bound.Window(std::sqrt(double(nearest[k - 1]))) <=
                                      2.0 * kMaxWindow);
        };
        while (!settled && ring < std::min(kMaxWindow, whole_image) && !hopeless()) {
            VisitPaddedRing(padded, u, v, ++ring, q, limit, insert);
            settled = settled_beyond(ring + 1) || accepted();
        }
        if (!settled && ring < whole_image) {
            ++result.tree_fallbacks;
            deferred.push_back({pixel, u, v, ring});
            deferred_nearest.insert(deferred_nearest.end(), nearest.begin(), nearest.end());
            return;
        }
        store_mean(pixel);
    };
    for (int v = 0; v < height; ++v) {
        for (int u = 0; u < width; u += kGroupLanes) {
            const int lanes = std::min(kGroupLanes, width - u);
#if defined(__SSE2__)
            if (k <= std::size_t(kMaxSlots)) {
                const std::size_t index = padded.Index(u, v);
                for (int lane = 0; lane < kGroupLanes; ++lane) {
                    slots[lane] = 0.0f;  // the pixel itself
                    for (std::size_t j = 1; j < k; ++j) slots[j * kGroupLanes + lane] = kInf;
                }
                int ring = window > 0 ? window : kBlock;
                const float *x = padded.x() + index, *y = padded.y() + index,
                            *z = padded.z() + index;
                nearest_of_group(x, y, z, offsets.data(), ring_end[ring], other_slots);
                // Bit `lane` set while the lane holds a finite point its window has not settled
                // yet (a settled lane stays settled: its k-th distance only falls).
                unsigned open_lanes = 0;
                for (int lane = 0; lane < lanes; ++lane) {
                    const bool valid = IsFinite(points[std::size_t(v) * width + u + lane]);
                    open_lanes |= unsigned(valid) << lane;
                }
                const unsigned finite = open_lanes;
                const auto settle = [&] {
                    for (unsigned left = open_lanes; left != 0; left &= left - 1) {
                        const int lane = __builtin_ctz(left);
                        const float kth = slots[(k - 1) * kGroupLanes + lane];
                        if (kth == kInf) continue;
                        const PixelBound bound =
                            bounds.Of(points[std::size_t(v) * width + u + lane], u + lane, v);
                        if (bound.Excludes(kth, ring) ||
                            (ring >= accept_from && bound.Excludes(kth, kMaxWindow))) {
                            open_lanes &= ~(1u << lane);
                        }
                    }
                    return __builtin_popcount(open_lanes);
                };
                for (int open = settle(); open >= kMinOpen && ring < kLastGroupRing;
                     open = settle()) {
                    nearest_of_group(x, y, z, offsets.data() + ring_end[ring],
                                     ring_end[ring + 1] - ring_end[ring], other_slots);
                    ++ring;
                }
                float mean[kGroupLanes];
                if (avx2) {
                    MeanOfGroupAvx2(slots, k, params.mean_k, mean);
                } else {
                    MeanOfFour(slots, k, params.mean_k, mean);
                    MeanOfFour(slots + 4, k, params.mean_k, mean + 4);
                }
                for (int lane = 0; lane < lanes; ++lane) {
                    if (!(finite >> lane & 1u)) continue;
                    if (!(open_lanes >> lane & 1u)) {
                        mean_distance[std::size_t(v) * width + u + lane] = mean[lane];
                        continue;
                    }
                    for (std::size_t j = 0; j < k; ++j) nearest[j] = slots[j * kGroupLanes + lane];
                    search(u + lane, v, ring);
                }
                continue;
            }
#endif
            for (int lane = 0; lane < lanes; ++lane) {
                if (!IsFinite(points[std::size_t(v) * width + u + lane])) continue;
                std::fill(nearest.begin(), nearest.end(), kInf);
                nearest[0] = 0.0f;  // the pixel itself
                search(u + lane, v, 0);
            }
        }
    }
    if (!deferred.empty()) {
        // Most of them float in front of the scene (random depths): a tile box holding one would
        // span the depth range between it and the scene and never be skipped, so the scene's
        // boxes leave them out (they are made invalid in the padded frame, whose windows have
        // been searched), and a k-d tree over the deferred points alone finds those of them
        // within the k-th distance the scene leaves.
        PointCloud loners;
        loners.points.reserve(deferred.size());
        for (const Deferred& d : deferred) {
            loners.points.push_back(points[d.pixel]);
            padded.Invalidate(padded.Index(d.u, d.v));
        }
        const TileBoxes scene(frame, padded);
        const detail::PointTree loner_tree(loners);
        std::vector<std::pair<std::uint32_t, float>> matches;
        for (std::size_t i = 0; i < deferred.size(); ++i) {
            const Deferred& d = deferred[i];
            std::copy_n(deferred_nearest.begin() + i * k, k, nearest.begin());
            const Eigen::Vector3f p = points[d.pixel];
            const float q[3] = {p.x(), p.y(), p.z()};
            scene.SearchNearest(p, d.u, d.v, d.ring, limit, [&](int x0, int x1, int row) {
                VisitRowRun(padded, x0, x1, row, q, limit, insert);
            });
            loner_tree.Within(p, limit(), matches);
            for (const auto& [other, squared] : matches) {
                // The point itself is nearest[0]; the others in its window are counted.
                const Deferred& o = deferred[other];
                const bool in_window =
                    std::abs(o.u - d.u) <= d.ring && std::abs(o.v - d.v) <= d.ring;
                if (other != i && !in_window && squared < nearest[k - 1]) insert(squared);
            }
            store_mean(d.pixel);
        }
    }
    // Threshold exactly as RemoveStatisticalOutliers (and PCL) computes it, over the points in
    // pixel order.
    detail::SorThreshold statistics;
    for (std::size_t pixel = 0; pixel < frame.points.size(); ++pixel) {
        if (IsFinite(points[pixel])) statistics.Add(mean_distance[pixel]);
    }
    const double threshold = statistics.Threshold(params.multiplier);
    MaskFrame(frame, result,
              [&](std::size_t pixel) { return !(mean_distance[pixel] > threshold); });
}

}  // namespace pipewall::detail
