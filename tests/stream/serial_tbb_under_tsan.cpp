// ThreadSanitizer cannot see the synchronisation inside Debian's TBB (libtbb.so is not built with
// it), so every hand-over between a TBB worker and the thread that started a loop reads as a race:
// measured on 2026-12-17, 41 of the 85 stream tests failed on such reports (TBB's partitioner, and
// stack or heap memory passed through it), none in pipewall's own threads. Under TSan the stream
// tests therefore run TBB's loops on the thread that starts them; the threads pipewall starts
// itself (senders, merger, recorder, replay, ZeroMQ's) are what TSan checks here.
#if defined(__has_feature)
#if __has_feature(thread_sanitizer)
#include <tbb/global_control.h>

namespace {
const tbb::global_control kLoopsOnTheCallingThread(tbb::global_control::max_allowed_parallelism, 1);
}  // namespace
#endif
#endif
