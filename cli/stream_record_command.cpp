// `pipewall stream record|replay`: store a merger's published instants or the cameras' own
// streams, play a recording back.
#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/stream/recording.h"

namespace pipewall::cli {

namespace {

struct RecordOptions {
    RecorderParams recorder;
    std::string bind;
    std::string curve_secret_file;
    std::string curve_allow_file;
    std::string report;
};

struct ReplayOptions {
    ReplayParams replay;
    std::string codec = "depth-zstd";
    std::string curve_secret_file;
    std::string report;
};

int RunRecord(RecordOptions options) {
    const std::string secret_key =
        options.curve_secret_file.empty() ? "" : ReadKeys(options.curve_secret_file).front();
    if (!options.bind.empty()) {
        FrameIngestParams& senders = options.recorder.senders.emplace();
        senders.bind = options.bind;
        senders.curve_secret_key = secret_key;
        if (!options.curve_allow_file.empty()) {
            senders.curve_allowed_keys = ReadKeys(options.curve_allow_file);
        }
    } else {
        options.recorder.subscribe.curve_secret_key = secret_key;
    }
    const RecorderReport report = RunRecorder(options.recorder);
    std::cout << "recorded " << report.instants << " instants (" << report.instants_complete
              << " complete), " << report.frames << " frames, " << report.bytes
              << " bytes, gaps " << report.gaps << ", malformed " << report.malformed
              << ", rejected peers " << report.rejected_peers << " in " << report.seconds
              << " s to " << options.recorder.out << "\n";
    if (!options.report.empty()) {
        const nlohmann::json json = {{"out", options.recorder.out},
                                     {"instants", report.instants},
                                     {"instants_complete", report.instants_complete},
                                     {"frames", report.frames}, {"bytes", report.bytes},
                                     {"gaps", report.gaps}, {"malformed", report.malformed},
                                     {"rejected_peers", report.rejected_peers},
                                     {"per_camera", options.recorder.senders.has_value()},
                                     {"seconds", report.seconds}};
        WriteTextFileAtomically(options.report, json.dump(2) + "\n");
    }
    return 0;
}

int RunReplayCommand(ReplayOptions options) {
    options.replay.codec.codec = ParseFrameCodec(options.codec);
    if (!options.curve_secret_file.empty()) {
        options.replay.curve_secret_key = ReadKeys(options.curve_secret_file).front();
    }
    const ReplayReport report = RunReplay(options.replay);
    std::cout << "replayed " << report.sent << " of " << report.frames << " frames (dropped "
              << report.dropped << ") over " << report.span_s << " s of recording, at most "
              << report.max_late_ms << " ms late, instants shifted by " << report.instant_offset
              << "\n";
    if (!options.report.empty()) {
        const nlohmann::json json = {{"folder", options.replay.folder},
                                     {"frames", report.frames}, {"sent", report.sent},
                                     {"dropped", report.dropped}, {"span_s", report.span_s},
                                     {"max_late_ms", report.max_late_ms},
                                     {"instant_offset", report.instant_offset}};
        WriteTextFileAtomically(options.report, json.dump(2) + "\n");
    }
    return 0;
}

}  // namespace

Action AddStreamRecordCommands(CLI::App& stream) {
    auto record = std::make_shared<RecordOptions>();
    CLI::App* r = stream.add_subcommand(
        "record", "Store a merger's published instants (`stream merge --publish`), or with "
                  "--bind the cameras' own streams, as a recording");
    CLI::Option* connect =
        r->add_option("--connect", record->recorder.subscribe.connect,
                      "The merger's --publish address")
            ->capture_default_str();
    CLI::Option* bind =
        r->add_option("--bind", record->bind,
                      "Per camera, no merger: bind this address, where the senders --connect")
            ->excludes(connect);
    r->add_option("--out", record->recorder.out, "Recording folder (must not exist)")->required();
    r->add_option("--instants", record->recorder.instants, "Stop after N instants (0 = no limit)")
        ->capture_default_str();
    r->add_option("--duration-s", record->recorder.duration_s, "Stop after (0 = no limit)")
        ->capture_default_str();
    r->add_option("--idle-s", record->recorder.idle_s, "Stop after this long without an instant")
        ->capture_default_str();
    r->add_option("--wait-s", record->recorder.wait_s, "Fail if no instant comes within this")
        ->capture_default_str();
    r->add_option("--report", record->report, "Write the figures as JSON here");
    r->add_option("--curve-server", record->recorder.subscribe.curve_server_key,
                  "CURVE: the merger's public key")
        ->excludes(bind);
    r->add_option("--curve-secret-file", record->curve_secret_file,
                  "CURVE: file holding this subscriber's secret key (with --bind: this "
                  "recorder's, as the merger's --curve-secret-file)")
        ->check(CLI::ExistingFile);
    r->add_option("--curve-allow", record->curve_allow_file,
                  "With --bind and CURVE: file of the senders' public keys allowed")
        ->check(CLI::ExistingFile)
        ->needs(bind);

    auto replay = std::make_shared<ReplayOptions>();
    CLI::App* p = stream.add_subcommand(
        "replay", "Send a recording (index.csv + .pwf/.pcd/depth frames) to a merger at its "
                  "own timing");
    p->add_option("folder", replay->replay.folder, "Recording folder")->required();
    p->add_option("--connect", replay->replay.connect, "Merger address")->capture_default_str();
    p->add_option("--fps", replay->replay.fps, "The recording's instant rate (the merger's --fps)")
        ->capture_default_str();
    p->add_option("--lead-s", replay->replay.lead_s, "Start this long after loading")
        ->capture_default_str();
    p->add_option("--codec", replay->codec, "For .pcd/depth frames: points-zstd, depth-zstd, "
                                            "depth-quantized-zstd")
        ->capture_default_str();
    p->add_option("--report", replay->report, "Write the figures as JSON here");
    p->add_option("--curve-server", replay->replay.curve_server_key,
                  "CURVE: the merger's public key");
    p->add_option("--curve-secret-file", replay->curve_secret_file,
                  "CURVE: file holding this sender's secret key")
        ->check(CLI::ExistingFile);
    return [r, record, replay] {
        if (r->parsed()) return RunRecord(*record);
        return RunReplayCommand(*replay);
    };
}

}  // namespace pipewall::cli
