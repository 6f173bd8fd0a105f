#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pipewall/settings.h"
#include "pipewall/stream/merged_sink.h"
#include "pipewall/stream/recording.h"
#include "pipewall/stream/stream.h"

// The settings of `pipewall stream send|merge|record|replay` in the grammar every command shares:
// a JSON object of a command's keys (`--config`, what `pipewall config stream-send` etc. print),
// `--set key=value`, and one flag per key (`--max-pending-mb` for `max_pending_mb`). Each
// command's params hold the library's params, whose fields the keys set (`camera` is
// SenderParams::camera_id), and the fields that only describe what the loader makes: filters from
// their specs, a pose from yaw and translation, CURVE keys from their files, byte limits from MiB.
// The loaders are strict: an unknown key, a wrong type or an invalid value throws ConfigError
// naming `stream.<command>.<key>` (or the params' Validate message), prefixed by the settings file
// when there is one; a key file that cannot be read throws IoError naming it. What a command
// reads or writes (frame files, a live Kinect, a recording's folder, --out, --report,
// --write-dir) stays on its command line.
namespace pipewall {

/// `pipewall stream send`: one camera's sender and the frames it replays.
struct StreamSendParams {
    /// Its filters, pose and CURVE secret key are made from `filter`, `yaw_deg` and `translation`,
    /// and `curve_secret_file`; its filter_function is the command's (`pcl`).
    SenderParams sender;
    std::vector<std::string> filter;  ///< filter specs (ParseFrameFilter), applied in order
    /// Camera pose: a rotation about the vertical (y) axis, degrees, then a translation, mm.
    double yaw_deg = 0.0;
    Eigen::Vector3d translation = Eigen::Vector3d::Zero();
    std::string curve_secret_file;  ///< CURVE: file holding this sender's secret key; empty = none
    int synthetic_frames = 4;       ///< synthetic frames replayed when no frame file is given
    bool pcl = false;               ///< filter with PCL's implementations (FilterFrameWithPcl)
};

/// Every `stream send` setting (key, help, default).
std::vector<SettingInfo> StreamSendSettings();
/// The defaults, patched by the settings file at `path` (none when empty) and then by each
/// `key=value` of `assignments` in order; sender validated.
StreamSendParams LoadStreamSendParams(const std::string& path,
                                      const std::vector<std::string>& assignments);
/// The settings of `params` as a JSON object (every key of StreamSendSettings()).
std::string StreamSendParamsJson(const StreamSendParams& params);

/// `pipewall stream merge`: the merger, its limits and where merged instants go.
struct StreamMergeParams {
    StreamMergeParams();

    /// Its cameras, message and pending-bytes limits and CURVE keys are made from the fields
    /// below.
    MergerRunParams run;
    int cameras = 1;                ///< the cameras 0 .. cameras − 1 make an instant
    double max_message_mb = 16.0;   ///< run.max_message_bytes, MiB
    double max_pending_mb = 512.0;  ///< run.merge.max_pending_bytes, MiB
    /// CURVE: file holding the merger's secret key (its frame socket and its publisher); empty =
    /// plain TCP.
    std::string curve_secret_file;
    std::string curve_allow;  ///< CURVE: file of the senders' public keys allowed, one a line
    /// How often and as what merged clouds are written; the directory is the command's
    /// (`--write-dir`), none = not written.
    MergedFileSinkParams write;
    /// Where merged instants are republished: `bind` empty (the default here) = nowhere.
    MergedPublisherParams publish;
};

std::vector<SettingInfo> StreamMergeSettings();
/// As LoadStreamSendParams.
StreamMergeParams LoadStreamMergeParams(const std::string& path,
                                        const std::vector<std::string>& assignments);
std::string StreamMergeParamsJson(const StreamMergeParams& params);

/// `pipewall stream record`: a subscriber to a merger's instants, or with `bind` a recorder of
/// the cameras' own streams.
struct StreamRecordParams {
    /// Its `senders` (with `bind`) and CURVE keys are made from the fields below; `out` is the
    /// command's (`--out`).
    RecorderParams recorder;
    /// Per camera, no merger: bind this address, where the senders connect; empty = subscribe to
    /// recorder.subscribe.connect. With it, subscribe's CURVE server key is an error.
    std::string bind;
    /// CURVE: file holding this subscriber's secret key (with `bind`, the recorder's, as the
    /// merger's); empty = plain TCP.
    std::string curve_secret_file;
    /// With `bind` and CURVE: file of the senders' public keys allowed, one a line.
    std::string curve_allow;
};

std::vector<SettingInfo> StreamRecordSettings();
/// As LoadStreamSendParams.
StreamRecordParams LoadStreamRecordParams(const std::string& path,
                                          const std::vector<std::string>& assignments);
std::string StreamRecordParamsJson(const StreamRecordParams& params);

/// `pipewall stream replay`: a recording sent to a merger.
struct StreamReplayParams {
    /// Its CURVE secret key is read from `curve_secret_file`; `folder` is the command's.
    ReplayParams replay;
    std::string curve_secret_file;  ///< CURVE: file holding this sender's secret key
};

std::vector<SettingInfo> StreamReplaySettings();
/// As LoadStreamSendParams.
StreamReplayParams LoadStreamReplayParams(const std::string& path,
                                          const std::vector<std::string>& assignments);
std::string StreamReplayParamsJson(const StreamReplayParams& params);

}  // namespace pipewall
