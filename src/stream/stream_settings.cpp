#include "pipewall/stream/stream_settings.h"

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>

#include "json/settings.h"
#include "pipewall/error.h"

namespace pipewall {
namespace detail {
namespace {

const EnumNames<FrameCodec> kCodecs = {
    {FrameCodecName(FrameCodec::kPointsZstd), FrameCodec::kPointsZstd},
    {FrameCodecName(FrameCodec::kDepthZstd), FrameCodec::kDepthZstd},
    {FrameCodecName(FrameCodec::kDepthQuantizedZstd), FrameCodec::kDepthQuantizedZstd}};
const EnumNames<BehindPolicy> kBehindPolicies = {{"skip", BehindPolicy::kSkip},
                                                 {"catch-up", BehindPolicy::kCatchUpReduced}};
const EnumNames<MergeClock> kMergeClocks = {
    {MergeClockName(MergeClock::kSender), MergeClock::kSender},
    {MergeClockName(MergeClock::kMerger), MergeClock::kMerger}};

// The whitespace-separated words of a key file (a key, or a list of them one a line).
std::vector<std::string> ReadKeyFile(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw IoError(path + ": cannot open key file");
    std::vector<std::string> keys;
    for (std::string key; in >> key;) keys.push_back(key);
    if (keys.empty()) throw ConfigError(path + ": holds no key, got an empty file");
    return keys;
}

// The secret key in `path`; none for no file.
std::string ReadSecretKey(const std::string& path) {
    return path.empty() ? std::string() : ReadKeyFile(path).front();
}

}  // namespace

// Outside the unnamed namespace: the settings visitors find Visit through their own namespace.
template <typename V>
void Visit(V& v, StreamSendParams& p) {
    SenderParams& s = p.sender;
    v.Field("connect", s.connect, "Merger address");
    v.Field("camera", s.camera_id, "Camera id");
    v.Field("fps", s.fps, "Acquisition rate");
    v.Field("frames", s.frames, "Frames to send");
    v.Field("start_ns", s.start_ns,
            "First capture no earlier than this system-clock time, ns since the epoch (0 = now; "
            "give every camera of a run the same)");
    v.Field("filter", p.filter,
            "Filter spec, repeatable: passthrough:z:<min>:<max>, voxelgrid:<leaf>, sor:<K>:<m>, "
            "sorwindow:<K>:<m>[:<w>] (window-only approximation), ror:<r>:<K> (mm)");
    v.Field("pcl", p.pcl, "Use PCL's filter implementations");
    v.Enum("codec", s.codec.codec, kCodecs, "points-zstd, depth-zstd, depth-quantized-zstd");
    v.Field("quant_step", s.codec.quant_step, "Lossy depth step, mm");
    v.Field("zstd_level", s.codec.zstd_level, "zstd level");
    v.Field("synthetic_frames", p.synthetic_frames,
            "Synthetic frames to replay (without --frame or --kinect)");
    v.Field("yaw_deg", p.yaw_deg, "Camera pose: yaw about the vertical axis");
    v.Field("translation", p.translation, "Camera pose: translation x y z, mm");
    v.Field("send_queue", s.send_queue, "Send queue, frames");
    v.Enum("behind", s.behind, kBehindPolicies,
           "When processing overran: skip the missed periods, or catch-up: send the latest of "
           "them at once at half resolution each way");
    v.Field("max_catch_up", s.max_catch_up, "catch-up: missed periods sent per overrun at most");
    v.Field("clock_offset_ms", s.clock_offset_ms,
            "Fault injection: this sender's clock runs this far ahead (another host's)");
    v.Field("stall_after", s.stall_after, "Fault injection: stall after N frames (0 = never)");
    v.Field("stall_s", s.stall_s, "Fault injection: stall length, s");
    v.Field("curve_server", s.curve_server_key,
            "CURVE encryption: the merger's public key (Z85; `stream keygen`)");
    v.Field("curve_secret_file", p.curve_secret_file,
            "CURVE: file holding this sender's secret key");
}

template <typename V>
void Visit(V& v, StreamMergeParams& p) {
    MergerRunParams& run = p.run;
    v.Field("bind", run.bind, "Address to bind");
    v.Field("cameras", p.cameras, "Cameras 0..N-1");
    v.Field("timeout_ms", run.merge.timeout_ms, "Merge timeout");
    v.Field("duration_s", run.duration_s, "Stop after (0 = when senders finish)");
    v.Field("idle_s", run.idle_s, "Stop after this long without messages");
    v.Field("fps", run.merge.fps, "The senders' rate (instant = period)");
    v.Field("max_skew_ms", run.merge.max_skew_ms,
            "Refuse frames whose instant is further ahead of this clock");
    v.Field("max_message_mb", p.max_message_mb,
            "Drop the connection of a peer sending a larger message");
    v.Field("max_pending_mb", p.max_pending_mb,
            "Decoded frames waiting for their instant, at most");
    v.Field("curve_secret_file", p.curve_secret_file,
            "CURVE encryption: file holding the merger's secret key");
    v.Field("curve_allow", p.curve_allow,
            "CURVE: file of the senders' public keys allowed, one a line");
    v.Enum("clock", run.merge.clock, kMergeClocks,
           "Whose clock decides a frame's instant: sender, or merger (per-camera offsets "
           "estimated and removed)");
    v.Field("write_every", p.write.every, "Write every N-th merged instant (with --write-dir)");
    v.Field("write_format", p.write.format, "ply or pcd");
    v.Field("publish", p.publish.bind,
            "Republish merged instants on a ZeroMQ PUB socket bound here (`stream record`; with "
            "CURVE, encrypted with the merger's key); empty = none");
    v.Field("publish_queue", p.publish.send_queue,
            "Instants queued per subscriber before it misses some");
}

template <typename V>
void Visit(V& v, StreamRecordParams& p) {
    RecorderParams& r = p.recorder;
    v.Field("connect", r.subscribe.connect, "The merger's --publish address");
    v.Field("bind", p.bind,
            "Per camera, no merger: bind this address, where the senders --connect");
    v.Field("instants", r.instants, "Stop after N instants (0 = no limit)");
    v.Field("duration_s", r.duration_s, "Stop after (0 = no limit)");
    v.Field("idle_s", r.idle_s, "Stop after this long without an instant");
    v.Field("wait_s", r.wait_s, "Fail if no instant comes within this");
    v.Field("curve_server", r.subscribe.curve_server_key, "CURVE: the merger's public key");
    v.Field("curve_secret_file", p.curve_secret_file,
            "CURVE: file holding this subscriber's secret key (with --bind: this recorder's, as "
            "the merger's --curve-secret-file)");
    v.Field("curve_allow", p.curve_allow,
            "With --bind and CURVE: file of the senders' public keys allowed");
}

template <typename V>
void Visit(V& v, StreamReplayParams& p) {
    ReplayParams& r = p.replay;
    v.Field("connect", r.connect, "Merger address");
    v.Field("fps", r.fps, "The recording's instant rate (the merger's --fps)");
    v.Field("lead_s", r.lead_s, "Start this long after loading");
    v.Enum("codec", r.codec.codec, kCodecs,
           "For .pcd/depth frames: points-zstd, depth-zstd, depth-quantized-zstd");
    v.Field("curve_server", r.curve_server_key, "CURVE: the merger's public key");
    v.Field("curve_secret_file", p.curve_secret_file,
            "CURVE: file holding this sender's secret key");
}

}  // namespace detail

std::vector<SettingInfo> StreamSendSettings() {
    return detail::DescribeSettings(StreamSendParams{});
}

StreamSendParams LoadStreamSendParams(const std::string& path,
                                      const std::vector<std::string>& assignments) {
    StreamSendParams params =
        detail::ReadSettings<StreamSendParams>("stream.send", path, assignments);
    SenderParams& sender = params.sender;
    sender.curve_secret_key = detail::ReadSecretKey(params.curve_secret_file);
    sender.pose = Eigen::Translation3f(params.translation.cast<float>()) *
                  Eigen::AngleAxisf(static_cast<float>(params.yaw_deg * M_PI / 180.0),
                                    Eigen::Vector3f::UnitY());
    detail::ValidateSettings(path, [&] {
        for (const std::string& spec : params.filter)
            sender.filters.push_back(ParseFrameFilter(spec));
        sender.Validate();
    });
    return params;
}

std::string StreamSendParamsJson(const StreamSendParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

// A merger republishes only when asked to, although MergedPublisherParams has an address ready.
StreamMergeParams::StreamMergeParams() { publish.bind.clear(); }

std::vector<SettingInfo> StreamMergeSettings() {
    return detail::DescribeSettings(StreamMergeParams{});
}

StreamMergeParams LoadStreamMergeParams(const std::string& path,
                                        const std::vector<std::string>& assignments) {
    StreamMergeParams params =
        detail::ReadSettings<StreamMergeParams>("stream.merge", path, assignments);
    MergerRunParams& run = params.run;
    run.max_message_bytes = static_cast<std::size_t>(params.max_message_mb * (1 << 20));
    run.merge.max_pending_bytes = params.max_pending_mb * (1 << 20);
    run.curve_secret_key = detail::ReadSecretKey(params.curve_secret_file);
    if (!params.curve_allow.empty())
        run.curve_allowed_keys = detail::ReadKeyFile(params.curve_allow);
    params.publish.curve_secret_key = run.curve_secret_key;
    run.merge.cameras.clear();
    for (int i = 0; i < params.cameras; ++i) run.merge.cameras.push_back(i);
    detail::ValidateSettings(path, [&] { run.merge.Validate(); });
    return params;
}

std::string StreamMergeParamsJson(const StreamMergeParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

std::vector<SettingInfo> StreamRecordSettings() {
    return detail::DescribeSettings(StreamRecordParams{});
}

StreamRecordParams LoadStreamRecordParams(const std::string& path,
                                          const std::vector<std::string>& assignments) {
    StreamRecordParams params =
        detail::ReadSettings<StreamRecordParams>("stream.record", path, assignments);
    RecorderParams& recorder = params.recorder;
    // The command line refuses these pairs of flags itself; a settings file or --set can still
    // give them.
    detail::ValidateSettings(path, [&] {
        if (params.bind.empty() && !params.curve_allow.empty()) {
            throw ConfigError("stream.record: curve_allow is for senders, it needs bind, got none");
        }
        if (!params.bind.empty() && !recorder.subscribe.curve_server_key.empty()) {
            throw ConfigError(
                "stream.record: curve_server is a subscriber's, not with bind, got bind " +
                params.bind);
        }
    });
    const std::string secret_key = detail::ReadSecretKey(params.curve_secret_file);
    if (params.bind.empty()) {
        recorder.subscribe.curve_secret_key = secret_key;
        return params;
    }
    FrameIngestParams& senders = recorder.senders.emplace();
    senders.bind = params.bind;
    senders.curve_secret_key = secret_key;
    if (!params.curve_allow.empty())
        senders.curve_allowed_keys = detail::ReadKeyFile(params.curve_allow);
    return params;
}

std::string StreamRecordParamsJson(const StreamRecordParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

std::vector<SettingInfo> StreamReplaySettings() {
    return detail::DescribeSettings(StreamReplayParams{});
}

StreamReplayParams LoadStreamReplayParams(const std::string& path,
                                          const std::vector<std::string>& assignments) {
    StreamReplayParams params =
        detail::ReadSettings<StreamReplayParams>("stream.replay", path, assignments);
    params.replay.curve_secret_key = detail::ReadSecretKey(params.curve_secret_file);
    return params;
}

std::string StreamReplayParamsJson(const StreamReplayParams& params) {
    return detail::SettingsToJson(params).dump(2);
}

}  // namespace pipewall
