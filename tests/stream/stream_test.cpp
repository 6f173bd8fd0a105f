#include <gtest/gtest.h>

#include <zmq.hpp>

#include <sys/resource.h>
#include <unistd.h>

#include <fstream>
#include <future>
#include <variant>
#include <thread>

#include "pipewall/error.h"
#include "pipewall/stream/depth_camera.h"
#include "pipewall/stream/stream.h"
#include "pipewall/stream/synthetic_frame.h"
#include "stream_test_support.h"

namespace pipewall {
namespace {

constexpr std::int64_t kMs = 1'000'000;

using test::SmallFrame;

std::vector<std::uint8_t> Message(std::uint32_t camera, std::uint64_t sequence,
                                  std::int64_t capture_ns = 0, bool last = false) {
    Frame frame = SmallFrame();
    frame.camera_id = camera;
    frame.sequence = sequence;
    frame.capture_ns = capture_ns;
    frame.pose = Eigen::Translation3f(1000.0f * camera, 0, 0) * Eigen::Isometry3f::Identity();
    return EncodeFrame(frame, CodecParams{}, SenderStamp{sequence, 0, last});
}

TEST(Merger, ReleasesAnInstantOnceEveryCameraArrivedWithPosesApplied) {
    MergerParams params;
    params.cameras = {0, 1, 2};
    Merger merger(params);
    const auto a = Message(0, 10), b = Message(2, 10), c = Message(1, 10);
    EXPECT_TRUE(merger.Accept(a.data(), a.size(), 1 * kMs).empty());
    EXPECT_TRUE(merger.Accept(b.data(), b.size(), 2 * kMs).empty());
    const auto released = merger.Accept(c.data(), c.size(), 3 * kMs);
    ASSERT_EQ(released.size(), 1u);
    const MergedInstant& instant = released[0];
    EXPECT_TRUE(instant.complete);
    EXPECT_EQ(instant.sequence, 10u);
    EXPECT_EQ(instant.cameras_present, (std::vector<std::uint32_t>{0, 1, 2}));
    const Frame frame = SmallFrame();
    const std::size_t valid = frame.CountValid();
    ASSERT_EQ(instant.cloud.size(), 3 * valid);
    // Frames are merged in camera order, each moved by its pose (x + 1000 × camera).
    std::size_t k = 0;
    for (std::uint32_t camera = 0; camera < 3; ++camera) {
        for (const auto& p : frame.points) {
            if (!p.allFinite()) continue;
            ASSERT_EQ(instant.cloud.points[k++], p + Eigen::Vector3f(1000.0f * camera, 0, 0));
        }
    }
    EXPECT_EQ(merger.report().instants_complete, 1u);
}

TEST(Merger, TimeoutReleasesWithTheMissingCamerasNamedThenStopsWaitingUntilItReturns) {
    MergerParams params;
    params.cameras = {0, 1};
    params.timeout_ms = 100;
    Merger merger(params);
    auto m = Message(0, 1);
    EXPECT_TRUE(merger.Accept(m.data(), m.size(), 0).empty());
    EXPECT_EQ(merger.NextDeadline(), 100 * kMs);
    EXPECT_TRUE(merger.Poll(99 * kMs).empty());
    auto released = merger.Poll(100 * kMs);
    ASSERT_EQ(released.size(), 1u);
    EXPECT_FALSE(released[0].complete);
    EXPECT_EQ(released[0].cameras_missing, std::vector<std::uint32_t>{1});
    // Camera 1 is now absent: instant 2 is released at once with it named missing.
    m = Message(0, 2);
    released = merger.Accept(m.data(), m.size(), 133 * kMs);
    ASSERT_EQ(released.size(), 1u);
    EXPECT_EQ(released[0].cameras_missing, std::vector<std::uint32_t>{1});
    // Camera 1 comes back: it is waited for again.
    m = Message(1, 3);
    EXPECT_TRUE(merger.Accept(m.data(), m.size(), 166 * kMs).empty());
    m = Message(0, 3);
    released = merger.Accept(m.data(), m.size(), 167 * kMs);
    ASSERT_EQ(released.size(), 1u);
    EXPECT_TRUE(released[0].complete);
    // A frame of an instant already released is late and dropped.
    m = Message(1, 1);
    EXPECT_TRUE(merger.Accept(m.data(), m.size(), 170 * kMs).empty());
    const MergerReport& report = merger.report();
    EXPECT_EQ(report.instants_complete, 1u);
    EXPECT_EQ(report.instants_partial, 2u);
    EXPECT_EQ(report.cameras[1].late, 1u);
    EXPECT_EQ(report.cameras[1].received, 1u);
    ASSERT_EQ(report.events.size(), 2u);
    EXPECT_NE(report.events[0].find("camera 1 missing"), std::string::npos);
    EXPECT_NE(report.events[1].find("camera 1 back"), std::string::npos);
}

TEST(Merger, ANewerCompleteInstantReleasesOlderOnesAsPartial) {
    MergerParams params;
    params.cameras = {0, 1};
    Merger merger(params);
    auto a = Message(0, 5), b = Message(0, 6), c = Message(1, 6);
    merger.Accept(a.data(), a.size(), 0);
    merger.Accept(b.data(), b.size(), 1);
    const auto released = merger.Accept(c.data(), c.size(), 2);
    ASSERT_EQ(released.size(), 2u);
    EXPECT_EQ(released[0].sequence, 5u);
    EXPECT_FALSE(released[0].complete);
    EXPECT_TRUE(released[1].complete);
}

TEST(Merger, MalformedTruncatedAndForeignMessagesAreCountedAndDropped) {
    MergerParams params;
    params.cameras = {0};
    Merger merger(params);
    const auto good = Message(0, 1);
    std::vector<std::uint8_t> garbage(1000, 0xab);
    EXPECT_TRUE(merger.Accept(garbage.data(), garbage.size(), 0).empty());
    EXPECT_TRUE(merger.Accept(good.data(), good.size() / 2, 0).empty());
    EXPECT_TRUE(merger.Accept(nullptr, 0, 0).empty());
    const auto foreign = Message(9, 1);
    EXPECT_TRUE(merger.Accept(foreign.data(), foreign.size(), 0).empty());
    EXPECT_EQ(merger.Accept(good.data(), good.size(), 0).size(), 1u);
    EXPECT_EQ(merger.report().malformed, 3u);
    EXPECT_EQ(merger.report().unknown_camera, 1u);
}

TEST(Merger, RotatedPosesAndMixedCodecsMergeAsPoseTimesPointAndRecycledCloudsStayExact) {
    MergerParams params;
    params.cameras = {0, 1};
    Merger merger(params);
    Frame frame = SmallFrame(4);
    const Eigen::Isometry3f poses[2] = {
        Eigen::Translation3f(100, -20, 3000) * Eigen::AngleAxisf(2.0f, Eigen::Vector3f::UnitY()),
        Eigen::Translation3f(-50, 0, 10) *
            Eigen::AngleAxisf(0.4f, Eigen::Vector3f(1, 2, 3).normalized())};
    std::vector<Eigen::Vector3f> expected;
    for (std::uint32_t camera = 0; camera < 2; ++camera) {
        for (const auto& p : frame.points) {
            if (p.allFinite()) expected.push_back(poses[camera] * p);
        }
    }
    std::vector<std::vector<Eigen::Vector3f>> clouds;
    for (std::uint64_t sequence = 1; sequence <= 3; ++sequence) {
        std::vector<MergedInstant> released;
        for (std::uint32_t camera = 0; camera < 2; ++camera) {
            frame.camera_id = camera;
            frame.sequence = sequence;
            frame.pose = poses[camera];
            CodecParams codec;  // camera 1 sends float points, camera 0 depth
            if (camera == 1) codec.codec = FrameCodec::kPointsZstd;
            const auto message = EncodeFrame(frame, codec);
            released = merger.Accept(message.data(), message.size(), std::int64_t(sequence) * kMs);
        }
        ASSERT_EQ(released.size(), 1u);
        EXPECT_GE(released[0].release_ns, std::int64_t(sequence) * kMs);
        clouds.push_back(released[0].cloud.points);
        merger.Recycle(std::move(released[0]));
    }
    ASSERT_EQ(clouds[0].size(), expected.size());
    for (std::size_t i = 0; i < expected.size(); ++i) {
        // One pass z·(R·ray) + t rounds differently from R·(z·ray) + t: ulps of 3 m.
        ASSERT_LT((clouds[0][i] - expected[i]).norm(), 2e-3f) << i;
    }
    EXPECT_EQ(clouds[1], clouds[0]);
    EXPECT_EQ(clouds[2], clouds[0]);
}

TEST(Merger, AcceptAllDecodesABatchWithTheResultOfAcceptingInTurn) {
    MergerParams params;
    params.cameras = {0, 1, 2};
    params.timeout_ms = 50;
    std::vector<std::vector<std::uint8_t>> messages;
    for (std::uint64_t sequence : {3, 1, 2, 4}) {
        for (std::uint32_t camera : {2u, 0u, 1u, 7u}) {
            if (sequence == 2 && camera == 1) continue;  // instant 2 stays partial
            messages.push_back(Message(camera, sequence));
        }
    }
    messages.push_back(std::vector<std::uint8_t>(300, 0x42));  // malformed
    messages.push_back(Message(0, 1));                          // late
    Merger one_by_one(params), batched(params);
    std::vector<MergedInstant> expected;
    for (const auto& m : messages) {
        for (auto& instant : one_by_one.Accept(m.data(), m.size(), 5 * kMs)) {
            expected.push_back(std::move(instant));
        }
    }
    std::vector<std::pair<const std::uint8_t*, std::size_t>> views;
    for (const auto& m : messages) views.emplace_back(m.data(), m.size());
    const std::vector<MergedInstant> released = batched.AcceptAll(views, 5 * kMs);
    ASSERT_EQ(released.size(), expected.size());
    for (std::size_t i = 0; i < released.size(); ++i) {
        EXPECT_EQ(released[i].sequence, expected[i].sequence);
        EXPECT_EQ(released[i].cameras_present, expected[i].cameras_present);
        EXPECT_EQ(released[i].cameras_missing, expected[i].cameras_missing);
        EXPECT_EQ(released[i].cloud.points, expected[i].cloud.points);
    }
    const MergerReport &a = one_by_one.report(), &b = batched.report();
    EXPECT_EQ(b.malformed, 1u);
    EXPECT_EQ(b.malformed, a.malformed);
    EXPECT_EQ(b.unknown_camera, a.unknown_camera);
    EXPECT_EQ(b.instants_complete, a.instants_complete);
    EXPECT_EQ(b.instants_partial, a.instants_partial);
    for (std::size_t c = 0; c < 3; ++c) {
        EXPECT_EQ(b.cameras[c].received, a.cameras[c].received);
        EXPECT_EQ(b.cameras[c].late, a.cameras[c].late);
        EXPECT_EQ(b.cameras[c].points, a.cameras[c].points);
    }
}

// The instant of the clock `now_ns` at 30 fps, as a sender stamps it (period llround(1e9 / 30)).
std::uint64_t InstantAt(std::int64_t now_ns) { return std::uint64_t(now_ns / 33'333'333); }

// Issue 13: a frame from the far future was filed like any other; once its instant timed out,
// every genuine frame after it was "late".
TEST(Merger, AFarFutureFrameIsRefusedAsSkewedAndGenuineFramesKeepMerging) {
    MergerParams params;
    params.cameras = {0, 1};
    Merger merger(params);
    const std::int64_t t0 = 1'700'000'000'000'000'000;
    const std::uint64_t now = InstantAt(t0);
    const auto future = Message(0, now + 30 * 3600);  // an hour ahead
    EXPECT_TRUE(merger.Accept(future.data(), future.size(), t0).empty());
    std::size_t complete = 0;
    for (std::uint64_t k = 0; k < 3; ++k) {
        const std::int64_t at = t0 + std::int64_t(k) * 33 * kMs;
        for (std::uint32_t camera : {0u, 1u}) {
            const auto m = Message(camera, now + k);
            for (const auto& instant : merger.Accept(m.data(), m.size(), at)) complete += instant.complete;
        }
    }
    EXPECT_TRUE(merger.Poll(t0 + 400 * kMs).empty());  // nothing pending: no timeout to release
    for (std::uint32_t camera : {0u, 1u}) {
        const auto m = Message(camera, now + 12);
        for (const auto& instant : merger.Accept(m.data(), m.size(), t0 + 400 * kMs)) {
            complete += instant.complete;
        }
    }
    EXPECT_EQ(complete, 4u);
    const MergerReport& report = merger.report();
    EXPECT_EQ(report.cameras[0].skewed, 1u);
    EXPECT_EQ(report.cameras[0].late, 0u);
    EXPECT_EQ(report.cameras[0].received, 4u);
    EXPECT_EQ(report.instants_partial, 0u);
    // Instant now + 12 starts less than one period before t0 + 400 ms.
    EXPECT_GT(report.cameras[1].skew_ms, -34.0);
    EXPECT_LT(report.cameras[1].skew_ms, 0.0);
}

TEST(Merger, PendingFramesStayWithinTheirByteAndInstantBudgets) {
    MergerParams params;
    params.cameras = {0, 1};  // camera 1 never sends: every instant waits
    const double frame_bytes = 2.0 * SmallFrame().points.size();  // a depth-coded frame's codes
    params.max_pending_bytes = 3.5 * frame_bytes;
    params.timeout_ms = 1e6;
    Merger merger(params);
    const std::int64_t t0 = 1'700'000'000'000'000'000;
    std::size_t released = 0;
    for (std::uint64_t k = 0; k < 10; ++k) {
        const auto m = Message(0, InstantAt(t0) + k);
        released += merger.Accept(m.data(), m.size(), t0).size();
    }
    const MergerReport& report = merger.report();
    EXPECT_EQ(released, 7u);
    EXPECT_EQ(report.forced_releases, 7u);
    EXPECT_EQ(report.peak_pending_bytes, 3 * frame_bytes);
    EXPECT_EQ(report.cameras[0].received, 10u);

    params.max_pending_bytes = 1e12;
    params.max_pending_instants = 2;
    Merger few(params);
    released = 0;
    for (std::uint64_t k = 0; k < 10; ++k) {
        const auto m = Message(0, InstantAt(t0) + k);
        released += few.Accept(m.data(), m.size(), t0).size();
    }
    EXPECT_EQ(released, 8u);

    params.max_pending_bytes = frame_bytes / 2;
    params.max_pending_instants = 64;
    Merger small(params);
    const auto m = Message(0, InstantAt(t0));
    EXPECT_TRUE(small.Accept(m.data(), m.size(), t0).empty());
    EXPECT_EQ(small.report().oversized, 1u);
    EXPECT_EQ(small.report().cameras[0].received, 0u);
}

// Issue 13: a std::bad_alloc while decoding one message ended the merger.
TEST(MergerDeathTest, RunningOutOfMemoryForOneMessageDropsOnlyThatMessage) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
    GTEST_SKIP() << "a sanitizer's shadow memory does not fit under an address-space limit";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
    GTEST_SKIP() << "a sanitizer's shadow memory does not fit under an address-space limit";
#endif
#endif
    const auto run = [] {
        // 4096 x 2048 equal points: a message of a few hundred KB that decodes into 200 MB.
        Frame big;
        big.width = 4096;
        big.height = 2048;
        big.organized = true;
        big.points.assign(std::size_t(big.width) * big.height, Eigen::Vector3f(1, 2, 1000));
        big.sequence = InstantAt(NowNs());
        CodecParams points;
        points.codec = FrameCodec::kPointsZstd;
        const std::vector<std::uint8_t> huge = EncodeFrame(big, points);
        big = Frame{};
        const std::vector<std::uint8_t> small = Message(0, InstantAt(NowNs()) + 1);
        MergerParams params;
        Merger merger(params);
        std::ifstream statm("/proc/self/statm");
        std::size_t pages = 0;
        statm >> pages;
        rlimit limit{};
        limit.rlim_cur = limit.rlim_max = pages * std::size_t(::sysconf(_SC_PAGESIZE)) + (50u << 20);
        setrlimit(RLIMIT_AS, &limit);
        merger.Accept(huge.data(), huge.size(), NowNs());
        const std::size_t released = merger.Accept(small.data(), small.size(), NowNs()).size();
        // _exit: the exit handlers of libraries with threads would deadlock in a forked child.
        _exit(merger.report().out_of_memory == 1 && released == 1 ? 0 : 1);
    };
    EXPECT_EXIT(run(), ::testing::ExitedWithCode(0), "");
}

// Runs a merger on an ephemeral loopback port in a thread; returns its endpoint.
struct MergerThread {
    std::promise<std::string> bound;
    std::future<MergerReport> report;
    std::vector<MergedInstant> released;  // without clouds, to stay small

    explicit MergerThread(MergerParams merge, double duration_s) {
        MergerRunParams params;
        params.bind = "tcp://127.0.0.1:*";
        params.merge = std::move(merge);
        params.duration_s = duration_s;
        params.idle_s = 1.0;
        params.on_bound = [this](const std::string& endpoint) { bound.set_value(endpoint); };
        report = std::async(std::launch::async, [this, params] {
            return RunMerger(params, [this](const MergedInstant& instant) {
                MergedInstant copy = instant;
                copy.cloud = {};
                released.push_back(std::move(copy));
            });
        });
    }
};

SenderParams Sender(const std::string& endpoint, std::uint32_t camera, std::uint64_t frames) {
    SenderParams params;
    params.connect = endpoint;
    params.camera_id = camera;
    params.frames = frames;
    params.fps = 30.0;
    params.filters = {PassThroughParams{PassThroughField::kZ, 0.0, 3500.0, false}};
    return params;
}

TEST(StreamLoopback, ThreeCamerasMergeEveryInstantWithoutDrops) {
    MergerParams merge;
    merge.cameras = {0, 1, 2};
    merge.timeout_ms = 300;
    MergerThread merger(merge, 10.0);
    const std::string endpoint = merger.bound.get_future().get();
    const std::vector<Frame> source = {SmallFrame(1), SmallFrame(2)};
    std::vector<std::future<SenderReport>> senders;
    for (std::uint32_t camera = 0; camera < 3; ++camera) {
        senders.push_back(std::async(std::launch::async, [&, camera] {
            return RunSender(Sender(endpoint, camera, 15), source);
        }));
    }
    for (auto& sender : senders) {
        const SenderReport report = sender.get();
        EXPECT_EQ(report.acquired, 15u);
        EXPECT_EQ(report.sent, 15u);
    }
    const MergerReport report = merger.report.get();
    // Senders started a few ms apart may disagree on the very first instant only.
    EXPECT_GE(report.instants_complete, 14u);
    for (const auto& camera : report.cameras) {
        EXPECT_EQ(camera.received, 15u);
        EXPECT_EQ(camera.dropped, 0u);
        EXPECT_GT(camera.bytes, 0u);
    }
    EXPECT_EQ(report.malformed, 0u);
    EXPECT_EQ(report.latency_ms.size(), 45u);
    EXPECT_GT(report.LatencyPercentile(99), 0.0);
}

TEST(StreamLoopback, DeadStalledAndGarbageSendersNeverStopTheMerger) {
    MergerParams merge;
    merge.cameras = {0, 1, 2};
    merge.timeout_ms = 100;
    MergerThread merger(merge, 10.0);
    const std::string endpoint = merger.bound.get_future().get();
    const std::vector<Frame> source = {SmallFrame()};
    // Camera 1 dies after 5 frames; camera 2 stalls 0.5 s after 5 frames then returns.
    SenderParams stalled = Sender(endpoint, 2, 30);
    stalled.stall_after = 5;
    stalled.stall_s = 0.5;
    auto a = std::async(std::launch::async, [&] { return RunSender(Sender(endpoint, 0, 30), source); });
    auto b = std::async(std::launch::async, [&] { return RunSender(Sender(endpoint, 1, 5), source); });
    auto c = std::async(std::launch::async, [&] { return RunSender(stalled, source); });
    {
        zmq::context_t context(1);
        zmq::socket_t garbage(context, zmq::socket_type::push);
        garbage.set(zmq::sockopt::linger, 500);
        garbage.connect(endpoint);
        const std::string junk = "not a frame";
        garbage.send(zmq::buffer(junk), zmq::send_flags::dontwait);
        auto truncated = Message(0, 1);
        truncated.resize(truncated.size() / 3);
        garbage.send(zmq::buffer(truncated), zmq::send_flags::dontwait);
    }
    a.get();
    b.get();
    c.get();
    const MergerReport report = merger.report.get();
    EXPECT_EQ(report.malformed, 2u);
    EXPECT_EQ(report.cameras[0].received, 30u);
    EXPECT_EQ(report.cameras[1].received, 5u);
    EXPECT_GE(report.cameras[2].received, 29u);  // its first frame after the stall may be late
    EXPECT_GT(report.instants_partial, 10u);
    EXPECT_GT(report.instants_complete, 3u);
    bool lost_1 = false, back_2 = false;
    for (const auto& event : report.events) {
        lost_1 |= event.find("camera 1 missing") != std::string::npos;
        back_2 |= event.find("camera 2 back") != std::string::npos;
    }
    EXPECT_TRUE(lost_1);
    EXPECT_TRUE(back_2);
    // Every instant names camera 1 missing once it died.
    bool named = false;
    for (const auto& instant : merger.released) {
        named |= std::find(instant.cameras_missing.begin(), instant.cameras_missing.end(), 1u) !=
                 instant.cameras_missing.end();
    }
    EXPECT_TRUE(named);
}

TEST(StreamLoopback, DepthFastPathSendsWhatFilteringThePointsWouldFromTheStartInstant) {
    zmq::context_t context(1);
    zmq::socket_t pull(context, zmq::socket_type::pull);
    pull.bind("tcp://127.0.0.1:*");
    const std::string endpoint = pull.get(zmq::sockopt::last_endpoint);
    const std::vector<Frame> source = {SmallFrame(5), SmallFrame(6)};
    for (bool negative : {false, true}) {
        SenderParams params = Sender(endpoint, 4, 3);
        params.fps = 20.0;  // long periods: no overrun skips an instant on a loaded machine
        params.filters = {PassThroughParams{PassThroughField::kZ, 1000.0, 2900.0, negative},
                          PassThroughParams{PassThroughField::kZ, 0.0, 2000.0, false}};
        params.start_ns = NowNs() + 200 * kMs;
        const std::uint64_t first_instant = params.start_ns / 50'000'000 + 1;
        const SenderReport report = RunSender(params, source);
        EXPECT_EQ(report.sent, 3u);
        for (std::uint64_t i = 0; i < 3; ++i) {
            zmq::message_t message;
            ASSERT_TRUE(pull.recv(message));
            const DecodedFrame decoded =
                DecodeFrame(static_cast<const std::uint8_t*>(message.data()), message.size());
            Frame expected = source[i % 2];
            for (const auto& filter : params.filters) expected = FilterFrame(expected, filter).frame;
            ASSERT_EQ(decoded.frame.points.size(), expected.points.size());
            for (std::size_t k = 0; k < expected.points.size(); ++k) {
                ASSERT_EQ(decoded.frame.points[k].allFinite(), expected.points[k].allFinite()) << k;
                if (expected.points[k].allFinite()) {
                    ASSERT_EQ(decoded.frame.points[k], expected.points[k]) << k;
                }
            }
            EXPECT_EQ(decoded.frame.camera_id, 4u);
            EXPECT_EQ(decoded.frame.sequence, first_instant + i);
            EXPECT_GE(decoded.frame.capture_ns, params.start_ns);
        }
    }
}

// Issue 13, done-when: a merger flooded with oversized, far-future and crafted messages keeps
// merging the genuine cameras, within its pending-memory budget.
TEST(StreamLoopback, AFloodOfHostileMessagesDoesNotStopGenuineCameras) {
    MergerParams merge;
    merge.cameras = {0, 1};
    merge.timeout_ms = 300;
    merge.max_pending_bytes = 8.0 * 2 * 160 * 120;  // eight depth-coded frames
    MergerRunParams run;
    run.bind = "tcp://127.0.0.1:*";
    run.merge = merge;
    run.duration_s = 10.0;
    run.idle_s = 1.0;
    run.max_message_bytes = 256u << 10;
    std::promise<std::string> bound;
    run.on_bound = [&](const std::string& endpoint) { bound.set_value(endpoint); };
    auto merger = std::async(std::launch::async, [&] { return RunMerger(run, {}); });
    const std::string endpoint = bound.get_future().get();

    std::atomic<bool> flooding{true};
    std::uint64_t sent = 0;
    auto attacker = std::async(std::launch::async, [&] {
        zmq::context_t context(1);
        zmq::socket_t push(context, zmq::socket_type::push);
        push.set(zmq::sockopt::linger, 0);
        push.set(zmq::sockopt::sndhwm, 64);
        push.connect(endpoint);
        const std::string oversized(1u << 20, 'x');
        Frame frame = SmallFrame();
        CodecParams points;
        points.codec = FrameCodec::kPointsZstd;
        for (int i = 0; flooding && i < 4000; ++i) {
            frame.camera_id = i % 2;
            frame.sequence = InstantAt(NowNs()) + 1'000'000 + i;  // far future, decodable
            auto future = EncodeFrame(frame, CodecParams{});
            auto crafted = test::WithEmptyPayload(EncodeFrame(frame, points), 4096, 4096);
            sent += push.send(zmq::buffer(future), zmq::send_flags::dontwait).has_value();
            sent += push.send(zmq::buffer(crafted), zmq::send_flags::dontwait).has_value();
            if (i % 50 == 0) {
                sent += push.send(zmq::buffer(oversized), zmq::send_flags::dontwait).has_value();
            }
            std::this_thread::sleep_for(std::chrono::microseconds(500));
        }
    });
    const std::vector<Frame> source = {SmallFrame(1)};
    auto a = std::async(std::launch::async, [&] { return RunSender(Sender(endpoint, 0, 30), source); });
    auto b = std::async(std::launch::async, [&] { return RunSender(Sender(endpoint, 1, 30), source); });
    a.get();
    b.get();
    flooding = false;
    attacker.get();
    const MergerReport report = merger.get();
    EXPECT_GT(sent, 100u);
    EXPECT_GE(report.instants_complete, 28u);
    for (const auto& camera : report.cameras) {
        EXPECT_GE(camera.received, 29u) << camera.camera_id;
        EXPECT_GT(camera.skewed, 10u) << camera.camera_id;
        EXPECT_LE(camera.late, 1u) << camera.camera_id;
    }
    EXPECT_GT(report.malformed, 10u);
    EXPECT_LE(report.peak_pending_bytes, merge.max_pending_bytes);
}

// CURVE: the merger takes frames only from the senders whose keys it allows; an unencrypted peer
// and one with an unknown key are refused at the handshake and counted.
TEST(StreamLoopback, CurveAdmitsOnlyAllowedSenders) {
    const CurveKeyPair server = MakeCurveKeyPair();
    const CurveKeyPair allowed = MakeCurveKeyPair();
    const CurveKeyPair stranger = MakeCurveKeyPair();
    EXPECT_EQ(CurvePublicKey(allowed.secret_key), allowed.public_key);
    MergerRunParams run;
    run.bind = "tcp://127.0.0.1:*";
    run.merge.cameras = {0};
    run.duration_s = 10.0;
    run.idle_s = 1.0;
    run.curve_secret_key = server.secret_key;
    run.curve_allowed_keys = {allowed.public_key};
    std::promise<std::string> bound;
    run.on_bound = [&](const std::string& endpoint) { bound.set_value(endpoint); };
    auto merger = std::async(std::launch::async, [&] { return RunMerger(run, {}); });
    const std::string endpoint = bound.get_future().get();
    const std::vector<Frame> source = {SmallFrame(1)};
    SenderParams intruder = Sender(endpoint, 0, 10);
    intruder.curve_server_key = server.public_key;
    intruder.curve_secret_key = stranger.secret_key;
    auto plain = std::async(std::launch::async, [&] { return RunSender(Sender(endpoint, 0, 10), source); });
    auto unknown = std::async(std::launch::async, [&] { return RunSender(intruder, source); });
    plain.get();
    unknown.get();
    SenderParams genuine = Sender(endpoint, 0, 10);
    genuine.curve_server_key = server.public_key;
    genuine.curve_secret_key = allowed.secret_key;
    EXPECT_EQ(RunSender(genuine, source).sent, 10u);
    const MergerReport report = merger.get();
    EXPECT_EQ(report.cameras[0].received, 10u);
    EXPECT_EQ(report.instants_complete, 10u);
    EXPECT_GE(report.rejected_peers, 2u);

    SenderParams half = Sender(endpoint, 0, 1);
    half.curve_server_key = server.public_key;
    EXPECT_THROW(half.Validate(), ConfigError);
    half.curve_secret_key = "short";
    EXPECT_THROW(half.Validate(), ConfigError);
}

TEST(StreamLoopback, MergerStopsAfterItsDurationWithoutAnySender) {
    MergerParams merge;
    MergerThread merger(merge, 0.3);
    merger.bound.get_future().get();
    const MergerReport report = merger.report.get();
    EXPECT_EQ(report.instants_complete + report.instants_partial, 0u);
    EXPECT_LT(report.seconds, 2.0);
}

// A live camera whose frames come at `period_offsets` (in periods of 30 fps, from a base instant).
class ScheduledCamera : public DepthCamera {
   public:
    explicit ScheduledCamera(std::vector<double> period_offsets)
        : offsets_(std::move(period_offsets)), base_(double(InstantAt(NowNs()))) {}

    bool Next(DepthImage& depth, std::int64_t& capture_ns) override {
        if (next_ == offsets_.size()) return false;
        depth = ToDepthImage(SmallFrame());
        capture_ns = std::llround((base_ + offsets_[next_++]) * 33'333'333.0);
        return true;
    }
    CameraIntrinsics intrinsics() const override { return SmallFrame().intrinsics; }

   private:
    std::vector<double> offsets_;
    double base_;
    std::size_t next_ = 0;
};

TEST(LiveSender, KeepsOneInstantPerFrameThroughJitterAndCountsSurplusAndMissedFrames) {
    SenderParams params = Sender("tcp://127.0.0.1:9", 0, 100);  // nobody listens: sent or dropped
    const auto run = [&](std::vector<double> offsets) {
        ScheduledCamera camera(std::move(offsets));
        return RunSender(params, camera);
    };
    // Half a period off the periods' starts, jittering by ±0.1 period: nearest-start rounding
    // alone would flip between neighbours.
    std::vector<double> jittered;
    for (int k = 0; k < 20; ++k) jittered.push_back(k + 0.5 + (k % 2 ? 0.1 : -0.1));
    const SenderReport steady = run(jittered);
    EXPECT_EQ(steady.acquired, 20u);
    EXPECT_EQ(steady.surplus, 0u);
    EXPECT_EQ(steady.missed_periods, 0u);
    // At 60 fps every other frame is surplus (the first, then those at the periods' starts,
    // half a period after the one sent); a gap of 3 periods is 2 missed.
    std::vector<double> fast;
    for (int k = 0; k < 20; ++k) fast.push_back(0.5 * k);
    const SenderReport doubled = run(fast);
    EXPECT_EQ(doubled.acquired, 11u);
    EXPECT_EQ(doubled.surplus, 9u);
    const SenderReport gap = run({0.0, 1.0, 4.0, 5.0});
    EXPECT_EQ(gap.acquired, 4u);
    EXPECT_EQ(gap.missed_periods, 2u);
}

TEST(StreamLoopback, InvalidParams) {
    MergerParams merge;
    merge.cameras = {1, 1};
    EXPECT_THROW(merge.Validate(), ConfigError);
    merge.cameras = {};
    EXPECT_THROW(Merger{merge}, ConfigError);
    merge.cameras = {0};
    merge.latency_samples = 0;
    EXPECT_THROW(Merger{merge}, ConfigError);
    SenderParams sender;
    sender.fps = 0;
    EXPECT_THROW(RunSender(sender, {SmallFrame()}), ConfigError);
    EXPECT_THROW(RunSender(SenderParams{}, {}), InputError);
}

}  // namespace
}  // namespace pipewall
