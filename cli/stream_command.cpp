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
#include "pipewall/io/atomic_file.h"
#include "pipewall/reference/pcl_frame_filters.h"
#include "pipewall/stream/depth_camera.h"
#include "pipewall/stream/merged_sink.h"
#include "pipewall/stream/stream.h"
#include "pipewall/stream/stream_settings.h"
#include "pipewall/stream/synthetic_frame.h"
#include "setting_flags.h"

namespace pipewall::cli {

namespace {

// Where a sender's frames come from: files, a live Kinect, or synthetic frames when neither.
struct SendSource {
    std::vector<std::string> frames;
    std::optional<int> kinect;              // this Kinect's index
    std::vector<double> kinect_intrinsics;  // fx fy cx cy; empty = KinectParams' default
};

// A stream allocates and frees buffers of hundreds of KB (ZeroMQ messages) to tens of MB per
// frame; glibc would hand them back to the kernel and page-fault them in again every time.
void KeepFreedMemory() {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's maximum
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
}

// The replayed camera's frames: the files given, or synthetic frames rendered before streaming.
std::vector<Frame> ReplayedFrames(const std::vector<std::string>& files, int synthetic_frames,
                                  std::uint32_t camera_id) {
    std::vector<Frame> source;
    for (const auto& path : files) source.push_back(ReadFrame(path));
    for (int i = 0; source.empty() || (files.empty() && i < synthetic_frames); ++i) {
        SyntheticFrameParams synthetic;
        synthetic.seed = 1000 * camera_id + static_cast<std::uint32_t>(i) + 1;
        source.push_back(MakeSyntheticFrame(synthetic));
    }
    return source;
}

int RunSend(StreamSendParams settings, const SendSource& source) {
    KeepFreedMemory();
    SenderParams& params = settings.sender;
    if (settings.pcl) params.filter_function = FilterFrameWithPcl;
    SenderReport report;
    if (source.kinect) {
        KinectParams kinect;
        kinect.device = *source.kinect;
        if (!source.kinect_intrinsics.empty()) {
            const auto& k = source.kinect_intrinsics;
            kinect.intrinsics = CameraIntrinsics{k[0], k[1], k[2], k[3]};
        }
        report = RunSender(params, *OpenKinect(kinect));
    } else {
        report = RunSender(params, ReplayedFrames(source.frames, settings.synthetic_frames,
                                                  params.camera_id));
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
    // Opens the outputs the params ask for.
    explicit MergeOutputs(const StreamMergeParams& params) {
        if (!params.write.directory.empty()) sink_.emplace(params.write);
        if (!params.publish.bind.empty()) {
            publisher_.emplace(params.publish);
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

// What a merger writes besides its settings: the report and the merged clouds' folder.
struct MergeFiles {
    std::string report;
    std::string write_dir;
};

int RunMerge(StreamMergeParams params, const MergeFiles& files) {
    KeepFreedMemory();
    params.write.directory = files.write_dir;
    MergeOutputs outputs(params);
    MergerRunParams& run = params.run;
    if (outputs.NeedsMessages()) run.merge.keep_messages = true;
    std::uint64_t merged_points = 0;
    const MergerReport report = RunMerger(run, [&](const MergedInstant& instant) {
        merged_points += instant.cloud.size();
        outputs.Offer(instant);
        if (!instant.complete) ReportPartialInstant(instant);
    });
    nlohmann::json json = MergerReportJson(report, MergeClockName(run.merge.clock));
    outputs.Finish(params.write, json);
    std::cout << std::fixed << std::setprecision(2);
    PrintCameraTable(report.cameras);
    for (const auto& c : report.cameras) json["cameras"].push_back(CameraJson(c));
    PrintMergeSummary(report, merged_points);
    if (!files.report.empty()) WriteTextFileAtomically(files.report, json.dump(2) + "\n");
    return 0;
}

// `stream send`: its settings, then where its frames come from.
Action AddSendCommand(CLI::App& stream) {
    CLI::App* s = stream.add_subcommand("send", "Acquire, filter, compress and send one camera");
    auto settings = std::make_shared<CommandSettings>(*s, StreamSendSettings(),
                                                      "Sender settings JSON");
    settings->Option("curve_secret_file")->check(CLI::ExistingFile);
    auto source = std::make_shared<SendSource>();
    s->add_option("--frame", source->frames, "Frame file (organized .pcd or 16-bit depth image), "
                                             "repeatable; default: synthetic frames");
    s->add_option("--kinect", source->kinect,
                  "Live source instead: Kinect v1 number N through libfreenect (a build with "
                  "PIPEWALL_WITH_FREENECT; its fakenect playback of a recording works too)")
        ->excludes("--frame");
    s->add_option("--kinect-intrinsics", source->kinect_intrinsics,
                  "The Kinect's depth intrinsics fx fy cx cy, pixels (default: a published "
                  "Kinect v1 calibration)")
        ->expected(4)
        ->needs("--kinect");
    return [settings, source] {
        return RunSend(LoadStreamSendParams(settings->file(), settings->Assignments()), *source);
    };
}

// `stream merge`: its settings, then the files it writes.
Action AddMergeCommand(CLI::App& stream) {
    CLI::App* m = stream.add_subcommand("merge", "Receive, decompress, transform and merge");
    auto settings = std::make_shared<CommandSettings>(*m, StreamMergeSettings(),
                                                      "Merger settings JSON");
    settings->Option("curve_secret_file")->check(CLI::ExistingFile);
    settings->Option("curve_allow")->check(CLI::ExistingFile);
    auto files = std::make_shared<MergeFiles>();
    m->add_option("--report", files->report, "Write the figures as JSON here");
    m->add_option("--write-dir", files->write_dir,
                  "Write merged clouds here (merged_<instant>.ply|pcd, a camera field per point)");
    return [settings, files] {
        return RunMerge(LoadStreamMergeParams(settings->file(), settings->Assignments()), *files);
    };
}

int RunKeygen(const std::string& prefix) {
    const CurveKeyPair pair = MakeCurveKeyPair();
    OutputTransaction files;
    files.StageText(prefix + ".public", pair.public_key + "\n");
    files.Stage(prefix + ".secret", [&](const std::string& temporary) {
        // Readable by its owner only, like an ssh key, before the key is in it.
        std::ofstream file(temporary);
        std::filesystem::permissions(temporary, std::filesystem::perms::owner_read |
                                                    std::filesystem::perms::owner_write);
        file << pair.secret_key << "\n";
    });
    files.Commit();
    std::cout << "public key: " << pair.public_key << "\n";
    return 0;
}

}  // namespace

Action AddStreamCommand(CLI::App& app) {
    CLI::App* cmd = app.add_subcommand(
        "stream", "Stream organized depth frames: `stream send` (one camera) and `stream merge`");
    cmd->require_subcommand(1);
    const Action send = AddSendCommand(*cmd);
    const Action merge = AddMergeCommand(*cmd);
    auto keygen_prefix = std::make_shared<std::string>();
    CLI::App* k = cmd->add_subcommand("keygen", "Make a CURVE key pair: PREFIX.public, PREFIX.secret");
    k->add_option("prefix", *keygen_prefix, "Path prefix of the two key files")->required();
    const Action record_or_replay = AddStreamRecordCommands(*cmd);
    return [cmd, send, merge, keygen_prefix, record_or_replay] {
        if (cmd->got_subcommand("send")) return send();
        if (cmd->got_subcommand("merge")) return merge();
        if (cmd->got_subcommand("keygen")) return RunKeygen(*keygen_prefix);
        return record_or_replay();
    };
}

}  // namespace pipewall::cli
