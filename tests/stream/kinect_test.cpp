// The Kinect v1 source, played from a recording by libfreenect's own fakenect library (ctest puts
// it first on LD_LIBRARY_PATH): the same driver calls as a device, without one. fakenect keeps
// its place in the recording in globals, so each test needs a process of its own (as ctest runs
// them).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <future>

#include "pipewall/stream/depth_camera.h"
#include "pipewall/stream/stream.h"
#include "scratch_dir.h"
#include "stream/kinect_recording.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

class KinectPlayback : public ::testing::Test {
   protected:
    void SetUp() override {
        ASSERT_TRUE(KinectAvailable());
        depths_ = test::KinectRecordingDepths(kFrames);
        test::WriteKinectRecording(dir_ / "recording", depths_, 30.0);
        setenv("FAKENECT_PATH", (dir_ / "recording").c_str(), 1);
    }

    void TearDown() override { fs::remove_all(dir_); }

    static constexpr std::size_t kFrames = 12;
    fs::path dir_ = test::ScratchDir("kinect");
    std::vector<DepthImage> depths_;
};

TEST_F(KinectPlayback, DeliversTheRecordedFramesInMmAtTheirTiming) {
    auto camera = OpenKinect(KinectParams{});
    DepthImage depth;
    std::vector<std::int64_t> captures;
    for (std::size_t k = 0; k < kFrames; ++k) {
        std::int64_t capture_ns = 0;
        ASSERT_TRUE(camera->Next(depth, capture_ns)) << k;
        captures.push_back(capture_ns);
        ASSERT_EQ(depth.width, 640);
        ASSERT_EQ(depth.height, 480);
        std::size_t measured = 0;
        double worst = 0.0;
        for (std::size_t i = 0; i < depth.depth_mm.size(); ++i) {
            const double truth = depths_[k].depth_mm[i];
            ASSERT_EQ(depth.depth_mm[i] == 0, truth == 0) << k << " " << i;
            if (truth == 0) continue;
            ++measured;
            worst = std::max(worst, std::abs(depth.depth_mm[i] - truth) / (test::DisparityStepMm(truth) / 2 + 1));
        }
        EXPECT_GT(measured, 200'000u);
        EXPECT_LE(worst, 1.0) << "frame " << k << ": off by more than half a disparity step";
    }
    // Played at the recording's 30 fps: fakenect sleeps each recorded gap less the time since
    // it last delivered, so never early; but it times each gap from the last, and a machine too
    // busy to wake it on time stretches them (means of 36 and 58 ms measured beside CI builds).
    // Its shortest gap, below 1.5 periods even then, tells 30 fps from 15.
    const double period_ms = 1000.0 / 30.0;
    std::vector<double> gaps_ms;
    for (std::size_t k = 1; k < captures.size(); ++k) {
        gaps_ms.push_back((captures[k] - captures[k - 1]) * 1e-6);
        EXPECT_GT(gaps_ms.back(), period_ms - 2.0) << k;
    }
    EXPECT_LT(*std::min_element(gaps_ms.begin(), gaps_ms.end()), 1.5 * period_ms);
}

TEST_F(KinectPlayback, TheSenderStreamsEveryFrameToTheMerger) {
    MergerRunParams run;
    run.bind = "tcp://127.0.0.1:*";
    run.merge.cameras = {0};
    run.duration_s = 10.0;
    run.idle_s = 1.0;
    std::promise<std::string> bound;
    run.on_bound = [&](const std::string& endpoint) { bound.set_value(endpoint); };
    std::vector<std::size_t> points;
    std::vector<std::uint64_t> instants;
    auto merger = std::async(std::launch::async, [&] {
        return RunMerger(run, [&](const MergedInstant& instant) {
            points.push_back(instant.cloud.points.size());
            instants.push_back(instant.sequence);
        });
    });
    SenderParams send;
    send.connect = bound.get_future().get();
    send.frames = kFrames;
    send.filters = {PassThroughParams{PassThroughField::kZ, 0.0, 3500.0, false}};
    auto camera = OpenKinect(KinectParams{});
    const SenderReport sent = RunSender(send, *camera);
    const MergerReport report = merger.get();
    EXPECT_EQ(sent.acquired, kFrames);
    EXPECT_EQ(sent.sent, kFrames);
    EXPECT_EQ(sent.surplus, 0u);
    EXPECT_EQ(report.instants_complete, kFrames);
    EXPECT_EQ(report.cameras[0].dropped, 0u);
    // One instant per frame, in order; where a busy machine made fakenect a period late, the
    // period without a frame is the sender's missed one.
    ASSERT_EQ(instants.size(), kFrames);
    EXPECT_TRUE(std::is_sorted(instants.begin(), instants.end()));
    EXPECT_EQ(instants.back() - instants.front() + 1 - kFrames, sent.missed_periods);
    // Each merged cloud holds the frame's measured pixels within the pass-through, give or take
    // those within half a disparity step of its 3.5 m bound.
    ASSERT_EQ(points.size(), kFrames);
    for (std::size_t k = 0; k < kFrames; ++k) {
        std::size_t surely_in = 0;
        std::size_t maybe_in = 0;
        for (std::uint16_t d : depths_[k].depth_mm) {
            const double margin = test::DisparityStepMm(d) / 2 + 1;
            surely_in += d != 0 && d + margin <= 3500.0;
            maybe_in += d != 0 && d - margin <= 3500.0;
        }
        EXPECT_GE(points[k], surely_in) << k;
        EXPECT_LE(points[k], maybe_in) << k;
    }
}

}  // namespace
}  // namespace pipewall
