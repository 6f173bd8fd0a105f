// Merged output (file sink, PUB republication), recordings and their replay, the merger's
// clock, and the sender's catch-up policy.
#include <gtest/gtest.h>

#include <zmq.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <limits>
#include <map>
#include <thread>

#include "../scratch_dir.h"
#include "pipewall/error.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/stream/merged_sink.h"
#include "pipewall/stream/recording.h"
#include "pipewall/stream/reduced_frame.h"
#include "pipewall/stream/stream.h"
#include "pipewall/stream/synthetic_frame.h"
#include "stream_test_support.h"

namespace fs = std::filesystem;

namespace pipewall {
namespace {

constexpr std::int64_t kPeriodNs = 33'333'333;  // InstantPeriodNs(30)

using test::SmallFrame;

std::vector<std::uint8_t> Message(std::uint32_t camera, std::uint64_t sequence,
                                  std::int64_t capture_ns, bool reduced = false,
                                  std::uint32_t filter_us = 0) {
    Frame frame = SmallFrame(camera + 1);
    frame.camera_id = camera;
    frame.sequence = sequence;
    frame.capture_ns = capture_ns;
    frame.pose = Eigen::Translation3f(1000.0f * camera, 0, 0) * Eigen::Isometry3f::Identity();
    SenderStamp stamp{sequence, filter_us, false};
    stamp.reduced = reduced;
    return test::WithEncodeTime(EncodeFrame(frame, CodecParams{}, stamp), 0);
}

// The (x, y, z, camera) records after a merged cloud file's header line `end`.
std::vector<std::pair<Eigen::Vector3f, std::uint32_t>> Records(const fs::path& path,
                                                               const std::string& end) {
    std::ifstream in(path, std::ios::binary);
    const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t start = all.find(end) + end.size();
    std::vector<std::pair<Eigen::Vector3f, std::uint32_t>> records((all.size() - start) / 16);
    for (std::size_t i = 0; i < records.size(); ++i) {
        std::memcpy(records[i].first.data(), all.data() + start + 16 * i, 12);
        std::memcpy(&records[i].second, all.data() + start + 16 * i + 12, 4);
    }
    EXPECT_EQ((all.size() - start) % 16, 0u) << path;
    return records;
}

TEST(ReducedFrame, HalvedDepthBackProjectsToTheFullFramesEvenPixels) {
    const Frame full = SmallFrame(3);
    const DepthImage depth = ToDepthImage(full);
    const Frame on_grid = BackProject(depth, full.intrinsics);
    const DepthImage half = HalveDepthImage(depth);
    ASSERT_EQ(half.width, 80);
    ASSERT_EQ(half.height, 60);
    const Frame halved = BackProject(half, HalveIntrinsics(full.intrinsics));
    const Frame halved_points = HalveFrame(on_grid);
    ASSERT_EQ(halved_points.points.size(), halved.points.size());
    std::size_t finite = 0;
    for (int v = 0; v < 60; ++v) {
        for (int u = 0; u < 80; ++u) {
            const Eigen::Vector3f& p = halved.points[std::size_t(v) * 80 + u];
            const Eigen::Vector3f& q = on_grid.points[std::size_t(2 * v) * 160 + 2 * u];
            ASSERT_EQ(p.allFinite(), q.allFinite());
            EXPECT_EQ(halved_points.points[std::size_t(v) * 80 + u].allFinite(), q.allFinite());
            if (!q.allFinite()) continue;
            ++finite;
            EXPECT_LT((p - q).norm(), 1e-3f * q.norm() * 1e-3f) << u << "," << v;
            EXPECT_EQ(halved_points.points[std::size_t(v) * 80 + u], q);
        }
    }
    EXPECT_GT(finite, 4000u);
}

TEST(MergedFileSink, PlyAndPcdHoldEveryPointWithItsCamera) {
    MergerParams params;
    params.cameras = {0, 3};
    Merger merger(params);
    ASSERT_TRUE(merger.Accept(Message(0, 7, 0).data(), Message(0, 7, 0).size(), 0).empty());
    const std::vector<std::uint8_t> second = Message(3, 7, 0);
    std::vector<MergedInstant> released = merger.Accept(second.data(), second.size(), 0);
    ASSERT_EQ(released.size(), 1u);
    const MergedInstant& instant = released[0];
    ASSERT_EQ(instant.camera_points.size(), 2u);
    const fs::path dir = test::ScratchDir("merged_sink");
    fs::remove_all(dir);
    MergedFileSinkParams sink_params;
    sink_params.directory = dir.string();
    sink_params.every = 1;
    for (const std::string format : {"ply", "pcd"}) {
        sink_params.format = format;
        MergedFileSink sink(sink_params);
        sink.Offer(instant);
        const MergedFileSinkReport report = sink.Finish();
        EXPECT_EQ(report.written, 1u);
        const fs::path file = dir / ("merged_7." + format);
        const auto records = Records(file, format == "ply" ? "end_header\n" : "DATA binary\n");
        ASSERT_EQ(records.size(), instant.cloud.size());
        for (std::size_t i = 0; i < records.size(); ++i) {
            ASSERT_EQ(records[i].first, instant.cloud.points[i]);
            // The slices follow cameras_present: camera 0's points, then camera 3's.
            ASSERT_EQ(records[i].second, i < instant.camera_points[0] ? 0u : 3u);
        }
        // Our own reader takes it as an xyz cloud too.
        EXPECT_EQ(ReadPointCloud(file.string()).size(), instant.cloud.size());
    }
    EXPECT_THROW(WriteMergedCloud((dir / "x.xyz").string(), instant), IoError);
    sink_params.every = 0;
    EXPECT_THROW(MergedFileSink{sink_params}, ConfigError);
    fs::remove_all(dir);
}

TEST(MergedFileSink, WritesEveryNthInstant) {
    const fs::path dir = test::ScratchDir("merged_sink");
    fs::remove_all(dir);
    MergedFileSinkParams params;
    params.directory = dir.string();
    params.every = 3;
    params.queue = 16;
    MergedFileSink sink(params);
    for (std::uint64_t s = 0; s < 7; ++s) {
        MergedInstant instant;
        instant.sequence = s;
        instant.cloud.points = {Eigen::Vector3f(float(s), 0, 0)};
        instant.cameras_present = {0};
        instant.camera_points = {1};
        sink.Offer(instant);
    }
    const MergedFileSinkReport report = sink.Finish();
    EXPECT_EQ(report.offered, 7u);
    EXPECT_EQ(report.written, 3u);
    EXPECT_TRUE(fs::exists(dir / "merged_0.ply"));
    EXPECT_TRUE(fs::exists(dir / "merged_3.ply"));
    EXPECT_TRUE(fs::exists(dir / "merged_6.ply"));
    EXPECT_FALSE(fs::exists(dir / "merged_1.ply"));
    fs::remove_all(dir);
}

TEST(MergerClock, TheMergersClockBringsCamerasWithOffsetClocksIntoOneInstant) {
    // Camera 1's clock runs 7 periods ahead: it stamps instant s + 7 for what camera 0 calls s,
    // 233 ms before camera 0 gets there, longer than the timeout.
    for (const MergeClock clock : {MergeClock::kSender, MergeClock::kMerger}) {
        MergerParams params;
        params.cameras = {0, 1};
        params.clock = clock;
        params.timeout_ms = 100.0;
        Merger merger(params);
        const std::int64_t base = 1'700'000'000'000'000'000;
        const std::uint64_t first = std::uint64_t(base / kPeriodNs);
        std::vector<std::uint64_t> complete;
        for (std::uint64_t k = 0; k < 30; ++k) {
            const std::int64_t now = std::int64_t(first + k) * kPeriodNs + 3'000'000;
            for (std::uint32_t camera : {0u, 1u}) {
                const std::uint64_t s = first + k + (camera == 1 ? 7 : 0);
                const std::int64_t capture = std::int64_t(s) * kPeriodNs + 1'000'000;
                const auto m = Message(camera, s, capture);
                std::vector<MergedInstant> released = merger.Accept(m.data(), m.size(), now + camera * 1000);
                for (auto& instant : merger.Poll(now + camera * 1000)) released.push_back(std::move(instant));
                for (const auto& instant : released) {
                    if (instant.complete) complete.push_back(instant.sequence);
                }
            }
        }
        const MergerReport& report = merger.report();
        if (clock == MergeClock::kSender) {
            EXPECT_TRUE(complete.empty());
        } else {
            // Each of camera 0's instants, in order, with camera 1's frame of the same moment.
            ASSERT_EQ(complete.size(), 30u);
            for (std::uint64_t k = 0; k < 30; ++k) EXPECT_EQ(complete[k], first + k);
            // Camera 1's first two frames, held until its clock is known, are filed by it.
            EXPECT_EQ(report.cameras[1].skewed, 0u);
            EXPECT_EQ(report.cameras[1].received, 30u);
            EXPECT_EQ(report.cameras[0].clock_shift_periods, 0);
            EXPECT_EQ(report.cameras[1].clock_shift_periods, 7);
            // The raw skew keeps showing the offset: 7 periods + 1 ms ahead, 1 µs later arrival.
            EXPECT_NEAR(report.cameras[1].skew_ms, 7 * 33.333333 - 3.001, 1e-3);
        }
    }
}

TEST(MergerClock, OneFarFutureFrameDoesNotMoveTheEstimate) {
    MergerParams params;
    params.cameras = {0};
    params.clock = MergeClock::kMerger;
    Merger merger(params);
    const std::uint64_t first = std::uint64_t(1'700'000'000'000'000'000 / kPeriodNs);
    for (std::uint64_t k = 0; k < 10; ++k) {
        const std::int64_t now = std::int64_t(first + k) * kPeriodNs + 2'000'000;
        const std::uint64_t s = k == 5 ? first + k + 100'000 : first + k;
        const auto m = Message(0, s, std::int64_t(s) * kPeriodNs);
        merger.Accept(m.data(), m.size(), now);
    }
    EXPECT_EQ(merger.report().cameras[0].clock_shift_periods, 0);
    // The far-future frame is refused; the two that measured the clock are filed by it.
    EXPECT_EQ(merger.report().cameras[0].skewed, 1u);
    EXPECT_EQ(merger.report().instants_complete, 9u);
}

TEST(MergerClock, ALateSendersCaughtUpFramesDoNotSetItsClock) {
    // Both clocks agree. Camera 1 starts 4 periods late and first sends the 4 periods it missed
    // (reduced, stamped with their own periods, so 1-4 periods old on arrival), then keeps time.
    // Measured, those frames would put its clock 2 periods behind, then 1, then right.
    MergerParams params;
    params.cameras = {0, 1};
    params.clock = MergeClock::kMerger;
    params.timeout_ms = 100.0;
    Merger merger(params);
    const std::uint64_t first = std::uint64_t(1'700'000'000'000'000'000 / kPeriodNs);
    std::uint64_t complete = 0;
    const auto file = [&](std::uint32_t camera, std::uint64_t s, std::int64_t now, bool reduced) {
        const auto m = Message(camera, s, std::int64_t(s) * kPeriodNs, reduced);
        std::vector<MergedInstant> released = merger.Accept(m.data(), m.size(), now);
        for (auto& instant : merger.Poll(now)) released.push_back(std::move(instant));
        for (const auto& instant : released) {
            complete += instant.complete;
            if (instant.complete) {
                EXPECT_EQ(instant.cameras_present, (std::vector<std::uint32_t>{0, 1}));
            }
        }
    };
    for (std::uint64_t k = 0; k < 40; ++k) {
        const std::int64_t now = std::int64_t(first + k) * kPeriodNs + 3'000'000;
        if (k == 4) {
            for (std::uint64_t s = first; s < first + 4; ++s) file(1, s, now, true);
        }
        if (k >= 4) file(1, first + k, now + 1000, false);
        file(0, first + k, now + 2000, false);
    }
    const MergerReport& report = merger.report();
    EXPECT_EQ(report.cameras[1].clock_shift_periods, 0);
    for (const auto& event : report.events) {
        EXPECT_EQ(event.find("clock"), std::string::npos) << event;
    }
    // Camera 1's 4 caught-up frames and its first 2 timely ones, held until its clock is known,
    // are filed by it in time: each camera's first frames start their instant's timeout when
    // they are filed, 2 periods after they came.
    EXPECT_EQ(report.cameras[1].skewed, 0u);
    EXPECT_EQ(report.cameras[1].late, 0u);
    EXPECT_EQ(complete, 40u);
}

TEST(MergerClock, TheSendersProcessingTimeDoesNotCountAsClockOffset) {
    // Camera 1's clock runs 45 ms (1.35 periods) behind: what it stamps instant s' it captures
    // at merger time s' + 1.35 periods, nearest to instant s' + 1. Its frames spend 15 ms in
    // filtering (reported) and 1 ms in transport; counted as offset they would put it at 1.83
    // periods, instant s' + 2.
    MergerParams params;
    params.cameras = {0, 1};
    params.clock = MergeClock::kMerger;
    Merger merger(params);
    const std::uint64_t first = std::uint64_t(1'700'000'000'000'000'000 / kPeriodNs);
    std::vector<std::tuple<std::int64_t, std::uint32_t, std::uint64_t>> arrivals;
    for (std::uint64_t k = 0; k < 30; ++k) {
        const std::int64_t capture = std::int64_t(first + k) * kPeriodNs;  // on its own clock
        arrivals.emplace_back(capture + 16'000'000, 0, first + k);
        arrivals.emplace_back(capture + 45'000'000 + 16'000'000, 1, first + k);
    }
    std::sort(arrivals.begin(), arrivals.end());
    for (const auto& [now, camera, s] : arrivals) {
        const auto m = Message(camera, s, std::int64_t(s) * kPeriodNs, false, 15'000);
        merger.Accept(m.data(), m.size(), now);
        merger.Poll(now);
    }
    EXPECT_EQ(merger.report().cameras[0].clock_shift_periods, 0);
    EXPECT_EQ(merger.report().cameras[1].clock_shift_periods, -1);
}

TEST(Merger, PartialInstantsAtTheRunsRaggedEndsAreToldApartFromLosses) {
    // Camera 1 runs an instant behind camera 0 (2-11 against 1-10), and camera 0 loses instant 5.
    MergerParams params;
    params.cameras = {0, 1};
    params.timeout_ms = 50.0;
    Merger merger(params);
    std::vector<std::uint64_t> partial;
    for (std::uint64_t s = 1; s <= 11; ++s) {
        const std::int64_t now = std::int64_t(s) * 100'000'000;
        // A camera back after a timeout sends first, so that the other's frame waits for it.
        const std::vector<std::uint32_t> order = s <= 5 ? std::vector<std::uint32_t>{1, 0}
                                                        : std::vector<std::uint32_t>{0, 1};
        for (std::uint32_t camera : order) {
            const bool sends = camera == 0 ? s <= 10 && s != 5 : s >= 2;
            if (!sends) continue;
            const bool last = camera == 0 ? s == 10 : s == 11;
            Frame frame = SmallFrame(camera + 1);
            frame.camera_id = camera;
            frame.sequence = s;
            frame.capture_ns = now;
            const auto m = EncodeFrame(frame, CodecParams{}, SenderStamp{s, 0, last});
            for (const auto& instant : merger.Accept(m.data(), m.size(), now)) {
                if (!instant.complete) partial.push_back(instant.sequence);
            }
        }
        for (const auto& instant : merger.Poll(now + 60'000'000)) {
            if (!instant.complete) partial.push_back(instant.sequence);
        }
    }
    EXPECT_EQ(partial, (std::vector<std::uint64_t>{1, 5, 11}));
    EXPECT_EQ(merger.report().instants_partial, 3u);
    // Instant 1 before camera 1's first frame, 11 after camera 0's last; 5 is a loss.
    EXPECT_EQ(merger.report().instants_partial_at_ends, 2u);
}

TEST(Merger, LatenciesBeyondTheirSampleSizeAreSampledUniformlyInBoundedMemory) {
    // Frame k (1-1000) arrives k ms after its capture: the median latency is 500 ms.
    MergerParams params;
    params.latency_samples = 100;
    Merger merger(params);
    const std::int64_t base = std::int64_t(1'700'000'000) * 1'000'000'000;
    for (std::uint64_t k = 1; k <= 1000; ++k) {
        const std::int64_t capture = base + std::int64_t(k) * kPeriodNs;
        const auto m = Message(0, std::uint64_t(capture / kPeriodNs), capture);
        merger.Accept(m.data(), m.size(), capture + std::int64_t(k) * 1'000'000);
    }
    const MergerReport& report = merger.report();
    EXPECT_EQ(report.latency_count, 1000u);
    ASSERT_EQ(report.latency_ms.size(), 100u);
    EXPECT_NEAR(report.latency_max_ms, 1000.0, 5.0);
    EXPECT_NEAR(report.LatencyPercentile(100), 1000.0, 5.0);
    // A uniform sample of 100: its median within 3 standard deviations (1000 * sqrt(0.25 / 100)
    // = 50 ms) of 500; the first or the last 100 kept would give 50 or 950.
    EXPECT_NEAR(report.LatencyPercentile(50), 500.0, 150.0);
    EXPECT_LT(*std::min_element(report.latency_ms.begin(), report.latency_ms.end()), 100.0);
    EXPECT_GT(*std::max_element(report.latency_ms.begin(), report.latency_ms.end()), 900.0);
}

TEST(Merger, KeepsTheFirstThousandEventsAndCountsTheRest) {
    // Camera 1 sends every other instant only: each gap is a "missing" and a "back" event.
    MergerParams params;
    params.cameras = {0, 1};
    params.timeout_ms = 10.0;
    Merger merger(params);
    for (std::uint64_t s = 1; s <= 1200; ++s) {
        const std::int64_t now = std::int64_t(s) * 100'000'000;
        for (std::uint32_t camera : {1u, 0u}) {
            if (camera == 1 && s % 2 == 0) continue;
            const auto m = Message(camera, s, now);
            merger.Accept(m.data(), m.size(), now);
        }
        merger.Poll(now + 50'000'000);
    }
    const MergerReport& report = merger.report();
    EXPECT_EQ(report.instants_partial, 600u);
    ASSERT_EQ(report.events.size(), Merger::kMaxEventsKept);
    EXPECT_EQ(report.events.size() + report.events_not_kept, 2u * 600u - 1u);
    EXPECT_EQ(report.events.front(), "camera 1 missing from instant 2, no longer waited for");
}

TEST(Merger, TimeStampsNoSenderMakesAreRefusedForEitherClock) {
    // Found by fuzzing: capture time INT64_MIN overflowed the latency's int64 difference.
    for (const MergeClock clock : {MergeClock::kSender, MergeClock::kMerger}) {
        MergerParams params;
        params.cameras = {0};
        params.clock = clock;
        Merger merger(params);
        const std::uint64_t first = std::uint64_t(1'700'000'000'000'000'000 / kPeriodNs);
        const std::int64_t latest = std::int64_t(1) << 62;
        const std::vector<std::pair<std::uint64_t, std::int64_t>> absurd = {
            {first, std::numeric_limits<std::int64_t>::min()},
            {first, -1},
            {first, latest},
            {std::uint64_t(latest / kPeriodNs), std::int64_t(first) * kPeriodNs},
            {std::numeric_limits<std::uint64_t>::max(), std::int64_t(first) * kPeriodNs}};
        std::uint64_t released = 0;
        for (std::uint64_t k = 0; k < 8; ++k) {
            const std::int64_t now = std::int64_t(first + k) * kPeriodNs + 2'000'000;
            if (k < absurd.size()) {
                const auto m = Message(0, absurd[k].first, absurd[k].second);
                released += merger.Accept(m.data(), m.size(), now).size();
            }
            const auto m = Message(0, first + k, std::int64_t(first + k) * kPeriodNs);
            released += merger.Accept(m.data(), m.size(), now).size();
        }
        released += merger.Flush(std::int64_t(first + 9) * kPeriodNs).size();
        const MergerReport& report = merger.report();
        EXPECT_EQ(report.cameras[0].skewed, absurd.size());
        EXPECT_EQ(released, 8u);
        // Capture to release: the 2 ms arrival delay plus the assembly, and with the merger's
        // clock up to 2 periods more for the frames held until it was known.
        const double held_ms = clock == MergeClock::kMerger ? 2 * kPeriodNs * 1e-6 : 0.0;
        for (double latency : report.latency_ms) {
            EXPECT_GE(latency, 2.0 - 1e-6);
            EXPECT_LT(latency, 50.0 + held_ms);
        }
    }
}

TEST(Merger, ReducedFramesCompleteTheirInstantAndAreCounted) {
    MergerParams params;
    params.cameras = {0, 1};
    Merger merger(params);
    for (std::uint64_t s = 1; s <= 3; ++s) {
        for (std::uint32_t camera : {0u, 1u}) {
            const auto m = Message(camera, s, 0, camera == 1 && s == 2);
            merger.Accept(m.data(), m.size(), 0);
        }
    }
    const MergerReport& report = merger.report();
    EXPECT_EQ(report.instants_complete, 3u);
    EXPECT_EQ(report.instants_reduced, 1u);
    EXPECT_EQ(report.cameras[0].reduced, 0u);
    EXPECT_EQ(report.cameras[1].reduced, 1u);
}

TEST(StreamSender, CatchUpSendsTheMissedPeriodsAtReducedDensity) {
    // VGA frames with the exact SOR take ~15 ms, 15 periods of 1000 fps: every frame overruns.
    SyntheticFrameParams synthetic;
    const std::vector<Frame> source = {MakeSyntheticFrame(synthetic)};
    zmq::context_t context(1);
    zmq::socket_t pull(context, zmq::socket_type::pull);
    pull.bind("tcp://127.0.0.1:*");
    SenderParams params;
    params.connect = pull.get(zmq::sockopt::last_endpoint);
    params.fps = 1000.0;
    params.frames = 12;
    params.send_queue = 64;
    StatisticalOutlierParams sor;
    sor.mean_k = 10;
    sor.multiplier = 1.0;
    params.filters = {sor};
    params.codec.codec = FrameCodec::kPointsZstd;
    params.behind = BehindPolicy::kCatchUpReduced;
    params.max_catch_up = 2;
    const SenderReport report = RunSender(params, source);
    EXPECT_EQ(report.acquired, 12u);
    EXPECT_EQ(report.sent, 12u);
    EXPECT_GE(report.caught_up, 4u);  // at least every other frame after the first overran
    EXPECT_LE(report.caught_up, 8u);  // 2 of every 3 frames at most: one full frame per overrun
    std::uint64_t reduced = 0;
    std::uint64_t previous = 0;
    for (std::uint64_t i = 0; i < report.sent; ++i) {
        zmq::message_t message;
        ASSERT_TRUE(pull.recv(message));
        const DecodedFrame decoded =
            DecodeFrame(static_cast<const std::uint8_t*>(message.data()), message.size());
        EXPECT_GT(decoded.frame.sequence, previous);  // caught-up instants in order
        previous = decoded.frame.sequence;
        EXPECT_EQ(decoded.stamp.reduced, decoded.frame.width == 320);
        EXPECT_EQ(decoded.frame.width, decoded.stamp.reduced ? 320 : 640);
        if (decoded.stamp.reduced) {
            ++reduced;
            // Stamped with its period's start, when the camera would have taken it.
            EXPECT_EQ(decoded.frame.capture_ns, std::int64_t(decoded.frame.sequence) * 1'000'000);
        }
    }
    EXPECT_EQ(reduced, report.caught_up);
}

// A merger on loopback publishing its instants; collects what it released (with clouds).
struct PublishingMerger {
    std::promise<std::string> bound;
    std::string published;
    std::vector<MergedInstant> released;
    std::future<MergerReport> report;
    MergedPublisherReport publisher_report;

    PublishingMerger(std::vector<std::uint32_t> cameras, double duration_s) {
        MergerRunParams params;
        params.bind = "tcp://127.0.0.1:*";
        params.merge.cameras = std::move(cameras);
        params.merge.timeout_ms = 300;
        params.merge.keep_messages = true;
        params.duration_s = duration_s;
        params.idle_s = 1.0;
        MergedPublisherParams publish;
        publish.bind = "tcp://127.0.0.1:*";
        auto publisher = std::make_shared<MergedPublisher>(publish);
        published = publisher->endpoint();
        params.on_bound = [this](const std::string& endpoint) { bound.set_value(endpoint); };
        report = std::async(std::launch::async, [this, params, publisher] {
            MergerReport merged = RunMerger(params, [&](const MergedInstant& instant) {
                publisher->Publish(instant);
                MergedInstant copy = instant;
                copy.messages.clear();
                released.push_back(std::move(copy));
            });
            publisher_report = publisher->report();
            return merged;
        });
    }
};

// A PULL socket on a free loopback port, and a replay of `folder` aimed at it.
struct ReplayTarget {
    zmq::context_t context{1};
    zmq::socket_t pull{context, zmq::socket_type::pull};
    ReplayParams replay;

    explicit ReplayTarget(const std::string& folder) {
        pull.bind("tcp://127.0.0.1:*");
        replay.folder = folder;
        replay.connect = pull.get(zmq::sockopt::last_endpoint);
    }
};

SenderParams Sender(const std::string& endpoint, std::uint32_t camera, std::uint64_t frames,
                    std::int64_t start_ns) {
    SenderParams params;
    params.connect = endpoint;
    params.camera_id = camera;
    params.frames = frames;
    params.start_ns = start_ns;
    params.pose = Eigen::Translation3f(500.0f * camera, 0, 0) * Eigen::Isometry3f::Identity();
    return params;
}

TEST(StreamOutput, ASubscriberGetsEveryInstantAsMergedAndARecordingReplaysIt) {
    const fs::path dir = test::ScratchDir("stream_record");
    fs::remove_all(dir);
    fs::create_directories(dir);
    PublishingMerger merger({0, 1, 2}, 10.0);
    const std::string endpoint = merger.bound.get_future().get();
    RecorderParams recorder;
    recorder.subscribe.connect = merger.published;
    recorder.out = (dir / "rec").string();
    recorder.idle_s = 1.5;
    auto recording = std::async(std::launch::async, [&] { return RunRecorder(recorder); });
    // The subscription must be in place before the first instant: PUB drops for no one.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const std::int64_t start = NowNs() + 300'000'000;
    const std::vector<Frame> source = {SmallFrame(1), SmallFrame(2)};
    std::vector<std::future<SenderReport>> senders;
    for (std::uint32_t camera = 0; camera < 3; ++camera) {
        senders.push_back(std::async(std::launch::async, [&, camera] {
            return RunSender(Sender(endpoint, camera, 12, start), source);
        }));
    }
    for (auto& sender : senders) EXPECT_EQ(sender.get().sent, 12u);
    const MergerReport merged = merger.report.get();
    EXPECT_EQ(merged.instants_complete, 12u);
    const RecorderReport recorded = recording.get();
    EXPECT_EQ(recorded.instants, merger.released.size());
    EXPECT_EQ(merger.publisher_report.published, merger.released.size());
    EXPECT_EQ(recorded.instants_complete, 12u);
    EXPECT_EQ(recorded.frames, 36u);
    EXPECT_EQ(recorded.gaps, 0u);
    ASSERT_FALSE(fs::exists(recorder.out + ".partial"));

    // The recording, merged again, is the merged stream bit for bit.
    const std::vector<RecordingEntry> entries = ReadRecordingIndex(recorder.out);
    ASSERT_EQ(entries.size(), 36u);
    std::map<std::uint64_t, const MergedInstant*> live;
    for (const auto& instant : merger.released) live[instant.sequence] = &instant;
    for (std::size_t i = 0; i < entries.size(); i += 3) {
        ReceivedInstant received;
        received.sequence = entries[i].instant;
        for (std::size_t j = i; j < i + 3; ++j) {
            ASSERT_EQ(entries[j].instant, received.sequence);
            std::ifstream in(fs::path(recorder.out) / entries[j].file, std::ios::binary);
            received.messages.emplace_back((std::istreambuf_iterator<char>(in)),
                                           std::istreambuf_iterator<char>());
            received.cameras_present.push_back(entries[j].camera);
        }
        // Index order is capture order; the merged cloud goes by camera.
        std::vector<std::size_t> order = {0, 1, 2};
        std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
            return received.cameras_present[a] < received.cameras_present[b];
        });
        ReceivedInstant sorted = received;
        for (std::size_t k = 0; k < 3; ++k) {
            sorted.cameras_present[k] = received.cameras_present[order[k]];
            sorted.messages[k] = received.messages[order[k]];
        }
        const MergedInstant assembled = AssembleReceived(sorted);
        ASSERT_TRUE(live.count(received.sequence));
        EXPECT_EQ(assembled.cloud.points, live[received.sequence]->cloud.points);
        EXPECT_EQ(assembled.camera_points, live[received.sequence]->camera_points);
    }

    // Replayed: same frames, instants moved by one offset, capture differences kept exactly,
    // the last frame of each camera marked, and paced (not faster than recorded).
    ReplayTarget target(recorder.out);
    ReplayParams& replay = target.replay;
    zmq::socket_t& pull = target.pull;
    replay.lead_s = 0.1;
    const auto replay_start = std::chrono::steady_clock::now();
    const ReplayReport replayed = RunReplay(replay);
    const double replay_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - replay_start).count();
    EXPECT_EQ(replayed.sent, 36u);
    EXPECT_GE(replay_s, replayed.span_s);
    EXPECT_GT(replayed.span_s, 11 / 30.0 - 0.01);
    std::map<std::uint32_t, int> last_marks;
    for (std::size_t i = 0; i < entries.size(); ++i) {
        zmq::message_t message;
        ASSERT_TRUE(pull.recv(message));
        const auto* data = static_cast<const std::uint8_t*>(message.data());
        const DecodedFrame decoded = DecodeFrame(data, message.size());
        EXPECT_EQ(decoded.frame.camera_id, entries[i].camera);
        EXPECT_EQ(std::int64_t(decoded.frame.sequence),
                  std::int64_t(entries[i].instant) + replayed.instant_offset);
        EXPECT_EQ(decoded.frame.capture_ns - entries[i].capture_ns,
                  replayed.instant_offset * kPeriodNs);
        last_marks[decoded.frame.camera_id] += decoded.stamp.last;
        if (decoded.stamp.last) {
            EXPECT_GE(i, entries.size() - 3);
        }
    }
    EXPECT_EQ(last_marks, (std::map<std::uint32_t, int>{{0, 1}, {1, 1}, {2, 1}}));
    fs::remove_all(dir);
}

// The three consecutive frames of PCL's grabber sequence, 0.254 s and 0.264 s apart (their
// names' timestamps), as a recording of one camera.
fs::path KinectRecording(const fs::path& dir) {
    fs::create_directories(dir);
    const std::vector<std::pair<std::string, std::int64_t>> frames = {
        {"frame_20121214T142255.814212.pcd", 55'814'212'000},
        {"frame_20121214T142256.068683.pcd", 56'068'683'000},
        {"frame_20121214T142256.332395.pcd", 56'332'395'000}};
    std::ofstream index(dir / "index.csv");
    index << "instant,capture_ns,camera,file\n";
    for (std::size_t i = 0; i < frames.size(); ++i) {
        fs::copy_file(test::KinectDir() + "/" + frames[i].first, dir / frames[i].first,
                      fs::copy_options::overwrite_existing);
        index << i << "," << frames[i].second << ",0," << frames[i].first << "\n";
    }
    return dir;
}

TEST(StreamReplay, ARealKinectSequenceReplaysWithItsOriginalTiming) {
    const fs::path dir = KinectRecording(test::ScratchDir("kinect_recording"));
    ReplayTarget target(dir.string());
    ReplayParams& replay = target.replay;
    zmq::socket_t& pull = target.pull;
    replay.fps = 4.0;
    replay.lead_s = 0.0;
    replay.codec.codec = FrameCodec::kPointsZstd;  // lossless for off-grid PCD points
    const auto start = std::chrono::steady_clock::now();
    const ReplayReport report = RunReplay(replay);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_EQ(report.sent, 3u);
    EXPECT_NEAR(report.span_s, 0.518183, 1e-9);
    EXPECT_GE(seconds, report.span_s);
    std::vector<std::int64_t> captures;
    const std::vector<std::string> names = {"frame_20121214T142255.814212.pcd",
                                            "frame_20121214T142256.068683.pcd",
                                            "frame_20121214T142256.332395.pcd"};
    for (std::size_t i = 0; i < 3; ++i) {
        zmq::message_t message;
        ASSERT_TRUE(pull.recv(message));
        const DecodedFrame decoded =
            DecodeFrame(static_cast<const std::uint8_t*>(message.data()), message.size());
        captures.push_back(decoded.frame.capture_ns);
        EXPECT_EQ(decoded.stamp.last, i == 2);
        const Frame truth = ReadFrame(test::KinectDir() + "/" + names[i]);
        ASSERT_EQ(decoded.frame.points.size(), truth.points.size());
        for (std::size_t p = 0; p < truth.points.size(); ++p) {
            ASSERT_EQ(decoded.frame.points[p].allFinite(), truth.points[p].allFinite());
            if (truth.points[p].allFinite()) {
                ASSERT_EQ(decoded.frame.points[p], truth.points[p]);
            }
        }
    }
    EXPECT_EQ(captures[1] - captures[0], 254'471'000);
    EXPECT_EQ(captures[2] - captures[1], 263'712'000);
    fs::remove_all(dir);
}

// Writes an index.csv of `body` lines into a fresh recording folder with one frame file.
fs::path Recording(const std::string& name, const std::string& header, const std::string& body) {
    const fs::path dir = test::ScratchDir("bad_recording_" + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
    const auto message = Message(0, 1, 0);
    std::ofstream(dir / "a.pwf", std::ios::binary)
        .write(reinterpret_cast<const char*>(message.data()), std::streamsize(message.size()));
    std::ofstream(dir / "index.csv") << header << "\n" << body;
    return dir;
}

void ExpectIndexError(const std::string& name, const std::string& header, const std::string& body,
                      const std::string& expected) {
    const fs::path dir = Recording(name, header, body);
    try {
        ReadRecordingIndex(dir.string());
        ADD_FAILURE() << name << ": no error";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("index.csv"), std::string::npos) << e.what();
    }
    fs::remove_all(dir);
}

TEST(Recording, BadIndexFilesAreRefusedNamingTheLineAndCause) {
    const std::string header = "instant,capture_ns,camera,file";
    ExpectIndexError("header", "time,camera,file", "", ":1: header must be");
    ExpectIndexError("empty", header, "", "no frames");
    ExpectIndexError("fields", header, "1,2,a.pwf\n", ":2: 4 fields expected, got 3");
    ExpectIndexError("number", header, "1,2x,0,a.pwf\n", ":2: capture_ns must be an integer");
    ExpectIndexError("negative", header, "-1,2,0,a.pwf\n", ":2: instant must be an integer");
    ExpectIndexError("missing", header, "1,2,0,b.pwf\n", ":2: no such frame file");
    ExpectIndexError("escape", header, "1,2,0,../a.pwf\n", ":2: file must be a path inside");
    ExpectIndexError("absolute", header, "1,2,0,/etc/passwd\n", ":2: file must be a path inside");
    ExpectIndexError("order", header, "1,5,0,a.pwf\n2,4,0,a.pwf\n", ":3: capture_ns must not");
    ExpectIndexError("twice", header, "1,5,0,a.pwf\n1,6,0,a.pwf\n", ":3: camera 0 twice");
}

TEST(Recording, ATruncatedFrameFailsTheReplayBeforeAnythingIsSent) {
    const fs::path dir = Recording("truncated", "instant,capture_ns,camera,file",
                                   "1,5,0,a.pwf\n2,40000000,0,b.pwf\n");
    const auto message = Message(0, 2, 0);
    std::ofstream(dir / "b.pwf", std::ios::binary)
        .write(reinterpret_cast<const char*>(message.data()), std::streamsize(message.size() - 9));
    ReplayTarget target(dir.string());
    ReplayParams& replay = target.replay;
    zmq::socket_t& pull = target.pull;
    try {
        RunReplay(replay);
        ADD_FAILURE() << "no error";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("b.pwf: truncated"), std::string::npos) << e.what();
    }
    zmq::message_t received;
    EXPECT_FALSE(pull.recv(received, zmq::recv_flags::dontwait));
    // A frame of another camera than its index line says.
    std::ofstream(dir / "index.csv") << "instant,capture_ns,camera,file\n1,5,4,a.pwf\n";
    EXPECT_THROW(RunReplay(replay), IoError);
    fs::remove_all(dir);
}

TEST(Recording, TheRecorderLeavesNoPartialFolder) {
    const fs::path dir = test::ScratchDir("recorder_fail");
    fs::remove_all(dir);
    fs::create_directories(dir / "exists");
    RecorderParams params;
    params.subscribe.connect = "tcp://127.0.0.1:1";  // nobody publishes
    params.out = (dir / "exists").string();
    EXPECT_THROW(RunRecorder(params), ConfigError);
    params.out = (dir / "new").string();
    params.wait_s = 0.2;
    try {
        RunRecorder(params);
        ADD_FAILURE() << "no error";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("nothing from"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir / "new"));
    EXPECT_FALSE(fs::exists(dir / "new.partial"));
    fs::remove_all(dir);
}

TEST(Recording, PerCameraTheRecorderStoresTheSendersFramesAsSentWithoutAMerger) {
    const fs::path dir = test::ScratchDir("recorder_per_camera");
    fs::remove_all(dir);
    fs::create_directories(dir);
    const CurveKeyPair recorder_keys = MakeCurveKeyPair();
    const CurveKeyPair camera_keys = MakeCurveKeyPair();
    const CurveKeyPair stranger_keys = MakeCurveKeyPair();
    RecorderParams params;
    params.out = (dir / "rec").string();
    params.idle_s = 1.0;
    FrameIngestParams& senders = params.senders.emplace();
    senders.bind = "tcp://127.0.0.1:*";
    senders.curve_secret_key = recorder_keys.secret_key;
    senders.curve_allowed_keys = {camera_keys.public_key};
    std::promise<std::string> bound;
    senders.on_bound = [&](const std::string& endpoint) { bound.set_value(endpoint); };
    auto recording = std::async(std::launch::async, [&] { return RunRecorder(params); });
    const std::string endpoint = bound.get_future().get();
    zmq::context_t context(1);
    const auto client = [&](const CurveKeyPair& keys) {
        zmq::socket_t push(context, zmq::socket_type::push);
        push.set(zmq::sockopt::linger, 2000);
        push.set(zmq::sockopt::curve_serverkey, recorder_keys.public_key);
        push.set(zmq::sockopt::curve_secretkey, keys.secret_key);
        push.set(zmq::sockopt::curve_publickey, keys.public_key);
        push.connect(endpoint);
        return push;
    };
    zmq::socket_t cameras = client(camera_keys);
    zmq::socket_t stranger = client(stranger_keys);
    std::map<std::string, std::vector<std::uint8_t>> sent;  // by the file name it gets
    for (std::uint64_t s = 101; s <= 106; ++s) {
        for (std::uint32_t camera : {0u, 1u}) {
            if (camera == 1 && s == 104) continue;  // a gap in camera 1's stream
            const auto message = Message(camera, s, std::int64_t(s) * kPeriodNs + camera * 1000);
            cameras.send(zmq::buffer(message));
            sent[std::to_string(s) + "_" + std::to_string(camera) + ".pwf"] = message;
        }
    }
    // Refused at the handshake: the frame is queued at most, never delivered, and a blocking
    // send could wait for ever.
    (void)stranger.send(zmq::buffer(Message(2, 101, 0)), zmq::send_flags::dontwait);
    cameras.send(zmq::buffer(std::string("not a frame")));
    cameras.send(zmq::buffer(Message(0, 102, 0)));  // camera 0's instant 102 again
    const RecorderReport report = recording.get();
    EXPECT_EQ(report.frames, 11u);
    EXPECT_EQ(report.instants, 6u);
    EXPECT_EQ(report.instants_complete, 5u);
    EXPECT_EQ(report.gaps, 1u);
    EXPECT_EQ(report.malformed, 2u);
    EXPECT_GE(report.rejected_peers, 1u);

    const std::vector<RecordingEntry> entries = ReadRecordingIndex(params.out);
    ASSERT_EQ(entries.size(), 11u);
    for (const auto& entry : entries) {
        ASSERT_TRUE(sent.count(entry.file)) << entry.file;
        std::ifstream in(fs::path(params.out) / entry.file, std::ios::binary);
        const std::vector<std::uint8_t> stored((std::istreambuf_iterator<char>(in)),
                                               std::istreambuf_iterator<char>());
        EXPECT_EQ(stored, sent[entry.file]) << entry.file;
        const FrameMessageId id = PeekFrameMessage(stored.data(), stored.size());
        EXPECT_EQ(entry.instant, id.sequence);
        EXPECT_EQ(entry.camera, id.camera_id);
        EXPECT_EQ(entry.capture_ns, id.capture_ns);
    }
    // It replays like a merger's recording.
    ReplayTarget target(params.out);
    target.replay.lead_s = 0.05;
    EXPECT_EQ(RunReplay(target.replay).sent, 11u);
    for (std::size_t i = 0; i < entries.size(); ++i) {
        zmq::message_t message;
        ASSERT_TRUE(target.pull.recv(message));
        EXPECT_NO_THROW(DecodeFrame(static_cast<const std::uint8_t*>(message.data()), message.size()));
    }
    fs::remove_all(dir);
}

TEST(StreamOutput, InvalidSettingsAreRefused) {
    SenderParams sender;
    sender.max_catch_up = 0;
    EXPECT_THROW(sender.Validate(), ConfigError);
    sender.max_catch_up = 1;
    sender.clock_offset_ms = std::nan("");
    EXPECT_THROW(sender.Validate(), ConfigError);
    MergedPublisherParams publish;
    publish.send_queue = 0;
    EXPECT_THROW(MergedPublisher{publish}, ConfigError);
    MergedSubscriberParams subscribe;
    subscribe.receive_queue = 0;
    EXPECT_THROW(MergedSubscriber{subscribe}, ConfigError);
    ReplayParams replay;
    replay.fps = 0;
    EXPECT_THROW(RunReplay(replay), ConfigError);
    EXPECT_THROW(ParseMergedMessage({{1, 2, 3}}), IoError);
    MergedInstant no_messages;
    no_messages.cameras_present = {0};
    publish.send_queue = 4;
    publish.bind = "tcp://127.0.0.1:*";
    MergedPublisher publisher(publish);
    EXPECT_THROW(publisher.Publish(no_messages), InputError);
}

}  // namespace
}  // namespace pipewall
