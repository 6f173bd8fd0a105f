#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <utility>
#include <vector>

namespace pipewall::detail {

/// std::allocator whose value-less construct leaves a trivial element uninitialised, so that a
/// vector sized up front is first written, and its pages first touched, by the parallel loop
/// that fills it rather than zeroed by one thread (a fresh page cost ~6 us on the 2-core
/// machine of issue 12: 32 MB zeroed took 50 ms).
template <class T>
struct UninitializedAllocator : std::allocator<T> {
    template <class U>
    struct rebind {
        using other = UninitializedAllocator<U>;
    };
    UninitializedAllocator() = default;
    template <class U>
    UninitializedAllocator(const UninitializedAllocator<U>&) noexcept {}
    template <class U>
    void construct(U* p) noexcept {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};

/// The number of bits `value` needs (0 for 0).
inline int BitWidth(std::uint64_t value) {
    int bits = 0;
    while (bits < 64 && (value >> bits) != 0) ++bits;
    return bits;
}

/// A vector whose elements UninitializedAllocator leaves unwritten.
template <class T>
using UninitializedVector = std::vector<T, UninitializedAllocator<T>>;

/// Sorts `items` stably by `key_of(item)` (a std::uint64_t <= `max_key`): items listed in
/// ascending index order come out ordered by (key, index), as std::sort of (key, index) pairs
/// orders them. A least-significant-digit radix sort (11-bit digits, only as many as max_key
/// needs, a pass skipped when every item has the same digit), each pass counted and scattered
/// over fixed chunks in parallel; tbb::parallel_sort partitions the whole array on one thread
/// first. The result does not depend on the thread count (a stable sort has one result).
template <class Item, class KeyOf>
void RadixSortByKey(UninitializedVector<Item>& items, std::uint64_t max_key, KeyOf key_of) {
    constexpr int kDigitBits = 11;
    constexpr std::size_t kBuckets = std::size_t{1} << kDigitBits;
    constexpr std::size_t kChunk = std::size_t{1} << 16;
    const std::size_t n = items.size();
    const int key_bits = BitWidth(max_key);
    if (n < 2 || key_bits == 0) return;
    const std::size_t chunks = (n + kChunk - 1) / kChunk;
    // offsets[c * kBuckets + d]: chunk c's count of digit d, then where its first one goes.
    std::vector<std::size_t> offsets(chunks * kBuckets);
    UninitializedVector<Item> sorted(n);
    const auto each_chunk = [&](auto&& body) {
        tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) {
            body(c, c * kChunk, std::min(n, (c + 1) * kChunk));
        });
    };
    for (int shift = 0; shift < key_bits; shift += kDigitBits) {
        const auto digit = [&](const Item& item) {
            return static_cast<std::size_t>(key_of(item) >> shift) & (kBuckets - 1);
        };
        each_chunk([&](std::size_t c, std::size_t begin, std::size_t end) {
            std::size_t* count = &offsets[c * kBuckets];
            std::fill(count, count + kBuckets, std::size_t{0});
            for (std::size_t i = begin; i < end; ++i) ++count[digit(items[i])];
        });
        std::size_t next = 0;
        bool one_digit = false;  // the pass would move nothing
        for (std::size_t d = 0; d < kBuckets; ++d) {
            const std::size_t first = next;
            for (std::size_t c = 0; c < chunks; ++c) {
                const std::size_t count = offsets[c * kBuckets + d];
                offsets[c * kBuckets + d] = next;
                next += count;
            }
            one_digit = one_digit || next - first == n;
        }
        if (one_digit) continue;
        each_chunk([&](std::size_t c, std::size_t begin, std::size_t end) {
            std::size_t* at = &offsets[c * kBuckets];
            for (std::size_t i = begin; i < end; ++i) sorted[at[digit(items[i])]++] = items[i];
        });
        items.swap(sorted);
    }
}

}  // namespace pipewall::detail
