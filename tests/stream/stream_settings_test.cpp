#include "pipewall/stream/stream_settings.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <variant>
#include <vector>

#include "scratch_dir.h"
#include "settings_test_support.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using test::ErrorOf;

class StreamSettings : public ::testing::Test {
   protected:
    void SetUp() override {
        dir_ = test::ScratchDir("pipewall_stream_settings_test");
        fs::remove_all(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }

    fs::path dir_;
};

TEST_F(StreamSettings, SendFilesAndAssignmentsAreOneGrammar) {
    test::ExpectOneGrammar(StreamSendSettings(), LoadStreamSendParams, StreamSendParamsJson,
                           {{"connect", "ipc:///tmp/merger"},
                            {"camera", 3},
                            {"fps", 15.0},
                            {"frames", 10},
                            {"filter", {"passthrough:z:0:3000", "voxelgrid:5"}},
                            {"codec", "depth-quantized-zstd"},
                            {"quant_step", 2.0},
                            {"yaw_deg", 90.0},
                            {"translation", {1.0, 2.0, 3.0}},
                            {"behind", "catch-up"},
                            {"pcl", true},
                            {"synthetic_frames", 2}},
                           dir_);
}

TEST_F(StreamSettings, SendMakesFiltersPoseAndKeys) {
    const CurveKeyPair merger = MakeCurveKeyPair();
    const CurveKeyPair camera = MakeCurveKeyPair();
    const std::string secret = test::WriteFile(dir_ / "camera.secret", camera.secret_key + "\n");
    const StreamSendParams p = LoadStreamSendParams(
        "", {"camera=2", "filter=[\"passthrough:z:0:3000\",\"sor:10:1\"]", "codec=points-zstd",
             "behind=catch-up", "translation=[10,0,0]", "yaw_deg=90",
             "curve_server=" + merger.public_key, "curve_secret_file=" + secret});
    EXPECT_EQ(p.sender.camera_id, 2u);
    ASSERT_EQ(p.sender.filters.size(), 2u);
    EXPECT_TRUE(std::holds_alternative<PassThroughParams>(p.sender.filters[0]));
    EXPECT_EQ(p.sender.codec.codec, FrameCodec::kPointsZstd);
    EXPECT_EQ(p.sender.behind, BehindPolicy::kCatchUpReduced);
    EXPECT_EQ(p.sender.curve_secret_key, camera.secret_key);
    // Yaw about y, then the translation: x goes to -z.
    const Eigen::Vector3f moved = p.sender.pose * Eigen::Vector3f::UnitX();
    EXPECT_TRUE(moved.isApprox(Eigen::Vector3f(10.0f, 0.0f, -1.0f), 1e-6f)) << moved.transpose();
    EXPECT_FALSE(p.pcl);
}

TEST_F(StreamSettings, SendErrorsNameTheKey) {
    const auto error = [](const std::string& assignment) {
        return ErrorOf([&] { LoadStreamSendParams("", {assignment}); });
    };
    EXPECT_EQ(error("fsp=30"), "stream.send: unknown key \"fsp\"");
    EXPECT_EQ(error("codec=png"),
              "stream.send.codec: must be one of points-zstd, depth-zstd, depth-quantized-zstd, "
              "got \"png\"");
    EXPECT_EQ(error("behind=late"),
              "stream.send.behind: must be one of skip, catch-up, got \"late\"");
    EXPECT_EQ(error("translation=[1,2]"), "stream.send.translation: must be [x, y, z], got [1,2]");
    EXPECT_EQ(error("camera=-1"),
              "stream.send.camera: must be an integer in [0, 4294967295], got -1");
    EXPECT_EQ(error("filter=voxelgrid:5"),
              "stream.send.filter: must be a list of strings, got \"voxelgrid:5\"");
    EXPECT_EQ(error("filter=[\"median:3\"]").rfind("stream.filter: ", 0), 0u);
    EXPECT_EQ(error("fps=0"), "stream.send: fps must be > 0, got 0");
    const std::string missing = (dir_ / "missing.secret").string();
    EXPECT_EQ(error("curve_secret_file=" + missing), missing + ": cannot open key file");
    const std::string file = test::WriteFile(dir_ / "send.json", R"({"frames": 0})");
    EXPECT_EQ(ErrorOf([&] { LoadStreamSendParams(file, {}); }),
              file + ": stream.send: frames must be > 0, got 0");
}

TEST_F(StreamSettings, MergeFilesAndAssignmentsAreOneGrammar) {
    test::ExpectOneGrammar(StreamMergeSettings(), LoadStreamMergeParams, StreamMergeParamsJson,
                           {{"bind", "ipc:///tmp/in"},
                            {"cameras", 3},
                            {"timeout_ms", 100.0},
                            {"max_pending_mb", 64.0},
                            {"clock", "merger"},
                            {"write_every", 5},
                            {"write_format", "pcd"},
                            {"publish", "ipc:///tmp/pub"},
                            {"publish_queue", 4}},
                           dir_);
}

TEST_F(StreamSettings, MergeMakesCamerasLimitsAndKeys) {
    const StreamMergeParams defaults = LoadStreamMergeParams("", {});
    EXPECT_TRUE(defaults.publish.bind.empty());
    EXPECT_EQ(defaults.run.merge.cameras, (std::vector<std::uint32_t>{0}));
    EXPECT_EQ(defaults.run.max_message_bytes, std::size_t(16) << 20);

    const CurveKeyPair merger = MakeCurveKeyPair();
    const std::string secret = test::WriteFile(dir_ / "merger.secret", merger.secret_key + "\n");
    const std::string allowed = test::WriteFile(dir_ / "allowed", "key1\nkey2\n");
    const StreamMergeParams p = LoadStreamMergeParams(
        "", {"cameras=3", "max_pending_mb=2", "clock=merger", "publish=ipc:///tmp/pub",
             "curve_secret_file=" + secret, "curve_allow=" + allowed});
    EXPECT_EQ(p.run.merge.cameras, (std::vector<std::uint32_t>{0, 1, 2}));
    EXPECT_EQ(p.run.merge.max_pending_bytes, 2.0 * (1 << 20));
    EXPECT_EQ(p.run.merge.clock, MergeClock::kMerger);
    EXPECT_EQ(p.run.curve_secret_key, merger.secret_key);
    EXPECT_EQ(p.publish.curve_secret_key, merger.secret_key);
    EXPECT_EQ(p.run.curve_allowed_keys, (std::vector<std::string>{"key1", "key2"}));

    EXPECT_EQ(ErrorOf([] { LoadStreamMergeParams("", {"clock=host"}); }),
              "stream.merge.clock: must be one of sender, merger, got \"host\"");
    EXPECT_EQ(ErrorOf([] { LoadStreamMergeParams("", {"cameras=0"}); }),
              "stream.merge: cameras must not be empty, got none");
    EXPECT_EQ(ErrorOf([] { LoadStreamMergeParams("", {"write_every=true"}); }),
              "stream.merge.write_every: must be an integer, got true");
}

TEST_F(StreamSettings, RecordFilesAndAssignmentsAreOneGrammar) {
    test::ExpectOneGrammar(
        StreamRecordSettings(), LoadStreamRecordParams, StreamRecordParamsJson,
        {{"connect", "ipc:///tmp/pub"}, {"instants", 10}, {"idle_s", 1.5}, {"wait_s", 20.0}}, dir_);
}

TEST_F(StreamSettings, RecordBindsForTheSendersOrSubscribes) {
    const CurveKeyPair recorder = MakeCurveKeyPair();
    const std::string secret = test::WriteFile(dir_ / "recorder.secret", recorder.secret_key);
    const std::string allowed = test::WriteFile(dir_ / "allowed", "key1\n");
    const StreamRecordParams subscriber =
        LoadStreamRecordParams("", {"curve_secret_file=" + secret});
    EXPECT_FALSE(subscriber.recorder.senders.has_value());
    EXPECT_EQ(subscriber.recorder.subscribe.curve_secret_key, recorder.secret_key);
    const StreamRecordParams bound = LoadStreamRecordParams(
        "", {"bind=ipc:///tmp/in", "curve_secret_file=" + secret, "curve_allow=" + allowed});
    ASSERT_TRUE(bound.recorder.senders.has_value());
    EXPECT_EQ(bound.recorder.senders->bind, "ipc:///tmp/in");
    EXPECT_EQ(bound.recorder.senders->curve_secret_key, recorder.secret_key);
    EXPECT_EQ(bound.recorder.senders->curve_allowed_keys, (std::vector<std::string>{"key1"}));
    EXPECT_TRUE(bound.recorder.subscribe.curve_secret_key.empty());

    EXPECT_EQ(ErrorOf([&] { LoadStreamRecordParams("", {"curve_allow=" + allowed}); }),
              "stream.record: curve_allow is for senders, it needs bind, got none");
    EXPECT_EQ(ErrorOf([] {
                  LoadStreamRecordParams("", {"bind=ipc:///x", "curve_server=k"});
              }),
              "stream.record: curve_server is a subscriber's, not with bind, got bind ipc:///x");
    EXPECT_EQ(ErrorOf([] {
                  LoadStreamRecordParams("", {"instants=-2"});
              }).rfind("stream.record.instants: must be an integer in [0, ", 0),
              0u);
}

TEST_F(StreamSettings, ReplayFilesAndAssignmentsAreOneGrammar) {
    test::ExpectOneGrammar(
        StreamReplaySettings(), LoadStreamReplayParams, StreamReplayParamsJson,
        {{"connect", "ipc:///tmp/in"}, {"fps", 10.0}, {"lead_s", 0.1}, {"codec", "points-zstd"}},
        dir_);
    EXPECT_EQ(LoadStreamReplayParams("", {"codec=points-zstd"}).replay.codec.codec,
              FrameCodec::kPointsZstd);
    EXPECT_EQ(ErrorOf([] { LoadStreamReplayParams("", {"lead=1"}); }),
              "stream.replay: unknown key \"lead\"");
}

}  // namespace
}  // namespace pipewall
