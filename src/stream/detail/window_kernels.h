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
/// with the semantics of minps / maxps (the second operand when either is NaN).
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
            const std::ptrdiff_t offset = offsets[i + j];
            const V dx = Lanes::Sub(px, Lanes::Load(x + offset));
            const V dy = Lanes::Sub(py, Lanes::Load(y + offset));
            const V dz = Lanes::Sub(pz, Lanes::Load(z + offset));
            const V squared =
                Lanes::Add(Lanes::Add(Lanes::Mul(dx, dx), Lanes::Mul(dy, dy)), Lanes::Mul(dz, dz));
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

/// How many of the `length` pixels from x, y, z (one row of the padded frame, which stays
/// readable a run past the end) lie at squared distance < `limit` from p: the oracle's float
/// distances; NaN (an invalid pixel) never counts. Lanes adds kWidth and LessMask (bit i set
/// when a[i] < b[i]).
template <class Lanes>
std::size_t CountCloserInRow(const float* x, const float* y, const float* z, const float* p,
                             int length, float limit) {
    using V = typename Lanes::V;
    const V px = Lanes::Broadcast(p[0]), py = Lanes::Broadcast(p[1]), pz = Lanes::Broadcast(p[2]);
    const V below = Lanes::Broadcast(limit);
    std::size_t count = 0;
    for (int i = 0; i < length; i += Lanes::kWidth) {
        const V dx = Lanes::Sub(px, Lanes::Load(x + i));
        const V dy = Lanes::Sub(py, Lanes::Load(y + i));
        const V dz = Lanes::Sub(pz, Lanes::Load(z + i));
        const V squared =
            Lanes::Add(Lanes::Add(Lanes::Mul(dx, dx), Lanes::Mul(dy, dy)), Lanes::Mul(dz, dz));
        unsigned mask = Lanes::LessMask(squared, below);
        if (length - i < Lanes::kWidth) mask &= (1u << (length - i)) - 1u;
        // Set bits by halves (baseline x86-64 has no POPCNT instruction).
        mask = mask - ((mask >> 1) & 0x55u);
        mask = (mask & 0x33u) + ((mask >> 2) & 0x33u);
        count += (mask + (mask >> 4)) & 0x0Fu;
    }
    return count;
}

/// How many pixels of the 2·half_rows + 1 rows of `length` pixels centred on the row from x, y,
/// z (rows `stride` apart in the padded frame) lie at squared distance < `limit` from p, rows
/// taken outward from the centre (0, -1, +1, -2, ...) until the count reaches `enough`.
template <class Lanes>
std::size_t CountCloserInWindow(const float* x, const float* y, const float* z,
                                std::ptrdiff_t stride, const float* p, int length, int half_rows,
                                float limit, std::size_t enough) {
    std::size_t count = 0;
    for (int row = 0; row <= 2 * half_rows && count < enough; ++row) {
        const std::ptrdiff_t at = ((row & 1) ? -(row + 1) / 2 : row / 2) * stride;
        count += CountCloserInRow<Lanes>(x + at, y + at, z + at, p, length, limit);
    }
    return count;
}

/// A window count kernel (see CountCloserInWindow).
using CountCloserFunction = std::size_t (*)(const float* x, const float* y, const float* z,
                                            std::ptrdiff_t stride, const float* p, int length,
                                            int half_rows, float limit, std::size_t enough);

/// A group kernel: the kGroupLanes pixels from x, y, z against `offsets` (see NearestOfRun).
using NearestOfGroupFunction = void (*)(const float* x, const float* y, const float* z,
                                        const std::ptrdiff_t* offsets, std::size_t count,
                                        float* slots);

/// The AVX2 group kernels for 1 .. kMaxSlots slots (window_kernels_avx2.cpp, in x86-64 builds
/// only).
const NearestOfGroupFunction* NearestOfGroupAvx2Kernels();

/// The AVX2 window count kernel (window_kernels_avx2.cpp, in x86-64 builds only).
CountCloserFunction CountCloserInWindowAvx2();

}  // namespace pipewall::detail
