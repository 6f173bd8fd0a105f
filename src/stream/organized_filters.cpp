#include "pipewall/stream/organized_filters.h"

#include <pcl/filters/passthrough.h>
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <utility>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include "core/kd_tree.h"
#include "core/sor_threshold.h"
#include "core/timing.h"
#include "pipewall/error.h"
#include "stream/detail/window_kernels.h"

namespace pipewall {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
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

bool IsFinite(const Eigen::Vector3f& p) { return p.allFinite(); }

// FLANN's / nanoflann's L2_Simple: (a - b)² summed in float in x, y, z order.
float SquaredDistance(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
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

PaddedFrame& ThreadPaddedFrame(const Frame& frame) {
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

// The finite points of a frame with their pixel → compact index map.
class FrameIndex {
   public:
    explicit FrameIndex(const Frame& frame) : compact_(frame.points.size(), -1) {
        for (std::size_t i = 0; i < frame.points.size(); ++i) {
            if (!IsFinite(frame.points[i])) continue;
            compact_[i] = static_cast<std::int32_t>(cloud_.points.size());
            cloud_.points.push_back(frame.points[i]);
        }
    }
    const PointCloud& cloud() const { return cloud_; }
    std::int32_t compact(std::size_t pixel) const { return compact_[pixel]; }

   private:
    std::vector<std::int32_t> compact_;
    PointCloud cloud_;
};

FrameFilterResult StartResult(const Frame& frame) {
    FrameFilterResult result;
    result.frame.camera_id = frame.camera_id;
    result.frame.sequence = frame.sequence;
    result.frame.capture_ns = frame.capture_ns;
    result.frame.intrinsics = frame.intrinsics;
    result.frame.pose = frame.pose;
    result.points_in = frame.CountValid();
    if (result.points_in == 0) {
        throw InputError("stream.filter: the frame has no finite point, got " +
                         std::to_string(frame.points.size()) + " invalid pixels");
    }
    return result;
}

// Organized output: the input with the pixels where keep(pixel) is false set to NaN.
template <class Keep>
void MaskFrame(const Frame& frame, FrameFilterResult& result, Keep keep) {
    result.frame.width = frame.width;
    result.frame.height = frame.height;
    result.frame.organized = frame.organized;
    result.frame.points = frame.points;
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        if (!IsFinite(frame.points[i])) continue;
        if (keep(i)) {
            ++result.points_out;
        } else {
            result.frame.points[i] = Eigen::Vector3f::Constant(kNaN);
        }
    }
    if (!frame.organized) {
        auto& points = result.frame.points;
        points.erase(std::remove_if(points.begin(), points.end(),
                                    [](const Eigen::Vector3f& p) { return !IsFinite(p); }),
                     points.end());
        result.frame.width = static_cast<int>(points.size());
        result.frame.height = 1;
    }
}

void SetUnorganized(FrameFilterResult& result, std::vector<Eigen::Vector3f> points) {
    result.frame.organized = false;
    result.frame.width = static_cast<int>(points.size());
    result.frame.height = 1;
    result.points_out = points.size();
    result.frame.points = std::move(points);
}

// Selection of the unorganized pipewall filters, mapped back to pixels.
template <class Run>
void SelectThroughCloud(const Frame& frame, FrameFilterResult& result, Run run) {
    const FrameIndex index(frame);
    std::vector<std::uint8_t> keep(index.cloud().size(), 0);
    try {
        for (std::uint32_t i : run(index.cloud()).kept_indices) keep[i] = 1;
    } catch (const InputError&) {
        // "every point was removed" is a valid stream frame; other input errors were ruled out.
    }
    MaskFrame(frame, result, [&](std::size_t pixel) { return keep[index.compact(pixel)] != 0; });
}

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

using detail::kGroupLanes;
using detail::kMaxSlots;
using detail::NearestOfGroupFunction;

#if defined(__SSE2__)
// slots[s * kGroupLanes + lane] = the s-th smallest squared distance of lane `lane`.
using GroupSlots = float[kMaxSlots * kGroupLanes];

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

// Whether the AVX2 kernels run: the CPU has AVX2 and the environment does not set
// PIPEWALL_DISABLE_AVX2 (which the tests use to check the SSE2 ones).
bool HasAvx2() {
    static const bool cpu = __builtin_cpu_supports("avx2");
    return cpu && std::getenv("PIPEWALL_DISABLE_AVX2") == nullptr;
}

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

// Exact SOR when window == 0; WindowedOutlierParams' approximation over the window of
// half-width `window` otherwise.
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

// VoxelDownsample on the finite points of a frame, single-threaded (VoxelDownsample runs its
// passes on TBB): the same float voxel coordinates, 64-bit keys (x fastest, then y, z) and
// per-voxel double sums in point order, with the (key, point) sort done as a stable LSD radix
// sort on the key bits of key << kIndexBits | point. Frames with 2^kIndexBits points or more, or
// keys too wide for the packing, go to VoxelDownsample itself.
void RunVoxelGrid(const Frame& frame, const VoxelGridParams& params, FrameFilterResult& result) {
    constexpr int kIndexBits = 19, kDigitBits = 11;
    constexpr double kMaxCoordinate = 1.0e9;  // far inside int64 and the key packing
    const float inverse_leaf = 1.0f / static_cast<float>(params.leaf_size);
    thread_local std::vector<std::array<std::int64_t, 3>> cells;
    thread_local std::vector<std::uint32_t> pixels;
    thread_local std::vector<std::uint64_t> keys, sorted;
    cells.clear();
    pixels.clear();
    bool packable = result.points_in < (std::size_t(1) << kIndexBits);
    std::array<std::int64_t, 3> lo{}, hi{};
    for (std::size_t i = 0; i < frame.points.size() && packable; ++i) {
        const Eigen::Vector3f& p = frame.points[i];
        if (!IsFinite(p)) continue;
        std::array<std::int64_t, 3> cell;
        for (int a = 0; a < 3; ++a) {
            const float c = std::floor(p[a] * inverse_leaf);
            packable = packable && std::abs(c) < kMaxCoordinate;
            cell[a] = packable ? static_cast<std::int64_t>(c) : 0;
            lo[a] = cells.empty() ? cell[a] : std::min(lo[a], cell[a]);
            hi[a] = cells.empty() ? cell[a] : std::max(hi[a], cell[a]);
        }
        cells.push_back(cell);
        pixels.push_back(static_cast<std::uint32_t>(i));
    }
    const std::array<std::uint64_t, 3> dims{std::uint64_t(hi[0] - lo[0]) + 1,
                                            std::uint64_t(hi[1] - lo[1]) + 1,
                                            std::uint64_t(hi[2] - lo[2]) + 1};
    const long double voxels = static_cast<long double>(dims[0]) * dims[1] * dims[2];
    if (!packable || voxels > static_cast<long double>(std::uint64_t(1) << (64 - kIndexBits))) {
        SetUnorganized(result, VoxelDownsample(ToPointCloud(frame), params).cloud.points);
        return;
    }
    const std::size_t n = cells.size();
    keys.resize(n);
    sorted.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const auto& c = cells[i];
        const std::uint64_t key =
            (std::uint64_t(c[2] - lo[2]) * dims[1] + std::uint64_t(c[1] - lo[1])) * dims[0] +
            std::uint64_t(c[0] - lo[0]);
        keys[i] = key << kIndexBits | i;
    }
    int key_bits = 0;
    while (key_bits < 64 - kIndexBits && (std::uint64_t(1) << key_bits) < std::uint64_t(voxels)) {
        ++key_bits;
    }
    // Stable passes over the key digits only: equal keys keep their point order.
    std::vector<std::size_t> bucket(std::size_t(1) << kDigitBits);
    for (int shift = kIndexBits; shift < kIndexBits + key_bits; shift += kDigitBits) {
        std::fill(bucket.begin(), bucket.end(), 0);
        const std::uint64_t mask = (std::uint64_t(1) << kDigitBits) - 1;
        for (const std::uint64_t key : keys) ++bucket[(key >> shift) & mask];
        std::size_t start = 0;
        for (auto& b : bucket) start += std::exchange(b, start);
        for (const std::uint64_t key : keys) sorted[bucket[(key >> shift) & mask]++] = key;
        keys.swap(sorted);
    }
    std::vector<Eigen::Vector3f> centroids;
    const std::uint64_t index_mask = (std::uint64_t(1) << kIndexBits) - 1;
    for (std::size_t first = 0; first < n;) {
        const std::uint64_t key = keys[first] >> kIndexBits;
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        std::size_t last = first;
        for (; last < n && (keys[last] >> kIndexBits) == key; ++last) {
            sum += frame.points[pixels[keys[last] & index_mask]].cast<double>();
        }
        centroids.push_back((sum / double(last - first)).cast<float>());
        first = last;
    }
    SetUnorganized(result, std::move(centroids));
}

// The SOR parameters of the exact or the windowed SOR; nullptr for the other filters.
const StatisticalOutlierParams* SorParamsOf(const FrameFilterParams& params) {
    if (const auto* sor = std::get_if<StatisticalOutlierParams>(&params)) return sor;
    if (const auto* windowed = std::get_if<WindowedOutlierParams>(&params)) return &windowed->sor;
    return nullptr;
}

pcl::PointCloud<pcl::PointXYZ> ToPcl(const PointCloud& cloud) {
    pcl::PointCloud<pcl::PointXYZ> out;
    out.resize(cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        out[i] = pcl::PointXYZ(cloud.points[i].x(), cloud.points[i].y(), cloud.points[i].z());
    }
    out.width = static_cast<std::uint32_t>(cloud.size());
    out.height = 1;
    out.is_dense = true;
    return out;
}

// PCL filters on the finite points (a dense cloud, so PCL searches a k-d tree, not its
// approximate OrganizedNeighbor).
void RunPcl(const Frame& frame, const FrameFilterParams& params, FrameFilterResult& result) {
    const FrameIndex index(frame);
    const auto input = ToPcl(index.cloud()).makeShared();
    if (const auto* voxel = std::get_if<VoxelGridParams>(&params)) {
        const Aabb box = BoundsOf(index.cloud().points);
        const double inverse = 1.0 / voxel->leaf_size;
        double cells = 1.0;
        for (int axis = 0; axis < 3; ++axis) {
            cells *= std::floor((box.max[axis] - box.min[axis]) * inverse) + 1.0;
        }
        if (cells > double(std::numeric_limits<std::int32_t>::max())) {
            std::ostringstream message;
            message << "stream.filter.voxelgrid: PCL's voxel indices overflow 32 bits (it would "
                       "return the cloud unfiltered), got "
                    << cells << " cells";
            throw InputError(message.str());
        }
        pcl::VoxelGrid<pcl::PointXYZ> grid;
        grid.setInputCloud(input);
        const float leaf = static_cast<float>(voxel->leaf_size);
        grid.setLeafSize(leaf, leaf, leaf);
        pcl::PointCloud<pcl::PointXYZ> out;
        grid.filter(out);
        std::vector<Eigen::Vector3f> points;
        points.reserve(out.size());
        for (const auto& q : out.points) points.emplace_back(q.x, q.y, q.z);
        SetUnorganized(result, std::move(points));
        return;
    }
    pcl::Indices kept;
    if (const auto* pass = std::get_if<PassThroughParams>(&params)) {
        if (pass->field == PassThroughField::kRadius) {
            throw ConfigError("stream.filter.passthrough: PCL has no radius field, got radius");
        }
        pcl::PassThrough<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setFilterFieldName(pass->field == PassThroughField::kX   ? "x"
                                  : pass->field == PassThroughField::kY ? "y"
                                                                        : "z");
        filter.setFilterLimits(static_cast<float>(pass->min), static_cast<float>(pass->max));
        filter.setNegative(pass->negative);
        filter.filter(kept);
    } else if (const auto* sor = SorParamsOf(params)) {
        pcl::StatisticalOutlierRemoval<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setMeanK(sor->mean_k);
        filter.setStddevMulThresh(sor->multiplier);
        filter.filter(kept);
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        pcl::RadiusOutlierRemoval<pcl::PointXYZ> filter;
        filter.setInputCloud(input);
        filter.setRadiusSearch(ror->radius);
        filter.setMinNeighborsInRadius(ror->min_neighbors);
        filter.filter(kept);
    }
    std::vector<std::uint8_t> keep(index.cloud().size(), 0);
    for (const auto i : kept) keep[static_cast<std::size_t>(i)] = 1;
    MaskFrame(frame, result, [&](std::size_t pixel) { return keep[index.compact(pixel)] != 0; });
}

void ValidateFrameFilter(const FrameFilterParams& params) {
    if (const auto* windowed = std::get_if<WindowedOutlierParams>(&params)) windowed->Validate();
    if (const auto* sor = SorParamsOf(params)) {
        sor->Validate();
        if (sor->mean_k <= 0) {
            throw ConfigError("stream.filter.sor: mean_k must be > 0, got " +
                              std::to_string(sor->mean_k));
        }
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        ror->Validate();
        if (!(ror->radius > 0.0)) {
            std::ostringstream message;
            message << "stream.filter.ror: radius must be > 0, got " << ror->radius;
            throw ConfigError(message.str());
        }
    } else {
        std::visit([](const auto& p) { p.Validate(); }, params);
    }
}

double ParseNumber(const std::string& text, const std::string& spec) {
    try {
        std::size_t used = 0;
        const double value = std::stod(text, &used);
        if (used == text.size()) return value;
    } catch (const std::exception&) {
    }
    throw ConfigError("stream.filter: \"" + text + "\" is not a number, got \"" + spec + "\"");
}

}  // namespace

void WindowedOutlierParams::Validate() const {
    if (half_window < 1 || half_window > kMaxWindow) {
        throw ConfigError("stream.filter.sorwindow: half_window must be in [1, " +
                          std::to_string(kMaxWindow) + "], got " + std::to_string(half_window));
    }
}

FrameFilterResult FilterFrame(const Frame& frame, const FrameFilterParams& params,
                              FilterImplementation implementation) {
    const auto start = std::chrono::steady_clock::now();
    ValidateFrameFilter(params);
    FrameFilterResult result = StartResult(frame);
    if (implementation == FilterImplementation::kPcl) {
        RunPcl(frame, params, result);
    } else if (const auto* pass = std::get_if<PassThroughParams>(&params)) {
        MaskFrame(frame, result, [&](std::size_t pixel) {
            return PassThroughKeeps(
                *pass, PassThroughFieldValue(frame.points[pixel], pass->field));
        });
    } else if (const auto* voxel = std::get_if<VoxelGridParams>(&params)) {
        RunVoxelGrid(frame, *voxel, result);
    } else if (const auto* sor = SorParamsOf(params)) {
        if (frame.organized) {
            const auto* windowed = std::get_if<WindowedOutlierParams>(&params);
            RunStatisticalOrganized(frame, *sor, windowed ? windowed->half_window : 0, result);
        } else {
            SelectThroughCloud(frame, result,
                               [&](const PointCloud& c) { return RemoveStatisticalOutliers(c, *sor); });
        }
    } else if (const auto* ror = std::get_if<RadiusOutlierParams>(&params)) {
        if (frame.organized) {
            RunRadiusOrganized(frame, *ror, result);
        } else {
            SelectThroughCloud(frame, result,
                               [&](const PointCloud& c) { return RemoveRadiusOutliers(c, *ror); });
        }
    }
    result.seconds = detail::SecondsSince(start);
    return result;
}

std::string FrameFilterName(const FrameFilterParams& params) {
    switch (params.index()) {
        case 0: return "passthrough";
        case 1: return "voxelgrid";
        case 2: return "sor";
        case 3: return "ror";
        default: return "sorwindow";
    }
}

FrameFilterParams ParseFrameFilter(const std::string& spec) {
    std::vector<std::string> parts;
    std::stringstream stream(spec);
    for (std::string part; std::getline(stream, part, ':');) parts.push_back(part);
    const auto expect = [&](std::size_t count, const char* form) {
        if (parts.size() != count) {
            throw ConfigError(std::string("stream.filter: expected ") + form + ", got \"" + spec +
                              "\"");
        }
    };
    if (parts.empty()) throw ConfigError("stream.filter: empty filter spec, got \"\"");
    FrameFilterParams params;
    if (parts[0] == "passthrough") {
        expect(4, "passthrough:<x|y|z>:<min>:<max>");
        PassThroughParams pass;
        if (parts[1] == "x") {
            pass.field = PassThroughField::kX;
        } else if (parts[1] == "y") {
            pass.field = PassThroughField::kY;
        } else if (parts[1] == "z") {
            pass.field = PassThroughField::kZ;
        } else {
            throw ConfigError("stream.filter: passthrough field must be x, y or z, got \"" +
                              parts[1] + "\"");
        }
        pass.min = ParseNumber(parts[2], spec);
        pass.max = ParseNumber(parts[3], spec);
        params = pass;
    } else if (parts[0] == "voxelgrid") {
        expect(2, "voxelgrid:<leaf>");
        params = VoxelGridParams{ParseNumber(parts[1], spec)};
    } else if (parts[0] == "sor") {
        expect(3, "sor:<K>:<m>");
        StatisticalOutlierParams sor;
        sor.mean_k = static_cast<int>(ParseNumber(parts[1], spec));
        sor.multiplier = ParseNumber(parts[2], spec);
        params = sor;
    } else if (parts[0] == "sorwindow") {
        if (parts.size() != 4) expect(3, "sorwindow:<K>:<m>[:<w>]");
        WindowedOutlierParams windowed;
        windowed.sor.mean_k = static_cast<int>(ParseNumber(parts[1], spec));
        windowed.sor.multiplier = ParseNumber(parts[2], spec);
        if (parts.size() == 4) windowed.half_window = static_cast<int>(ParseNumber(parts[3], spec));
        params = windowed;
    } else if (parts[0] == "ror") {
        expect(3, "ror:<r>:<K>");
        RadiusOutlierParams ror;
        ror.radius = ParseNumber(parts[1], spec);
        ror.min_neighbors = static_cast<int>(ParseNumber(parts[2], spec));
        params = ror;
    } else {
        throw ConfigError(
            "stream.filter: unknown filter (passthrough, voxelgrid, sor, ror, sorwindow), got \"" +
            parts[0] + "\"");
    }
    ValidateFrameFilter(params);
    return params;
}

}  // namespace pipewall
