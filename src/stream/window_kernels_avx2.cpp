// Compiled with -mavx2 (see CMakeLists.txt) and called only when the CPU has AVX2.
#include <immintrin.h>

#include <utility>

#include "stream/detail/window_kernels.h"

namespace pipewall::detail {

namespace {

struct Avx2Lanes {
    using V = __m256;
    static V Load(const float* p) { return _mm256_loadu_ps(p); }
    static void Store(float* p, V v) { _mm256_storeu_ps(p, v); }
    static V Broadcast(float value) { return _mm256_set1_ps(value); }
    static V Add(V a, V b) { return _mm256_add_ps(a, b); }
    static V Sub(V a, V b) { return _mm256_sub_ps(a, b); }
    static V Mul(V a, V b) { return _mm256_mul_ps(a, b); }
    static V Min(V a, V b) { return _mm256_min_ps(a, b); }
    static V Max(V a, V b) { return _mm256_max_ps(a, b); }
    static V Less(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
    static V And(V a, V b) { return _mm256_and_ps(a, b); }
    static bool AllLess(V a, V b) { return _mm256_movemask_ps(Less(a, b)) == 0xFF; }
};

template <int kSlots>
void NearestOfGroup(const float* x, const float* y, const float* z, const std::ptrdiff_t* offsets,
                    std::size_t count, float* slots) {
    NearestOfRun<Avx2Lanes, kSlots>(x, y, z, offsets, count, slots);
}

// A plain array, not std::array: an inline function of the standard library compiled here
// with AVX2 could be the copy the linker keeps for the SSE2 code too.
template <std::size_t... I>
const NearestOfGroupFunction* Kernels(std::index_sequence<I...>) {
    static constexpr NearestOfGroupFunction kKernels[] = {&NearestOfGroup<int(I) + 1>...};
    return kKernels;
}

}  // namespace

const NearestOfGroupFunction* NearestOfGroupAvx2Kernels() {
    return Kernels(std::make_index_sequence<kMaxSlots>());
}

CountCloserOfGroupFunction CountCloserOfGroupAvx2() { return &CountCloserOfRun<Avx2Lanes>; }

}  // namespace pipewall::detail
