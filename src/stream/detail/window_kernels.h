#pragma once

// The SIMD pixel-window kernels of the organized SOR and ROR, written once over a lane type and
// compiled twice: with SSE2 in organized_filters.cpp and with AVX2 in window_kernels_avx2.cpp
// (-mavx2), chosen at run time. Only templates on the lane type live here, so each translation
// unit's instantiations stay its own (the lane types have internal linkage) and no AVX2 code can
// be picked by the linker for the SSE2 path (which is why no standard library function is
// called here).

#include <cstddef>

namespace pipewall::detail {

/// Pixels per group of the search: two SSE2 runs of four, or one AVX2 run of eight.
constexpr int kGroupLanes = 8;
/// Most slots a group keeps per lane (K < 16).
constexpr int kMaxSlots = 16;
/// Offsets are taken eight at a time (every ring of the window has 8·ring pixels).
constexpr int kOffsetBlock = 8;

/// Squared distances of the run's lanes (at px, py, pz) to the pixels `offset` from them in the
/// padded frame x, y, z: the oracle's float operations, (a - b)² summed in x, y, z order, no
/// FMA; NaN for an invalid pixel.
template <class Lanes>
typename Lanes::V SquaredDistances(typename Lanes::V px, typename Lanes::V py,
                                   typename Lanes::V pz, const float* x, const float* y,
                                   const float* z, std::ptrdiff_t offset) {
    using V = typename Lanes::V;
    const V dx = Lanes::Sub(px, Lanes::Load(x + offset));
    const V dy = Lanes::Sub(py, Lanes::Load(y + offset));
    const V dz = Lanes::Sub(pz, Lanes::Load(z + offset));
    return Lanes::Add(Lanes::Add(Lanes::Mul(dx, dx), Lanes::Mul(dy, dy)), Lanes::Mul(dz, dz));
}

/// The kSlots smallest squared distances (ascending, +inf when fewer) of each of the pixels of
/// one SIMD run (lane i = the pixel at x[i], y[i], z[i]) to the pixels at `offsets` from it,
/// merged into slots[s * kGroupLanes + lane], which hold the smallest so far. `count` is a
/// multiple of kOffsetBlock. Each block of eight distances is sorted by a 19-comparator network
/// and merged into the slots (the kSlots smallest of two sorted lists are the pairwise minima
/// of one with the other reversed, a bitonic sequence, then sorted by a bitonic merger): about
/// half the min/max operations of inserting the distances one at a time, and no branch. The
/// distances are the oracle's float operations (no FMA); an invalid pixel's NaN becomes +inf.
///
/// Lanes provides the vector type V and Load, Store, Broadcast, Add, Sub, Mul, and Min / Max
/// with the semantics of minps / maxps (the second operand when either is NaN); for the counts
/// also Less (all-ones lanes where a < b), And, and AllLess (a < b in every lane).
template <class Lanes, int kSlots>
void NearestOfRun(const float* x, const float* y, const float* z, const std::ptrdiff_t* offsets,
                  std::size_t count, float* slots) {
    static_assert(kSlots >= 1 && kSlots <= kMaxSlots, "slots must fit the merger");
    using V = typename Lanes::V;
    const V px = Lanes::Load(x), py = Lanes::Load(y), pz = Lanes::Load(z);
    // A builtin, not std::numeric_limits: no library function gets compiled with AVX2.
    const V infinity = Lanes::Broadcast(__builtin_inff());
    const auto compare_exchange = [](V& low, V& high) {
        const V minimum = Lanes::Min(low, high);
        high = Lanes::Max(low, high);
        low = minimum;
    };
    V best[kSlots];
    for (int s = 0; s < kSlots; ++s) best[s] = Lanes::Load(slots + s * kGroupLanes);
    for (std::size_t i = 0; i < count; i += kOffsetBlock) {
        V d[kOffsetBlock];
#pragma GCC unroll 8
        for (int j = 0; j < kOffsetBlock; ++j) {
            const V squared = SquaredDistances<Lanes>(px, py, pz, x, y, z, offsets[i + j]);
            d[j] = Lanes::Min(squared, infinity);
        }
        // Batcher's odd-even merge sort of eight.
        constexpr int kSortPairs[19][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3}, {4, 6},
                                           {5, 7}, {1, 2}, {5, 6}, {0, 4}, {1, 5}, {2, 6}, {3, 7},
                                           {2, 4}, {3, 5}, {1, 2}, {3, 4}, {5, 6}};
#pragma GCC unroll 19
        for (int c = 0; c < 19; ++c) compare_exchange(d[kSortPairs[c][0]], d[kSortPairs[c][1]]);
#pragma GCC unroll 16
        for (int s = 0; s < kSlots; ++s) {
            if (kSlots - 1 - s < kOffsetBlock) best[s] = Lanes::Min(best[s], d[kSlots - 1 - s]);
        }
        // Bitonic merger of 16 with the slots at its top: the positions below kPad would hold
        // -inf, so their comparators are no-ops and are left out.
        constexpr int kPad = 16 - kSlots;
#pragma GCC unroll 4
        for (int stage = 8; stage >= 1; stage /= 2) {
#pragma GCC unroll 16
            for (int p = kPad; p < 16; ++p) {
                if ((p & stage) == 0) compare_exchange(best[p - kPad], best[p + stage - kPad]);
            }
        }
    }
    for (int s = 0; s < kSlots; ++s) Lanes::Store(slots + s * kGroupLanes, best[s]);
}

/// Adds to counts[lane] (floats, exact up to 2^24) how many pixels of the window of
/// 2·half_rows + 1 rows × 2·half_columns + 1 columns around the lane's pixel (the run at x, y, z;
/// rows `stride` apart in the padded frame, which holds the whole window) lie at squared
/// distance < `limit` from it, the pixel itself included: the oracle's float distances, NaN (an
/// invalid pixel) never counts. Rows go outward from the centre (0, -1, +1, -2, ...) until every
/// lane's count reaches `enough` (a lane that must not hold the others up starts there).
template <class Lanes>
void CountCloserOfRun(const float* x, const float* y, const float* z, std::ptrdiff_t stride,
                      int half_rows, int half_columns, float limit, float enough, float* counts) {
    using V = typename Lanes::V;
    const V px = Lanes::Load(x), py = Lanes::Load(y), pz = Lanes::Load(z);
    const V below = Lanes::Broadcast(limit), one = Lanes::Broadcast(1.0f);
    const V short_of_enough = Lanes::Broadcast(enough - 1.0f);
    V count = Lanes::Load(counts);
    for (int row = 0; row <= 2 * half_rows; ++row) {
        const std::ptrdiff_t first =
            ((row & 1) ? -(row + 1) / 2 : row / 2) * stride - half_columns;
        for (std::ptrdiff_t offset = first; offset <= first + 2 * half_columns; ++offset) {
            const V squared = SquaredDistances<Lanes>(px, py, pz, x, y, z, offset);
            count = Lanes::Add(count, Lanes::And(Lanes::Less(squared, below), one));
        }
        if (Lanes::AllLess(short_of_enough, count)) break;
    }
    Lanes::Store(counts, count);
}

/// A window count kernel for the kGroupLanes pixels from x, y, z (see CountCloserOfRun).
using CountCloserOfGroupFunction = void (*)(const float* x, const float* y, const float* z,
                                            std::ptrdiff_t stride, int half_rows,
                                            int half_columns, float limit, float enough,
                                            float* counts);

/// A group kernel: the kGroupLanes pixels from x, y, z against `offsets` (see NearestOfRun).
using NearestOfGroupFunction = void (*)(const float* x, const float* y, const float* z,
                                        const std::ptrdiff_t* offsets, std::size_t count,
                                        float* slots);

/// The AVX2 group kernels for 1 .. kMaxSlots slots (window_kernels_avx2.cpp, in x86-64 builds
/// only).
const NearestOfGroupFunction* NearestOfGroupAvx2Kernels();

/// The AVX2 window count kernel (window_kernels_avx2.cpp, in x86-64 builds only).
CountCloserOfGroupFunction CountCloserOfGroupAvx2();

}  // namespace pipewall::detail
