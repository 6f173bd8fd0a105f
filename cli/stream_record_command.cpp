// `pipewall stream record|replay`: store a merger's published instants or the cameras' own
// streams, play a recording back.
#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>

#include "commands.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/stream/recording.h"
#include "pipewall/stream/stream_settings.h"
#include "setting_flags.h"

namespace pipewall::cli {

namespace {

int RunRecord(const StreamRecordParams& params, const std::string& report_path) {
    const RecorderReport report = RunRecorder(params.recorder);
    std::cout << "recorded " << report.instants << " instants (" << report.instants_complete
              << " complete), " << report.frames << " frames, " << report.bytes
              << " bytes, gaps " << report.gaps << ", malformed " << report.malformed
              << ", rejected peers " << report.rejected_peers << " in " << report.seconds
              << " s to " << params.recorder.out << "\n";
    if (!report_path.empty()) {
        const nlohmann::json json = {{"out", params.recorder.out},
                                     {"instants", report.instants},
                                     {"instants_complete", report.instants_complete},
                                     {"frames", report.frames}, {"bytes", report.bytes},
                                     {"gaps", report.gaps}, {"malformed", report.malformed},
                                     {"rejected_peers", report.rejected_peers},
                                     {"per_camera", params.recorder.senders.has_value()},
                                     {"seconds", report.seconds}};
        WriteTextFileAtomically(report_path, json.dump(2) + "\n");
    }
    return 0;
}

int RunReplayCommand(const StreamReplayParams& params, const std::string& report_path) {
    const ReplayReport report = RunReplay(params.replay);
    std::cout << "replayed " << report.sent << " of " << report.frames << " frames (dropped "
              << report.dropped << ") over " << report.span_s << " s of recording, at most "
              << report.max_late_ms << " ms late, instants shifted by " << report.instant_offset
              << "\n";
    if (!report_path.empty()) {
        const nlohmann::json json = {{"folder", params.replay.folder},
                                     {"frames", report.frames}, {"sent", report.sent},
                                     {"dropped", report.dropped}, {"span_s", report.span_s},
                                     {"max_late_ms", report.max_late_ms},
                                     {"instant_offset", report.instant_offset}};
        WriteTextFileAtomically(report_path, json.dump(2) + "\n");
    }
    return 0;
}

// `stream record`: its settings, then its files. Flags that exclude each other are refused by
// CLI11; what one key needs of another, the loader checks, as a settings file may give either.
Action AddRecordCommand(CLI::App& stream) {
    CLI::App* r = stream.add_subcommand(
        "record", "Store a merger's published instants (`stream merge --publish`), or with "
                  "--bind the cameras' own streams, as a recording");
    auto settings =
        std::make_shared<CommandSettings>(*r, StreamRecordSettings(), "Recorder settings JSON");
    CLI::Option* bind = settings->Option("bind")->excludes(settings->Option("connect"));
    settings->Option("curve_server")->excludes(bind);
    settings->Option("curve_secret_file")->check(CLI::ExistingFile);
    settings->Option("curve_allow")->check(CLI::ExistingFile);
    struct Files {
        std::string out;
        std::string report;
    };
    auto files = std::make_shared<Files>();
    r->add_option("--out", files->out, "Recording folder (must not exist)")->required();
    r->add_option("--report", files->report, "Write the figures as JSON here");
    return [settings, files] {
        StreamRecordParams params =
            LoadStreamRecordParams(settings->file(), settings->Assignments());
        params.recorder.out = files->out;
        return RunRecord(params, files->report);
    };
}

// `stream replay`: the recording, its settings and the report.
Action AddReplayCommand(CLI::App& stream) {
    CLI::App* p = stream.add_subcommand(
        "replay", "Send a recording (index.csv + .pwf/.pcd/depth frames) to a merger at its "
                  "own timing");
    auto folder = std::make_shared<std::string>();
    p->add_option("folder", *folder, "Recording folder")->required();
    auto settings =
        std::make_shared<CommandSettings>(*p, StreamReplaySettings(), "Replay settings JSON");
    settings->Option("curve_secret_file")->check(CLI::ExistingFile);
    auto report = std::make_shared<std::string>();
    p->add_option("--report", *report, "Write the figures as JSON here");
    return [folder, settings, report] {
        StreamReplayParams params =
            LoadStreamReplayParams(settings->file(), settings->Assignments());
        params.replay.folder = *folder;
        return RunReplayCommand(params, *report);
    };
}

}  // namespace

Action AddStreamRecordCommands(CLI::App& stream) {
    const Action record = AddRecordCommand(stream);
    const Action replay = AddReplayCommand(stream);
    return [&stream, record, replay] {
        if (stream.got_subcommand("record")) return record();
        return replay();
    };
}

}  // namespace pipewall::cli
