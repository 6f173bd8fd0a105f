#pragma once

// The pixel-window geometry the organized SOR and ROR share (organized_sor.cpp,
// organized_ror.cpp): the projection bound of a 3D distance in pixels, the frame padded for
// branch-free windows, its ring and row visits, and the tile boxes that settle what a window
// cannot. Compiled with -ffp-contract=off in every file that includes it: the distances must
// round as the k-d tree oracle's do.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <utility>
#include <vector>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include "pipewall/stream/frame.h"
#include "stream/detail/pixel.h"

namespace pipewall::detail {

// Largest half-width of a pixel window searched ring by ring; the few points it cannot settle
// (isolated points, points near the camera) go to the tile boxes.
constexpr int kMaxWindow = 16;
// ROR's cap: its window follows from the radius alone, and a wider one settles the removed
// points of the paper's r = 50 mm in the window instead of the tile boxes.
constexpr int kMaxRadiusWindow = 24;
// Relative and absolute slack of the distance bounds: far above the float rounding of the
// distances (~1e-7) and of the projection.
constexpr double kRelativeSlack = 1e-6;
constexpr double kAbsoluteSlack = 1e-6;

// FLANN's / nanoflann's L2_Simple: (a - b)² summed in float in x, y, z order.
inline float SquaredDistance(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    const float dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
    float sum = dx * dx;
    sum += dy * dy;
    sum += dz * dz;
    return sum;
}

// Lanes 0..3 of the four-point run at x, y, z (structure of arrays): their squared distances to
// p, in the oracle's float order, stored to `out`; bit i of the result set when out[i] < limit
// (NaN = invalid pixel never is).
inline unsigned SquaredDistances4(const float* x, const float* y, const float* z, const float* p,
                                  float limit, float* out) {
#if defined(__SSE2__)
    const __m128 dx = _mm_sub_ps(_mm_set1_ps(p[0]), _mm_loadu_ps(x));
    const __m128 dy = _mm_sub_ps(_mm_set1_ps(p[1]), _mm_loadu_ps(y));
    const __m128 dz = _mm_sub_ps(_mm_set1_ps(p[2]), _mm_loadu_ps(z));
    const __m128 sum =
        _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
    _mm_storeu_ps(out, sum);
    return static_cast<unsigned>(_mm_movemask_ps(_mm_cmplt_ps(sum, _mm_set1_ps(limit))));
#else
    unsigned mask = 0;
    for (int i = 0; i < 4; ++i) {
        const float dx = p[0] - x[i], dy = p[1] - y[i], dz = p[2] - z[i];
        float sum = dx * dx;
        sum += dy * dy;
        sum += dz * dz;
        out[i] = sum;
        if (sum < limit) mask |= 1u << i;
    }
    return mask;
#endif
}

// Calls visit(x, y) for the cells of a width × height grid at Chebyshev distance `ring` from
// (u, v).
template <class Visit>
void VisitRing(int width, int height, int u, int v, int ring, Visit visit) {
    if (ring == 0) {
        visit(u, v);
        return;
    }
    const int top = v - ring, bottom = v + ring, left = u - ring, right = u + ring;
    const int x0 = std::max(0, left), x1 = std::min(width - 1, right);
    if (top >= 0) {
        for (int x = x0; x <= x1; ++x) visit(x, top);
    }
    if (bottom < height) {
        for (int x = x0; x <= x1; ++x) visit(x, bottom);
    }
    const int y0 = std::max(0, top + 1), y1 = std::min(height - 1, bottom - 1);
    if (left >= 0) {
        for (int y = y0; y <= y1; ++y) visit(left, y);
    }
    if (right < width) {
        for (int y = y0; y <= y1; ++y) visit(right, y);
    }
}

// The projection bound of FilterFrame around one point p: a point within 3D distance d of p
// lies at most slope·d'/(z - d') + 2·deviation pixels from p's pixel, d' = d with slack.
class PixelBound {
   public:
    PixelBound(double z, double slope, double deviation)
        : z_(z), margin_(2.0 * deviation), slope_(slope) {}

    /// Pixel half-width of a window holding every point within distance d; infinite when
    /// d >= z (or z <= 0).
    double Window(double d) const {
        d = d * (1.0 + kRelativeSlack) + kAbsoluteSlack;
        if (!(d < z_)) return std::numeric_limits<double>::infinity();
        return slope_ * d / (z_ - d) + margin_;
    }

    /// True when every point outside the ring-window (at least ring + 1 pixels from p) is
    /// provably farther than sqrt(squared): pixel offsets are whole, so one within
    /// Window(sqrt(squared)) < ring + 1 is at most `ring`; cross-multiplied so that no division
    /// is needed.
    bool Excludes(double squared, int ring) const {
        const double r = ring + 1 - margin_;
        if (!(r > 0.0) || !(z_ > 0.0)) return false;
        const double d = std::sqrt(squared) * (1.0 + kRelativeSlack) + kAbsoluteSlack;
        return d * (slope_ + r) < r * z_;
    }

   private:
    double z_, margin_, slope_;
};

// The PixelBound of each point of an organized frame, with the frame's MaxPixelDeviation. The
// slope, max(fx·sqrt(x² + z²), fy·sqrt(y² + z²)) / z, is bounded from above per column and per
// row: a point of pixel (u, v) has |x / z| <= (|u - cx| + deviation) / fx (and likewise y), so it
// needs no square root per point.
class PixelBounds {
   public:
    explicit PixelBounds(const Frame& frame)
        : deviation_(MaxPixelDeviation(frame)),
          columns_(Axis(frame.width, frame.intrinsics.fx, frame.intrinsics.cx, deviation_)),
          rows_(Axis(frame.height, frame.intrinsics.fy, frame.intrinsics.cy, deviation_)) {}

    /// The bound of the point p at pixel (u, v).
    PixelBound Of(const Eigen::Vector3f& p, int u, int v) const {
        return PixelBound(p.z(), std::max(columns_[u], rows_[v]), deviation_);
    }

   private:
    static std::vector<double> Axis(int size, double focal, double centre, double deviation) {
        std::vector<double> slopes(size);
        for (int i = 0; i < size; ++i) {
            const double tangent = (std::abs(i - centre) + deviation) / focal;
            slopes[i] = focal * std::sqrt(tangent * tangent + 1.0);
        }
        return slopes;
    }

    double deviation_;
    std::vector<double> columns_, rows_;
};

// The frame as structure of arrays with a NaN border of kPad pixels: pixel windows up to the
// caps (and SIMD runs of eight reaching seven pixels past them) read without bounds checks, and
// the border, like invalid pixels, never passes a distance comparison. Kept per thread so a
// stream of frames allocates it once.
class PaddedFrame {
   public:
    static constexpr int kPad = std::max(kMaxWindow, kMaxRadiusWindow) + 8;

    void Fill(const Frame& frame) {
        width_ = frame.width;
        height_ = frame.height;
        stride_ = width_ + 2 * kPad;
        const std::size_t size = std::size_t(stride_) * (height_ + 2 * kPad);
        for (auto* axis : {&x_, &y_, &z_}) axis->assign(size, kNaN);
        for (int v = 0; v < height_; ++v) {
            const Eigen::Vector3f* row = frame.points.data() + std::size_t(v) * width_;
            const std::size_t base = Index(0, v);
            for (int u = 0; u < width_; ++u) {
                if (!IsFinite(row[u])) continue;
                x_[base + u] = row[u].x();
                y_[base + u] = row[u].y();
                z_[base + u] = row[u].z();
            }
        }
    }

    std::size_t Index(int u, int v) const {
        return std::size_t(v + kPad) * stride_ + std::size_t(u + kPad);
    }
    int stride() const { return stride_; }
    const float* x() const { return x_.data(); }
    const float* y() const { return y_.data(); }
    const float* z() const { return z_.data(); }

    /// Squared distances from p to the four pixels starting at `index` along the row (see
    /// SquaredDistances4).
    unsigned Distances4(std::size_t index, const float* p, float limit, float* out) const {
        return SquaredDistances4(x_.data() + index, y_.data() + index, z_.data() + index, p, limit,
                                 out);
    }

    /// Makes the pixel at `index` invalid (NaN).
    void Invalidate(std::size_t index) { x_[index] = y_[index] = z_[index] = kNaN; }

    float Distance(std::size_t index, const float* p) const {
        const float dx = p[0] - x_[index], dy = p[1] - y_[index], dz = p[2] - z_[index];
        float sum = dx * dx;
        sum += dy * dy;
        sum += dz * dz;
        return sum;
    }

   private:
    int width_ = 0, height_ = 0, stride_ = 0;
    std::vector<float> x_, y_, z_;
};

inline PaddedFrame& ThreadPaddedFrame(const Frame& frame) {
    thread_local PaddedFrame padded;
    padded.Fill(frame);
    return padded;
}

// Lower bound on the squared distance from p to any point of the box [lo, hi] (+inf for an empty
// box, lo = +inf and hi = -inf). In float: each gap is one correctly rounded subtraction, so the
// bound is within a few float roundings (~3e-7 relative) of the true one, far inside the
// searches' 1e-5 relative slack.
inline float BoxSquaredDistance(const float* lo, const float* hi, const float* p) {
    float sum = 0.0f;
    for (int axis = 0; axis < 3; ++axis) {
        const float gap = std::max(std::max(lo[axis] - p[axis], p[axis] - hi[axis]), 0.0f);
        sum += gap * gap;
    }
    return sum;
}

// A squared-distance bound widened by the searches' slack; +inf stays below no finite box
// distance (FLT_MAX), so an empty box is never visited.
inline float SlackLimit(double squared) {
    return static_cast<float>(
        std::min(squared * (1.0 + 1e-5) + 1e-9, double(std::numeric_limits<float>::max())));
}

// Axis-aligned boxes of the finite points of kTile × kTile pixel tiles, built in one pass: they
// settle the points the pixel window cannot (the box distance bounds every point inside a tile)
// at a fraction of a k-d tree's build cost. The boxes of kGroup × kGroup tiles are stored
// together (group-major, structure of arrays) so that one loop measures a whole group.
class TileBoxes {
   public:
    static constexpr int kTile = 8;

    /// Boxes of the valid pixels of `padded`, the structure of arrays of `frame`.
    TileBoxes(const Frame& frame, const PaddedFrame& padded)
        : frame_(frame),
          tiles_u_((frame.width + kTile - 1) / kTile),
          tiles_v_((frame.height + kTile - 1) / kTile),
          groups_u_((tiles_u_ + kGroup - 1) / kGroup),
          groups_v_((tiles_v_ + kGroup - 1) / kGroup),
          tiles_(std::size_t(groups_u_) * groups_v_ * kGroupTiles),
          groups_(std::size_t(groups_u_) * groups_v_) {
        for (int v = 0; v < frame.height; ++v) {
            for (int x = 0; x < tiles_u_; ++x) {
                tiles_.Extend(Slot(x, v / kTile), padded, padded.Index(x * kTile, v),
                              std::min(kTile, frame.width - x * kTile));
            }
        }
        for (std::size_t slot = 0; slot < tiles_.size(); ++slot) {
            groups_.Extend(slot / kGroupTiles, tiles_, slot);
        }
    }

    /// Calls visit(x0, x1, row) for the pixel runs [x0, x1] of every tile that may hold a point
    /// at squared distance < bound() from p, outside the square window of half-width `skip`
    /// around (u, v): the groups of kGroup × kGroup tiles in ascending box distance, and within
    /// each its tiles in ascending box distance (nearly best first, without a heap), so that
    /// bound() falls fast for a point whose neighbours are far away in the image (an isolated
    /// point, one floating in front of the scene).
    template <class Bound, class Visit>
    void SearchNearest(const Eigen::Vector3f& p, int u, int v, int skip, Bound bound,
                       Visit visit) const {
        const float q[3] = {p.x(), p.y(), p.z()};
        // A group or a tile beyond the current bound ends its list (the bound only falls), so
        // every tile within the final bound is visited.
        thread_local std::vector<std::pair<float, int>> groups, tiles;
        Within(groups_, 0, groups_.size(), q, SlackLimit(bound()), groups);
        for (const auto& [group_distance, group] : groups) {
            if (group_distance > SlackLimit(bound())) return;
            Within(tiles_, std::size_t(group) * kGroupTiles, kGroupTiles, q, SlackLimit(bound()),
                   tiles);
            for (const auto& [tile_distance, slot] : tiles) {
                if (tile_distance > SlackLimit(bound())) break;
                VisitTile(std::size_t(slot), u, v, skip, visit);
            }
        }
    }

    /// Calls visit(pixel) for every finite pixel outside the square window of half-width
    /// `skip` around (u, v) whose tile may hold a point at squared distance <= bound() from p,
    /// tiles in rings of growing distance; stops early once done(ring) says that every pixel at
    /// least `ring` pixels from (u, v) is irrelevant.
    template <class Bound, class Done, class Visit>
    void Search(const Eigen::Vector3f& p, int u, int v, int skip, Bound bound, Done done,
                Visit visit) const {
        const float q[3] = {p.x(), p.y(), p.z()};
        const int tu = u / kTile, tv = v / kTile;
        const int last = std::max({tu, tiles_u_ - 1 - tu, tv, tiles_v_ - 1 - tv});
        for (int ring = 0; ring <= last; ++ring) {
            if (ring >= 2 && done((ring - 1) * kTile + 1)) return;
            VisitRing(tiles_u_, tiles_v_, tu, tv, ring, [&](int x, int y) {
                const std::size_t slot = Slot(x, y);
                if (tiles_.SquaredDistance(slot, q) > SlackLimit(bound())) return;
                VisitTile(slot, u, v, skip, [&](int x0, int x1, int row) {
                    for (int px = x0; px <= x1; ++px) visit(std::size_t(row) * frame_.width + px);
                });
            });
        }
    }

   private:
    static constexpr int kGroup = 8;
    static constexpr int kGroupTiles = kGroup * kGroup;

    // Boxes as structure of arrays, empty ones +inf .. -inf.
    struct Boxes {
        explicit Boxes(std::size_t count) {
            for (auto& axis : lo) axis.assign(count, std::numeric_limits<float>::infinity());
            for (auto& axis : hi) axis.assign(count, -std::numeric_limits<float>::infinity());
        }
        std::size_t size() const { return lo[0].size(); }
        // By the `count` pixels of `padded` from `index`: std::min(box, value) and
        // std::max(box, value) keep the box when the value is NaN (an invalid pixel).
        void Extend(std::size_t box, const PaddedFrame& padded, std::size_t index, int count) {
            const float* axes[3] = {padded.x() + index, padded.y() + index, padded.z() + index};
            for (int axis = 0; axis < 3; ++axis) {
                float low = lo[axis][box], high = hi[axis][box];
                for (int i = 0; i < count; ++i) {
                    low = std::min(low, axes[axis][i]);
                    high = std::max(high, axes[axis][i]);
                }
                lo[axis][box] = low;
                hi[axis][box] = high;
            }
        }
        void Extend(std::size_t box, const Boxes& other, std::size_t other_box) {
            for (int axis = 0; axis < 3; ++axis) {
                lo[axis][box] = std::min(lo[axis][box], other.lo[axis][other_box]);
                hi[axis][box] = std::max(hi[axis][box], other.hi[axis][other_box]);
            }
        }
        float SquaredDistance(std::size_t box, const float* p) const {
            const float box_lo[3] = {lo[0][box], lo[1][box], lo[2][box]};
            const float box_hi[3] = {hi[0][box], hi[1][box], hi[2][box]};
            return BoxSquaredDistance(box_lo, box_hi, p);
        }
        std::array<std::vector<float>, 3> lo, hi;
    };

    // (box distance, box) of the boxes first .. first + count - 1 within `limit`, ascending.
    static void Within(const Boxes& boxes, std::size_t first, std::size_t count, const float* q,
                       float limit, std::vector<std::pair<float, int>>& within) {
        within.clear();
        for (std::size_t chunk = first; chunk < first + count; chunk += kGroupTiles) {
            const std::size_t size = std::min<std::size_t>(kGroupTiles, first + count - chunk);
            float distance[kGroupTiles];
            for (std::size_t i = 0; i < size; ++i) {
                distance[i] = boxes.SquaredDistance(chunk + i, q);
            }
            for (std::size_t i = 0; i < size; ++i) {
                if (distance[i] <= limit) within.emplace_back(distance[i], int(chunk + i));
            }
        }
        std::sort(within.begin(), within.end());
    }

    // Calls visit(x0, x1, row) for the pixel runs of tile `slot` outside the square window of
    // half-width `skip` around (u, v).
    template <class Visit>
    void VisitTile(std::size_t slot, int u, int v, int skip, Visit visit) const {
        const auto [x, y] = TileOf(slot);
        const int y1 = std::min(frame_.height, (y + 1) * kTile);
        const int x1 = std::min(frame_.width, (x + 1) * kTile);
        const int x0 = x * kTile;
        for (int py = y * kTile; py < y1; ++py) {
            if (std::abs(py - v) > skip) {
                visit(x0, x1 - 1, py);
                continue;
            }
            if (x0 < u - skip) visit(x0, std::min(x1 - 1, u - skip - 1), py);
            if (x1 - 1 > u + skip) visit(std::max(x0, u + skip + 1), x1 - 1, py);
        }
    }

    // Group-major slot of tile (x, y).
    std::size_t Slot(int x, int y) const {
        const std::size_t group = std::size_t(y / kGroup) * groups_u_ + x / kGroup;
        return group * kGroupTiles + std::size_t(y % kGroup) * kGroup + x % kGroup;
    }
    std::pair<int, int> TileOf(std::size_t slot) const {
        const int group = int(slot / kGroupTiles), within = int(slot % kGroupTiles);
        return {group % groups_u_ * kGroup + within % kGroup,
                group / groups_u_ * kGroup + within / kGroup};
    }

    const Frame& frame_;
    int tiles_u_, tiles_v_, groups_u_, groups_v_;
    Boxes tiles_;   // group-major slots; the slots beyond the frame's tiles stay empty
    Boxes groups_;  // boxes of kGroup × kGroup tiles
};


// Calls visit(d²) for the pixels of row `row` from column `first` to `last` whose squared
// distance to p is below limit() (re-read after every call), four at a time.
template <class Limit, class Visit>
void VisitRowRun(const PaddedFrame& padded, int first, int last, int row, const float* p,
                 Limit limit, Visit visit) {
    float d[4];
    std::size_t index = padded.Index(first, row);
    for (int x = first; x <= last; x += 4, index += 4) {
        unsigned mask = padded.Distances4(index, p, limit(), d);
        if (last - x < 3) mask &= (1u << (last - x + 1)) - 1u;
        for (; mask != 0; mask &= mask - 1) {
            const int lane = __builtin_ctz(mask);
            if (d[lane] < limit()) visit(d[lane]);
        }
    }
}

// Calls visit(d²) for the pixels at Chebyshev distance `ring` >= 1 from (u, v) closer than
// limit() (pixels outside the image are NaN in `padded`).
template <class Limit, class Visit>
void VisitPaddedRing(const PaddedFrame& padded, int u, int v, int ring, const float* p,
                     Limit limit, Visit visit) {
    VisitRowRun(padded, u - ring, u + ring, v - ring, p, limit, visit);
    VisitRowRun(padded, u - ring, u + ring, v + ring, p, limit, visit);
    const std::size_t left = padded.Index(u - ring, v - ring + 1), stride = padded.stride();
    for (int y = 1 - ring; y < ring; ++y) {
        const std::size_t at = left + std::size_t(y + ring - 1) * stride;
        const float a = padded.Distance(at, p);
        if (a < limit()) visit(a);
        const float b = padded.Distance(at + 2 * ring, p);
        if (b < limit()) visit(b);
    }
}


// Whether the AVX2 kernels run: the CPU has AVX2 and the environment does not set
// PIPEWALL_DISABLE_AVX2 (which the tests use to check the SSE2 ones).
inline bool HasAvx2() {
    static const bool cpu = __builtin_cpu_supports("avx2");
    return cpu && std::getenv("PIPEWALL_DISABLE_AVX2") == nullptr;
}


#if defined(__SSE2__)
// Internal linkage on purpose: the kernels of window_kernels.h are instantiated on it in each
// file, and an instantiation must stay that file's own (see window_kernels.h).
namespace {
struct Sse2Lanes {
    using V = __m128;
    static V Load(const float* p) { return _mm_loadu_ps(p); }
    static void Store(float* p, V v) { _mm_storeu_ps(p, v); }
    static V Broadcast(float value) { return _mm_set1_ps(value); }
    static V Add(V a, V b) { return _mm_add_ps(a, b); }
    static V Sub(V a, V b) { return _mm_sub_ps(a, b); }
    static V Mul(V a, V b) { return _mm_mul_ps(a, b); }
    static V Min(V a, V b) { return _mm_min_ps(a, b); }
    static V Max(V a, V b) { return _mm_max_ps(a, b); }
    static V Less(V a, V b) { return _mm_cmplt_ps(a, b); }
    static V And(V a, V b) { return _mm_and_ps(a, b); }
    static bool AllLess(V a, V b) { return _mm_movemask_ps(Less(a, b)) == 0xF; }
};

}  // namespace
#endif

}  // namespace pipewall::detail
