#pragma once

#include <tbb/parallel_sort.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/types.h"

namespace pipewall::detail {

/// A uniform hash grid over a fixed point set: cubic cells of edge `cell_size`, points listed in
/// cell order, occupied cells found through an open-addressing table. Queries are const and
/// thread-safe. Within a cell the points keep their input order, so every traversal is
/// deterministic whatever the thread count.
class PointGrid {
   public:
    PointGrid() = default;

    /// Buckets `points` (mm) into cells of edge `cell_size` (mm, > 0) anchored at `origin`.
    /// Throws InputError when a point lies more than 2^20 cells from `origin`.
    PointGrid(const std::vector<Eigen::Vector3f>& points, double cell_size,
              const Eigen::Vector3d& origin)
        : cell_size_(cell_size), inv_cell_(1.0 / cell_size), origin_(origin), id_(NextId()) {
        const std::size_t n = points.size();
        std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
        for (std::size_t i = 0; i < n; ++i) {
            Eigen::Vector3i c = CellOf(points[i].cast<double>());
            if (!InRange(c))
                throw InputError("recon.grid: point farther than 2^20 cells from the origin, got " +
                                 std::to_string(points[i].norm()) + " mm");
            keyed[i] = {Key(c), static_cast<std::uint32_t>(i)};
        }
        tbb::parallel_sort(keyed.begin(), keyed.end());
        order_.resize(n);
        std::size_t cells = 0;
        for (std::size_t i = 0; i < n; ++i) {
            order_[i] = keyed[i].second;
            if (i == 0 || keyed[i].first != keyed[i - 1].first) ++cells;
        }
        std::size_t capacity = 16;
        while (capacity < 2 * cells) capacity *= 2;
        mask_ = capacity - 1;
        table_.assign(capacity, Slot{});
        for (std::size_t i = 0; i < n;) {
            std::size_t j = i;
            while (j < n && keyed[j].first == keyed[i].first) ++j;
            std::size_t s = Hash(keyed[i].first) & mask_;
            while (table_[s].key != kEmpty) s = (s + 1) & mask_;
            table_[s] = {keyed[i].first, static_cast<std::uint32_t>(i),
                         static_cast<std::uint32_t>(j)};
            i = j;
        }
    }

    /// Input indices of the points in cell order; the ranges handed to visitors index this.
    const std::vector<std::uint32_t>& order() const { return order_; }

    /// Cell edge, mm.
    double cell_size() const { return cell_size_; }

    /// Calls `visit(begin, end)` for every occupied cell overlapping the box [lo, hi] (same frame
    /// as the points); [begin, end) are positions in order().
    template <class Visit>
    void ForEachCellInBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                          Visit&& visit) const {
        if (table_.empty()) return;
        const Eigen::Vector3i c0 = CellOf(lo);
        const Eigen::Vector3i c1 = CellOf(hi);
        for (int cx = c0.x(); cx <= c1.x(); ++cx)
            for (int cy = c0.y(); cy <= c1.y(); ++cy)
                for (int cz = c0.z(); cz <= c1.z(); ++cz) {
                    const Eigen::Vector3i c(cx, cy, cz);
                    if (!InRange(c)) continue;
                    const Slot* slot = Find(Key(c));
                    if (slot) visit(slot->begin, slot->end);
                }
    }

    /// The occupied cells of the last box a thread asked about.
    struct BoxCache {
        std::uint64_t grid_id = 0;
        Eigen::Vector3i c0 = Eigen::Vector3i::Zero(), c1 = Eigen::Vector3i::Zero();
        std::vector<std::pair<std::uint32_t, std::uint32_t>> ranges;
    };

    /// ForEachCellInBox, reusing the cell lookups of the previous query when the box covers the
    /// same cells: a marching-cubes sweep asks about neighbouring corners one after the other,
    /// and looking the cells up again was most of a field evaluation. Same cells, same order.
    template <class Visit>
    void ForEachCellInBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, BoxCache& cache,
                          Visit&& visit) const {
        if (table_.empty()) return;
        const Eigen::Vector3i c0 = CellOf(lo);
        const Eigen::Vector3i c1 = CellOf(hi);
        if (cache.grid_id != id_ || cache.c0 != c0 || cache.c1 != c1) {
            cache.ranges.clear();
            ForEachCellInBox(lo, hi, [&](std::uint32_t begin, std::uint32_t end) {
                cache.ranges.emplace_back(begin, end);
            });
            cache.grid_id = id_;
            cache.c0 = c0;
            cache.c1 = c1;
        }
        for (const auto& [begin, end] : cache.ranges) visit(begin, end);
    }

   private:
    static std::uint64_t NextId() {
        static std::atomic<std::uint64_t> next{1};
        return next++;
    }

    struct Slot {
        std::uint64_t key = kEmpty;
        std::uint32_t begin = 0;
        std::uint32_t end = 0;
    };
    static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
    static constexpr int kHalfRange = 1 << 20;

    Eigen::Vector3i CellOf(const Eigen::Vector3d& p) const {
        const Eigen::Vector3d q = (p - origin_) * inv_cell_;
        // Clamp before the cast so that far-away query boxes cannot overflow int.
        auto cell = [](double v) {
            return static_cast<int>(std::floor(std::clamp(v, -2.0 * kHalfRange, 2.0 * kHalfRange)));
        };
        return {cell(q.x()), cell(q.y()), cell(q.z())};
    }
    static bool InRange(const Eigen::Vector3i& c) {
        return (c.array() >= -kHalfRange).all() && (c.array() < kHalfRange).all();
    }
    static std::uint64_t Key(const Eigen::Vector3i& c) {
        return (static_cast<std::uint64_t>(c.x() + kHalfRange) << 42) |
               (static_cast<std::uint64_t>(c.y() + kHalfRange) << 21) |
               static_cast<std::uint64_t>(c.z() + kHalfRange);
    }
    // Every key bit must reach the low bits the table mask keeps: a multiplicative hash's low bits
    // see only the key's low bits, which left the x field (bits 42+) out, so all cells along the
    // pipe axis shared a probe chain (half of the RIMLS evaluation time went into probing).
    static std::size_t Hash(std::uint64_t key) {
        key ^= key >> 33;
        key *= 0xff51afd7ed558ccdull;
        key ^= key >> 33;
        key *= 0xc4ceb9fe1a85ec53ull;
        key ^= key >> 33;
        return static_cast<std::size_t>(key);
    }
    const Slot* Find(std::uint64_t key) const {
        std::size_t s = Hash(key) & mask_;
        while (table_[s].key != kEmpty) {
            if (table_[s].key == key) return &table_[s];
            s = (s + 1) & mask_;
        }
        return nullptr;
    }

    double cell_size_ = 1.0;
    double inv_cell_ = 1.0;
    Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
    std::vector<std::uint32_t> order_;
    std::vector<Slot> table_;
    std::size_t mask_ = 0;
    std::uint64_t id_ = 0;  ///< tells grids apart in a BoxCache; 0 = empty grid
};

/// Throws InputError (`<where>: <wall> point <i> must be finite ...`) for a NaN or infinite point.
inline void CheckWallPointsFinite(const PointCloud& cloud, const std::string& where,
                                  const char* wall) {
    for (std::size_t i = 0; i < cloud.points.size(); ++i)
        if (!cloud.points[i].allFinite())
            throw InputError(where + ": " + wall + " point " + std::to_string(i) +
                             " must be finite, got a NaN or infinite coordinate");
}

/// A PointGrid of cell `cell_size` over one wall's points, anchored at their bounds' corner.
/// Throws InputError as CheckWallPointsFinite does.
inline PointGrid WallPointGrid(const PointCloud& cloud, double cell_size, const std::string& where,
                               const char* wall) {
    CheckWallPointsFinite(cloud, where, wall);
    const Aabb box = BoundsOf(cloud.points);
    const Eigen::Vector3d origin =
        box.valid() ? Eigen::Vector3d(box.min.cast<double>()) : Eigen::Vector3d::Zero();
    return PointGrid(cloud.points, cell_size, origin);
}

/// Each point of `cloud` with its `value`, in `grid`'s cell order (position q holds point
/// grid.order()[q]): the per-hit loops then read one contiguous array instead of following the
/// order through the cloud and the values.
inline std::vector<Eigen::Vector4f> PointsInCellOrder(const PointGrid& grid, const PointCloud& cloud,
                                                      const std::vector<float>& value) {
    std::vector<Eigen::Vector4f> ordered(grid.order().size());
    for (std::size_t q = 0; q < ordered.size(); ++q) {
        const std::uint32_t index = grid.order()[q];
        ordered[q] << cloud.points[index], value[index];
    }
    return ordered;
}

}  // namespace pipewall::detail
