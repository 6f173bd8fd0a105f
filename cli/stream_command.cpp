// `pipewall stream send|merge`: one sender process per camera and a merger, over ZeroMQ.
#include <nlohmann/json.hpp>

#include <malloc.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>

#include "commands.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/reference/pcl_frame_filters.h"
#include "pipewall/stream/depth_camera.h"
#include "pipewall/stream/merged_sink.h"
#include "pipewall/stream/stream.h"
#include "pipewall/stream/synthetic_frame.h"

namespace pipewall::cli {

namespace {

struct SendOptions {
    SenderParams sender;
    std::vector<std::string> filters;
    std::string codec = "depth-zstd";
    std::vector<std::string> frames;  // files; empty = synthetic
    std::optional<int> kinect;        // live source: this Kinect's index
    std::vector<double> kinect_intrinsics;  // fx fy cx cy; empty = KinectParams' default
    int synthetic_frames = 4;
    double yaw_deg = 0.0;  // camera pose: rotation about the vertical axis, then translation
    std::vector<double> translation = {0.0, 0.0, 0.0};
    bool pcl = false;
    std::string curve_secret_file;
    std::string behind = "skip";
};

struct MergeOptions {
    MergerRunParams run;
    int cameras = 1;
    std::string report;
    double max_message_mb = 16.0;
    double max_pending_mb = 512.0;
    std::string curve_secret_file;
    std::string curve_allow_file;
    std::string clock = "sender";
    MergedFileSinkParams write;
    MergedPublisherParams publish;
};

}  // namespace

std::vector<std::string> ReadKeys(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw IoError(path + ": cannot open key file");
    std::vector<std::string> keys;
    for (std::string key; in >> key;) keys.push_back(key);
    if (keys.empty()) throw ConfigError(path + ": holds no key, got an empty file");
    return keys;
}

namespace {

// A stream allocates and frees buffers of hundreds of KB (ZeroMQ messages) to tens of MB per
// frame; glibc would hand them back to the kernel and page-fault them in again every time.
void KeepFreedMemory() {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's maximum
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
}

// The replayed camera's frames: the files given, or synthetic frames rendered before streaming.
std::vector<Frame> ReplayedFrames(const SendOptions& options, std::uint32_t camera_id) {
    std::vector<Frame> source;
    for (const auto& path : options.frames) source.push_back(ReadFrame(path));
    for (int i = 0; source.empty() || (options.frames.empty() && i < options.synthetic_frames); ++i) {
        SyntheticFrameParams synthetic;
        synthetic.seed = 1000 * camera_id + static_cast<std::uint32_t>(i) + 1;
        source.push_back(MakeSyntheticFrame(synthetic));
    }
    return source;
}

int RunSend(const SendOptions& options) {
    KeepFreedMemory();
    SenderParams params = options.sender;
    if (!options.curve_secret_file.empty()) {
        params.curve_secret_key = ReadKeys(options.curve_secret_file).front();
    }
    for (const auto& spec : options.filters) params.filters.push_back(ParseFrameFilter(spec));
    params.codec.codec = ParseFrameCodec(options.codec);
    if (options.pcl) params.filter_function = FilterFrameWithPcl;
    if (options.behind != "skip" && options.behind != "catch-up") {
        throw ConfigError("stream.send: --behind must be skip or catch-up, got '" +
                          options.behind + "'");
    }
    params.behind =
        options.behind == "skip" ? BehindPolicy::kSkip : BehindPolicy::kCatchUpReduced;
    if (options.translation.size() != 3) {
        throw ConfigError("stream.send: --translation needs 3 values, got " +
                          std::to_string(options.translation.size()));
    }
    params.pose = Eigen::Translation3f(Eigen::Vector3d(options.translation.data()).cast<float>()) *
                  Eigen::AngleAxisf(static_cast<float>(options.yaw_deg * M_PI / 180.0),
                                    Eigen::Vector3f::UnitY());
    params.Validate();  // before a device is opened for nothing
    SenderReport report;
    if (options.kinect) {
        KinectParams kinect;
        kinect.device = *options.kinect;
        if (!options.kinect_intrinsics.empty()) {
            const auto& k = options.kinect_intrinsics;
            kinect.intrinsics = CameraIntrinsics{k[0], k[1], k[2], k[3]};
        }
        report = RunSender(params, *OpenKinect(kinect));
    } else {
        report = RunSender(params, ReplayedFrames(options, params.camera_id));
    }
    std::cout << "camera " << params.camera_id << ": acquired " << report.acquired << ", sent "
              << report.sent << ", dropped " << report.dropped << ", missed periods "
              << report.missed_periods << ", late start periods " << report.late_start_periods
              << ", caught up " << report.caught_up << ", surplus " << report.surplus
              << ", bytes/frame "
              << (report.sent ? report.bytes / report.sent : 0) << ", filter ms/frame "
              << 1e3 * report.filter_s / std::max<std::uint64_t>(1, report.acquired)
              << ", encode ms/frame "
              << 1e3 * report.encode_s / std::max<std::uint64_t>(1, report.acquired) << "\n";
    return 0;
}

// The merger's parameters as the options give them.
MergerRunParams MergerRunParamsOf(const MergeOptions& options) {
    MergerRunParams run = options.run;
    run.max_message_bytes = static_cast<std::size_t>(options.max_message_mb * (1 << 20));
    run.merge.max_pending_bytes = options.max_pending_mb * (1 << 20);
    if (!options.curve_secret_file.empty()) {
        run.curve_secret_key = ReadKeys(options.curve_secret_file).front();
    }
    if (!options.curve_allow_file.empty()) {
        run.curve_allowed_keys = ReadKeys(options.curve_allow_file);
    }
    run.merge.cameras.clear();
    for (int i = 0; i < options.cameras; ++i) run.merge.cameras.push_back(i);
    if (options.clock != "sender" && options.clock != "merger") {
        throw ConfigError("stream.merge: --clock must be sender or merger, got '" + options.clock +
                          "'");
    }
    run.merge.clock = options.clock == "sender" ? MergeClock::kSender : MergeClock::kMerger;
    return run;
}

void ReportPartialInstant(const MergedInstant& instant) {
    std::cerr << "instant " << instant.sequence << " released after timeout, missing:";
    for (auto id : instant.cameras_missing) std::cerr << " " << id;
    std::cerr << "\n";
}

nlohmann::json MergerReportJson(const MergerReport& report, const std::string& clock) {
    nlohmann::json json;
    json["seconds"] = report.seconds;
    json["instants_complete"] = report.instants_complete;
    json["instants_partial"] = report.instants_partial;
    json["instants_partial_at_ends"] = report.instants_partial_at_ends;
    json["malformed"] = report.malformed;
    json["unknown_camera"] = report.unknown_camera;
    json["oversized"] = report.oversized;
    json["out_of_memory"] = report.out_of_memory;
    json["forced_releases"] = report.forced_releases;
    json["peak_pending_bytes"] = report.peak_pending_bytes;
    json["rejected_peers"] = report.rejected_peers;
    json["latency_p50_ms"] = report.LatencyPercentile(50);
    json["latency_p90_ms"] = report.LatencyPercentile(90);
    json["latency_p99_ms"] = report.LatencyPercentile(99);
    json["latency_max_ms"] = report.LatencyPercentile(100);
    json["latency_frames"] = report.latency_count;
    json["latency_frames_sampled"] = report.latency_ms.size();
    const std::uint64_t instants = report.instants_complete + report.instants_partial;
    json["assemble_ms_per_instant"] = instants ? report.assemble_ms / instants : 0.0;
    json["events"] = report.events;
    json["events_not_kept"] = report.events_not_kept;
    json["clock"] = clock;
    // Which degradation policy acted, and how often (README "Graceful degradation").
    std::uint64_t reduced_frames = 0;
    for (const auto& c : report.cameras) reduced_frames += c.reduced;
    json["policy"] = {{"sender_catch_up_reduced_frames", reduced_frames},
                      {"instants_complete_at_reduced_density", report.instants_reduced},
                      {"merger_drop_oldest_forced_releases", report.forced_releases}};
    return json;
}

// Ratio against 12 bytes (float xyz) per transmitted point.
double CompressionRatio(const CameraStats& c) { return c.bytes ? 12.0 * c.points / c.bytes : 0.0; }

// Turns a camera's totals into per-frame means; a camera that sent nothing divides by 1.
double PerFrameDivisor(const CameraStats& c) { return std::max<std::uint64_t>(1, c.received); }

nlohmann::json CameraJson(const CameraStats& c) {
    const double n = PerFrameDivisor(c);
    return {
        {"camera", c.camera_id},
        {"received", c.received},
        {"dropped", c.dropped},
        {"late", c.late},
        {"skewed", c.skewed},
        {"reduced", c.reduced},
        {"clock_shift_periods", c.clock_shift_periods},
        {"skew_ms", std::isfinite(c.skew_ms) ? nlohmann::json(c.skew_ms) : nlohmann::json(nullptr)},
        {"fps", c.Fps()},
        {"bytes_per_frame", c.bytes / n},
        {"ratio", CompressionRatio(c)},
        {"filter_ms", c.filter_ms / n},
        {"encode_ms", c.encode_ms / n},
        {"decode_ms", c.decode_ms / n}};
}

void PrintCameraTable(const std::vector<CameraStats>& cameras) {
    std::cout << "camera  received  dropped  late  fps    bytes/frame  ratio  filter_ms  "
                 "encode_ms  decode_ms\n";
    for (const auto& c : cameras) {
        const double n = PerFrameDivisor(c);
        std::cout << std::setw(6) << c.camera_id << std::setw(10) << c.received << std::setw(9)
                  << c.dropped << std::setw(6) << c.late << std::setw(7) << c.Fps() << std::setw(13)
                  << c.bytes / n << std::setw(7) << CompressionRatio(c) << std::setw(11)
                  << c.filter_ms / n << std::setw(11) << c.encode_ms / n << std::setw(11)
                  << c.decode_ms / n << "\n";
    }
}

void PrintMergeSummary(const MergerReport& report, std::uint64_t merged_points) {
    const std::uint64_t instants = report.instants_complete + report.instants_partial;
    std::cout << "instants complete " << report.instants_complete << ", partial "
              << report.instants_partial << " (at the run's ends "
              << report.instants_partial_at_ends << "; complete at reduced density "
              << report.instants_reduced << "), malformed " << report.malformed
              << ", rejected peers " << report.rejected_peers
              << ", latency p50 " << report.LatencyPercentile(50) << " ms, p99 "
              << report.LatencyPercentile(99) << " ms, max " << report.LatencyPercentile(100)
              << " ms, assembly ms/instant "
              << (instants ? report.assemble_ms / instants : 0.0) << ", merged points/instant "
              << (instants ? merged_points / instants : 0) << "\n";
    for (const auto& event : report.events) std::cout << "event: " << event << "\n";
    if (report.events_not_kept > 0) {
        std::cout << "events not kept (after the first " << Merger::kMaxEventsKept
                  << "): " << report.events_not_kept << "\n";
    }
}

// Where merged instants go besides the report: a folder of files, a publisher, both or neither.
class MergeOutputs {
   public:
    // Opens the outputs the options ask for; the publisher is a CURVE server with the merger's
    // key.
    MergeOutputs(const MergeOptions& options, const std::string& curve_secret_key) {
        if (!options.write.directory.empty()) sink_.emplace(options.write);
        if (!options.publish.bind.empty()) {
            MergedPublisherParams publish = options.publish;
            publish.curve_secret_key = curve_secret_key;
            publisher_.emplace(publish);
            std::cout << "publishing merged instants on " << publisher_->endpoint() << "\n";
        }
    }

    // The publisher sends the frame messages on, so the merger must keep them.
    bool NeedsMessages() const { return publisher_.has_value(); }

    void Offer(const MergedInstant& instant) {
        if (sink_) sink_->Offer(instant);
        if (publisher_) publisher_->Publish(instant);
    }

    // Lets the sink finish, then prints and adds to `json` what each output did.
    void Finish(const MergedFileSinkParams& write, nlohmann::json& json) {
        if (sink_) {
            const MergedFileSinkReport written = sink_->Finish();
            json["file_sink"] = {{"directory", write.directory},
                                 {"format", write.format}, {"every", write.every},
                                 {"offered", written.offered}, {"written", written.written},
                                 {"busy", written.busy}, {"points", written.points}};
            std::cout << "file sink: written " << written.written << " of " << written.offered
                      << " instants (every " << write.every << "), not written (writer busy) "
                      << written.busy << "\n";
        }
        if (publisher_) {
            json["publisher"] = {{"endpoint", publisher_->endpoint()},
                                 {"published", publisher_->report().published},
                                 {"dropped", publisher_->report().dropped}};
            std::cout << "published " << publisher_->report().published << " instants, dropped "
                      << publisher_->report().dropped << "\n";
        }
    }

   private:
    std::optional<MergedFileSink> sink_;
    std::optional<MergedPublisher> publisher_;
};

int RunMerge(const MergeOptions& options) {
    KeepFreedMemory();
    MergerRunParams run = MergerRunParamsOf(options);
    MergeOutputs outputs(options, run.curve_secret_key);
    if (outputs.NeedsMessages()) run.merge.keep_messages = true;
    std::uint64_t merged_points = 0;
    const MergerReport report = RunMerger(run, [&](const MergedInstant& instant) {
        merged_points += instant.cloud.size();
        outputs.Offer(instant);
        if (!instant.complete) ReportPartialInstant(instant);
    });
    nlohmann::json json = MergerReportJson(report, options.clock);
    outputs.Finish(options.write, json);
    std::cout << std::fixed << std::setprecision(2);
    PrintCameraTable(report.cameras);
    for (const auto& c : report.cameras) json["cameras"].push_back(CameraJson(c));
    PrintMergeSummary(report, merged_points);
    if (!options.report.empty()) WriteTextFileAtomically(options.report, json.dump(2) + "\n");
    return 0;
}

}  // namespace

Action AddStreamCommand(CLI::App& app) {
    CLI::App* cmd = app.add_subcommand(
        "stream", "Stream organized depth frames: `stream send` (one camera) and `stream merge`");
    cmd->require_subcommand(1);
    auto send = std::make_shared<SendOptions>();
    CLI::App* s = cmd->add_subcommand("send", "Acquire, filter, compress and send one camera");
    s->add_option("--connect", send->sender.connect, "Merger address")->capture_default_str();
    s->add_option("--camera", send->sender.camera_id, "Camera id")->capture_default_str();
    s->add_option("--fps", send->sender.fps, "Acquisition rate")->capture_default_str();
    s->add_option("--frames", send->sender.frames, "Frames to send")->capture_default_str();
    s->add_option("--start-ns", send->sender.start_ns,
                  "First capture no earlier than this system-clock time, ns since the epoch "
                  "(0 = now; give every camera of a run the same)")
        ->capture_default_str();
    s->add_option("--filter", send->filters,
                  "Filter spec, repeatable: passthrough:z:<min>:<max>, voxelgrid:<leaf>, "
                  "sor:<K>:<m>, sorwindow:<K>:<m>[:<w>] (window-only approximation), "
                  "ror:<r>:<K> (mm)");
    s->add_flag("--pcl", send->pcl, "Use PCL's filter implementations");
    s->add_option("--codec", send->codec, "points-zstd, depth-zstd, depth-quantized-zstd")
        ->capture_default_str();
    s->add_option("--quant-step", send->sender.codec.quant_step, "Lossy depth step, mm")
        ->capture_default_str();
    s->add_option("--zstd-level", send->sender.codec.zstd_level, "zstd level")
        ->capture_default_str();
    s->add_option("--frame", send->frames, "Frame file (organized .pcd or 16-bit depth image), "
                                           "repeatable; default: synthetic frames");
    s->add_option("--kinect", send->kinect,
                  "Live source instead: Kinect v1 number N through libfreenect (a build with "
                  "PIPEWALL_WITH_FREENECT; its fakenect playback of a recording works too)")
        ->excludes("--frame");
    s->add_option("--kinect-intrinsics", send->kinect_intrinsics,
                  "The Kinect's depth intrinsics fx fy cx cy, pixels (default: a published "
                  "Kinect v1 calibration)")
        ->expected(4)
        ->needs("--kinect");
    s->add_option("--synthetic-frames", send->synthetic_frames, "Synthetic frames to replay")
        ->capture_default_str();
    s->add_option("--yaw-deg", send->yaw_deg, "Camera pose: yaw about the vertical axis")
        ->capture_default_str();
    s->add_option("--translation", send->translation, "Camera pose: translation x y z, mm")
        ->expected(3);
    s->add_option("--send-queue", send->sender.send_queue, "Send queue, frames")
        ->capture_default_str();
    s->add_option("--behind", send->behind,
                  "When processing overran: skip the missed periods, or catch-up: send the "
                  "latest of them at once at half resolution each way")
        ->capture_default_str();
    s->add_option("--max-catch-up", send->sender.max_catch_up,
                  "catch-up: missed periods sent per overrun at most")
        ->capture_default_str();
    s->add_option("--clock-offset-ms", send->sender.clock_offset_ms,
                  "Fault injection: this sender's clock runs this far ahead (another host's)")
        ->capture_default_str();
    s->add_option("--stall-after", send->sender.stall_after, "Fault injection: stall after N frames");
    s->add_option("--stall-s", send->sender.stall_s, "Fault injection: stall length, s");
    s->add_option("--curve-server", send->sender.curve_server_key,
                  "CURVE encryption: the merger's public key (Z85; `stream keygen`)");
    s->add_option("--curve-secret-file", send->curve_secret_file,
                  "CURVE: file holding this sender's secret key")
        ->check(CLI::ExistingFile);

    auto merge = std::make_shared<MergeOptions>();
    CLI::App* m = cmd->add_subcommand("merge", "Receive, decompress, transform and merge");
    m->add_option("--bind", merge->run.bind, "Address to bind")->capture_default_str();
    m->add_option("--cameras", merge->cameras, "Cameras 0..N-1")->capture_default_str();
    m->add_option("--timeout-ms", merge->run.merge.timeout_ms, "Merge timeout")
        ->capture_default_str();
    m->add_option("--duration-s", merge->run.duration_s, "Stop after (0 = when senders finish)")
        ->capture_default_str();
    m->add_option("--idle-s", merge->run.idle_s, "Stop after this long without messages")
        ->capture_default_str();
    m->add_option("--report", merge->report, "Write the figures as JSON here");
    m->add_option("--fps", merge->run.merge.fps, "The senders' rate (instant = period)")
        ->capture_default_str();
    m->add_option("--max-skew-ms", merge->run.merge.max_skew_ms,
                  "Refuse frames whose instant is further ahead of this clock")
        ->capture_default_str();
    m->add_option("--max-message-mb", merge->max_message_mb,
                  "Drop the connection of a peer sending a larger message")
        ->capture_default_str();
    m->add_option("--max-pending-mb", merge->max_pending_mb,
                  "Decoded frames waiting for their instant, at most")
        ->capture_default_str();
    m->add_option("--curve-secret-file", merge->curve_secret_file,
                  "CURVE encryption: file holding the merger's secret key")
        ->check(CLI::ExistingFile);
    m->add_option("--curve-allow", merge->curve_allow_file,
                  "CURVE: file of the senders' public keys allowed, one a line")
        ->check(CLI::ExistingFile);
    m->add_option("--clock", merge->clock,
                  "Whose clock decides a frame's instant: sender, or merger (per-camera offsets "
                  "estimated and removed)")
        ->capture_default_str();
    m->add_option("--write-dir", merge->write.directory,
                  "Write merged clouds here (merged_<instant>.ply|pcd, a camera field per point)");
    m->add_option("--write-every", merge->write.every, "Write every N-th merged instant")
        ->capture_default_str();
    m->add_option("--write-format", merge->write.format, "ply or pcd")->capture_default_str();
    merge->publish.bind.clear();
    m->add_option("--publish", merge->publish.bind,
                  "Republish merged instants on a ZeroMQ PUB socket bound here (`stream record`; "
                  "with CURVE, encrypted with the merger's key)");
    m->add_option("--publish-queue", merge->publish.send_queue,
                  "Instants queued per subscriber before it misses some")
        ->capture_default_str();

    auto keygen_prefix = std::make_shared<std::string>();
    CLI::App* k = cmd->add_subcommand("keygen", "Make a CURVE key pair: PREFIX.public, PREFIX.secret");
    k->add_option("prefix", *keygen_prefix, "Path prefix of the two key files")->required();
    const Action record_or_replay = AddStreamRecordCommands(*cmd);
    return [s, m, k, send, merge, keygen_prefix, record_or_replay] {
        if (s->parsed()) return RunSend(*send);
        if (m->parsed()) return RunMerge(*merge);
        if (!k->parsed()) return record_or_replay();
        const CurveKeyPair pair = MakeCurveKeyPair();
        OutputTransaction files;
        files.StageText(*keygen_prefix + ".public", pair.public_key + "\n");
        files.Stage(*keygen_prefix + ".secret", [&](const std::string& temporary) {
            // Readable by its owner only, like an ssh key, before the key is in it.
            std::ofstream file(temporary);
            std::filesystem::permissions(temporary, std::filesystem::perms::owner_read |
                                                        std::filesystem::perms::owner_write);
            file << pair.secret_key << "\n";
        });
        files.Commit();
        std::cout << "public key: " << pair.public_key << "\n";
        return 0;
    };
}

}  // namespace pipewall::cli
