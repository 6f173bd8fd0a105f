// libFuzzer target: the merger's message handling (Merger::Accept, then Poll and Flush) on a
// sequence of arbitrary messages, each prefixed by its 16-bit length, arriving 10 ms apart from a
// fixed clock, with each of the two clocks. Nothing a sender says may crash it or throw out of it.
#include <algorithm>
#include <cstdint>
#include <cstring>

#include "pipewall/stream/stream.h"

namespace {

void Feed(const std::uint8_t* data, std::size_t size, pipewall::MergeClock clock) {
    pipewall::MergerParams params;
    params.cameras = {0, 1, 2};
    params.max_pending_instants = 4;
    params.max_pending_bytes = 64 << 20;
    params.clock = clock;
    pipewall::Merger merger(params);
    // 2023-11-14, where instants of real senders lie; the messages' own sequences decide the rest.
    std::int64_t now_ns = 1'700'000'000'000'000'000;
    std::size_t at = 0;
    while (at + 2 <= size) {
        std::uint16_t length = 0;
        std::memcpy(&length, data + at, 2);
        at += 2;
        const std::size_t take = std::min<std::size_t>(length, size - at);
        for (auto& instant : merger.Accept(data + at, take, now_ns)) merger.Recycle(std::move(instant));
        at += take;
        now_ns += 10'000'000;
        merger.Poll(now_ns);
    }
    merger.Flush(now_ns);
}

}  // namespace

// Both clocks: the merger's own estimates each camera's offset from the messages' stamps.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    Feed(data, size, pipewall::MergeClock::kSender);
    Feed(data, size, pipewall::MergeClock::kMerger);
    return 0;
}
