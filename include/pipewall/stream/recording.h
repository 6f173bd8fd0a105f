#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "pipewall/stream/frame_codec.h"
#include "pipewall/stream/merged_sink.h"
#include "pipewall/stream/stream.h"

namespace pipewall {

/// One frame of a recording. A recording is a folder holding `index.csv`, with the header line
/// `instant,capture_ns,camera,file` and one line per frame in capture order, and the frames'
/// files, named relative to the folder: `.pwf` (a frame message as it was sent), an organized
/// `.pcd` or a 16-bit depth `.tif/.tiff/.png` (ReadFrame, with its intrinsics sidecar).
struct RecordingEntry {
    std::uint64_t instant = 0;   ///< capture instant: frames of one instant share it
    std::int64_t capture_ns = 0;  ///< capture time, ns (any epoch; replay keeps the differences)
    std::uint32_t camera = 0;    ///< camera id
    std::string file;            ///< relative to the folder
};

/// Reads `folder`/index.csv. Throws IoError naming the file and line on a missing or unreadable
/// index, a bad header, a malformed number, a file outside the folder or missing, capture times
/// out of order, a camera repeated within an instant, or no frame at all.
std::vector<RecordingEntry> ReadRecordingIndex(const std::string& folder);

/// `stream record`: stores the frames of a merger's published instants, or, without a merger,
/// every camera's stream as its sender pushes it.
struct RecorderParams {
    MergedSubscriberParams subscribe;  ///< the merger's publisher
    /// Per camera: bind where the senders connect (instead of a merger) and store every frame
    /// message as it came, under the instant its sender stamped; `subscribe` is then not used.
    std::optional<FrameIngestParams> senders;
    /// The recording's folder; it must not exist yet. Written as `<out>.partial` and renamed
    /// when the recording ends, so a failed run leaves no recording.
    std::string out;
    std::uint64_t instants = 0;  ///< stop after this many instants (0 = no limit)
    double duration_s = 0.0;     ///< stop after this long (0 = no limit)
    /// Stop after this long without an instant once one was received (> 0).
    double idle_s = 3.0;
    /// Stop after this long if no instant ever comes (> 0).
    double wait_s = 60.0;
};

struct RecorderReport {
    std::uint64_t instants = 0;        ///< instants recorded
    /// Of them, with every camera: of the merger's, or, per camera, of those recorded.
    std::uint64_t instants_complete = 0;
    std::uint64_t frames = 0;          ///< frame files written
    std::uint64_t bytes = 0;           ///< their bytes
    /// Instants between consecutive recorded ones that never came (the merger released none,
    /// or this subscriber's queue overflowed); per camera, summed over the cameras.
    std::uint64_t gaps = 0;
    /// Messages that failed to parse, or per camera a camera's instant that came twice
    /// (skipped).
    std::uint64_t malformed = 0;
    std::uint64_t rejected_peers = 0;  ///< per camera: peers refused at the CURVE handshake
    double seconds = 0.0;
};

/// Records until the limits say stop or `stop` is set. Throws ConfigError on bad params or an
/// existing `out`, IoError when a file cannot be written or the senders' address cannot be
/// bound (the partial folder is removed) or when no instant came within wait_s.
RecorderReport RunRecorder(const RecorderParams& params, const std::atomic<bool>* stop = nullptr);

/// `stream replay`: sends a recording's frames to a merger at their own timing.
struct ReplayParams {
    std::string folder;                              ///< the recording
    std::string connect = "tcp://127.0.0.1:5555";    ///< merger address
    /// The instant period the recording's instants are, frames/s (> 0; the merger's --fps).
    double fps = 30.0;
    /// The first frame goes this long after the frames are loaded, s (>= 0).
    double lead_s = 0.5;
    CodecParams codec;  ///< for frames stored as .pcd or depth images
    int send_queue = 64;  ///< ZeroMQ send high-water mark, frames; a full queue drops the frame
    std::string curve_server_key;  ///< CURVE as SenderParams
    std::string curve_secret_key;
};

struct ReplayReport {
    std::uint64_t frames = 0;   ///< frames in the recording
    std::uint64_t sent = 0;     ///< handed to ZeroMQ
    std::uint64_t dropped = 0;  ///< refused by a full send queue
    double span_s = 0.0;        ///< last − first capture time of the recording
    /// Most a frame left after its due time, ms (the replay's own lateness).
    double max_late_ms = 0.0;
    /// Re-stamping: replayed instant = recorded instant + this; replayed capture time =
    /// recorded one + instant_offset × period.
    std::int64_t instant_offset = 0;
};

/// Each frame is re-stamped with a current instant and capture time (differences kept, so the
/// merger's latency and skew mean what they do live), marked last for the last frame of its
/// camera, and sent when its capture time comes. Throws IoError on a bad recording (naming the
/// file; before anything is sent for an unreadable index or frame).
ReplayReport RunReplay(const ReplayParams& params, const std::atomic<bool>* stop = nullptr);

}  // namespace pipewall
