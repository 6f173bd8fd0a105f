#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "pipewall/stream/frame.h"
#include "pipewall/stream/frame_codec.h"
#include "pipewall/stream/organized_filters.h"
#include "pipewall/types.h"

namespace pipewall {

class DepthCamera;  // pipewall/stream/depth_camera.h

/// Whose clock places a frame in an instant.
enum class MergeClock {
    /// The sender's: a frame belongs to the instant it was stamped with (hosts whose clocks
    /// agree, e.g. by PTP/NTP, or one host).
    kSender,
    /// The merger's: each camera's instants are shifted by the whole periods of its clock's
    /// offset, estimated from its third frame on as the second largest skew (capture time +
    /// the sender's filter and encode time − merger clock at arrival = offset − transport
    /// delay) of its last 150 frames, rounded to periods (the nearest instant) and
    /// changed only when the estimate moves 3/4 period away; frames of hosts whose clocks
    /// disagree by any amount still meet in one instant. The least delay counts into the
    /// estimate, so it must stay well under half a period (17 ms at 30 fps). A camera's frames
    /// before its clock is known (its first two, and a late sender's caught-up frames) are held,
    /// at most Merger::kMaxHeldBeforeClock, and filed by the first estimate; a frame beyond
    /// that, or still held when the run ends, is refused (CameraStats::skewed).
    kMerger,
};

/// "sender" or "merger".
const char* MergeClockName(MergeClock clock);

/// The merge rule.
struct MergerParams {
    /// Ids of the cameras whose frames make an instant (non-empty, distinct).
    std::vector<std::uint32_t> cameras = {0};
    /// An instant missing some camera's frame is released this long after its first frame
    /// arrived, ms (> 0); the missing cameras are then treated as absent (not waited for) until
    /// they send again.
    double timeout_ms = 200.0;
    /// The senders' acquisition rate, frames/s (> 0; SenderParams::fps): instant `sequence`
    /// starts at sequence / fps seconds since the Unix epoch.
    double fps = 30.0;
    /// A frame whose instant starts more than this after the merger's clock is refused and
    /// counted (CameraStats::skewed), ms (> 0): filed, one far-future frame would make every
    /// genuine frame after it late.
    double max_skew_ms = 1000.0;
    /// Decoded frames waiting for their instant, bytes at most (> 0). A frame that would exceed
    /// it releases the oldest pending instants early, as partial (MergerReport::forced_releases);
    /// a frame larger than the whole budget is refused (MergerReport::oversized).
    double max_pending_bytes = 512.0 * 1024 * 1024;
    /// Instants waiting at most (>= 1); a new one beyond releases the oldest early, as partial.
    std::size_t max_pending_instants = 64;
    MergeClock clock = MergeClock::kSender;  ///< whose clock decides the instant
    /// Keep every merged frame's message in MergedInstant::messages: a republisher forwards the
    /// compressed frames (~235 KB each) instead of re-encoding a 29 MB merged cloud. Counted in
    /// max_pending_bytes.
    bool keep_messages = false;
    /// Latencies kept for the percentiles (>= 1): every one up to this many, then a uniform
    /// random sample of this many (MergerReport::latency_ms), so that a merger running for days
    /// stays in bounded memory; 8 cameras at 30 fps fill the default in 7 minutes.
    std::size_t latency_samples = 100'000;

    /// Throws ConfigError `stream.merge: ...`.
    void Validate() const;
};

/// The merged cloud of one capture instant.
struct MergedInstant {
    std::uint64_t sequence = 0;                  ///< capture instant
    /// Every frame's finite points in the common frame, mm, camera by camera in pixel order:
    /// pose · p, computed for depth-coded frames as z·(R·ray) + t in one pass over the depth
    /// codes (equal to pose · BackProject within float rounding, exactly for a pure translation).
    PointCloud cloud;
    std::vector<std::uint32_t> cameras_present;  ///< cameras whose frame is in `cloud`, ascending
    /// Points of each present camera in `cloud`, in cameras_present order (the cloud's camera
    /// slices follow one another).
    std::vector<std::size_t> camera_points;
    /// The frames' messages as received, in cameras_present order; only with
    /// MergerParams::keep_messages.
    std::vector<std::vector<std::uint8_t>> messages;
    std::vector<std::uint32_t> cameras_missing;  ///< expected cameras without a frame, ascending
    bool complete = false;                       ///< no camera missing
    bool reduced = false;  ///< some frame is a reduced-density catch-up frame (SenderStamp)
    /// Release time, ns since the Unix epoch: the `now_ns` of the call that released it plus the
    /// time spent assembling its cloud.
    std::int64_t release_ns = 0;
};

/// Per-camera figures of a merger run.
struct CameraStats {
    std::uint32_t camera_id = 0;
    std::uint64_t received = 0;    ///< frames merged into an instant
    std::uint64_t late = 0;        ///< frames that arrived after their instant was released
    /// Frames refused for their time: their instant lay more than MergerParams::max_skew_ms
    /// ahead of the merger's clock, came before the camera's clock was known (MergeClock::
    /// kMerger), or a time stamp lay before the epoch or past 2^62 ns.
    std::uint64_t skewed = 0;
    /// Instant start − merger clock at arrival of this camera's latest frame, ms: the transport
    /// delay (negative) plus the offset of the sender's clock. NaN before any frame.
    double skew_ms = std::numeric_limits<double>::quiet_NaN();
    std::uint64_t dropped = 0;     ///< frames the sender acquired that were not merged
    /// Merged frames the sender marked reduced: catch-up frames at reduced density
    /// (SenderParams::behind).
    std::uint64_t reduced = 0;
    /// MergeClock::kMerger: the periods this camera's instants are shifted by now (its clock's
    /// offset); 0 with kSender.
    std::int64_t clock_shift_periods = 0;
    std::uint64_t bytes = 0;       ///< message bytes of the merged frames
    std::uint64_t points = 0;      ///< finite points of the merged frames
    double filter_ms = 0.0;        ///< sum of the senders' filter times
    double encode_ms = 0.0;        ///< sum of the senders' encode times
    double decode_ms = 0.0;        ///< sum of the merger's decode times
    std::uint64_t first_attempted = 0;  ///< sender counter of the first frame seen
    std::uint64_t last_attempted = 0;   ///< sender counter of the last frame seen
    std::int64_t first_capture_ns = 0;  ///< capture time of the first merged frame
    std::int64_t last_capture_ns = 0;   ///< capture time of the last merged frame

    /// Achieved rate: merged frames over their capture span, frames/s (0 below 2 frames).
    double Fps() const;
};

/// What a merger saw.
struct MergerReport {
    std::vector<CameraStats> cameras;     ///< one per expected camera, in MergerParams order
    std::uint64_t malformed = 0;          ///< messages that failed to decode
    std::uint64_t unknown_camera = 0;     ///< well-formed frames of unexpected cameras
    std::uint64_t oversized = 0;          ///< frames larger than MergerParams::max_pending_bytes
    /// Messages whose decoding or filing ran out of memory (std::bad_alloc): dropped, the
    /// merger carries on.
    std::uint64_t out_of_memory = 0;
    /// Instants released before their time to keep the pending frames within
    /// MergerParams::max_pending_bytes / max_pending_instants.
    std::uint64_t forced_releases = 0;
    /// Most bytes of decoded frames pending at once.
    double peak_pending_bytes = 0.0;
    /// Peers refused at the ZeroMQ handshake (RunMerger with CURVE): no or wrong encryption, or
    /// a key that is not allowed.
    std::uint64_t rejected_peers = 0;
    std::uint64_t instants_complete = 0;  ///< instants released with every camera
    std::uint64_t instants_partial = 0;   ///< instants released with cameras missing
    /// Partial instants at the run's ragged start or end, not losses: each missing camera's
    /// first frame came for a later instant, or its last for an earlier one (cameras that start or stop a period apart, or
    /// whose capture phase rounds to the neighbouring instant). A camera that never sends makes
    /// every instant one of these; its `received` says so.
    std::uint64_t instants_partial_at_ends = 0;
    /// Complete instants with at least one reduced (catch-up) frame: complete at reduced density
    /// rather than partial.
    std::uint64_t instants_reduced = 0;
    /// Capture → release_ns of the merged frames, ms: all of them up to
    /// MergerParams::latency_samples, a uniform random sample of that many beyond.
    std::vector<double> latency_ms;
    std::uint64_t latency_count = 0;  ///< merged frames timed (all, sampled or not)
    double latency_max_ms = std::numeric_limits<double>::quiet_NaN();  ///< exact, of all
    double seconds = 0.0;                 ///< wall time of the run (RunMerger)
    double assemble_ms = 0.0;             ///< sum over released instants of their cloud assembly
    /// Camera lost / back and clock shifts, in order: the first Merger::kMaxEventsKept of them
    /// (a merger that keeps falling behind would otherwise grow the list without bound).
    std::vector<std::string> events;
    std::uint64_t events_not_kept = 0;  ///< events after the first kMaxEventsKept, counted only

    /// Latency percentile (p in [0, 100], nearest rank, of latency_ms; p = 100 is the exact
    /// latency_max_ms), ms; NaN without frames.
    double LatencyPercentile(double p) const;
};

/// The merge logic without sockets: feed messages and the clock, collect released instants.
class Merger {
   public:
    static constexpr std::size_t kMaxEventsKept = 1000;
    /// MergeClock::kMerger: frames held per camera until its clock is known (two measure it; a
    /// late sender's caught-up frames may come first).
    static constexpr std::size_t kMaxHeldBeforeClock = 8;

    explicit Merger(MergerParams params);

    /// Decodes and files one message received at `now_ns`; returns the instants it releases
    /// (its own once complete, and any older pending instant, as partial). Malformed messages
    /// and unknown cameras are counted and dropped.
    std::vector<MergedInstant> Accept(const std::uint8_t* data, std::size_t size,
                                      std::int64_t now_ns);
    /// Accept for messages (data, size) received together at `now_ns`: decoded concurrently
    /// (TBB), then filed in order, with the result of Accept on each in turn.
    std::vector<MergedInstant> AcceptAll(
        const std::vector<std::pair<const std::uint8_t*, std::size_t>>& messages,
        std::int64_t now_ns);
    /// Releases the instants whose timeout has expired at `now_ns` (and all older ones).
    std::vector<MergedInstant> Poll(std::int64_t now_ns);
    /// Releases everything pending (end of a run).
    std::vector<MergedInstant> Flush(std::int64_t now_ns);
    /// Hands a released instant back so that its cloud's memory serves the next one (optional:
    /// saves re-faulting tens of MB per instant).
    void Recycle(MergedInstant&& instant);
    /// Earliest pending deadline, ns; INT64_MAX when nothing is pending.
    std::int64_t NextDeadline() const;
    /// True once every expected camera has sent a frame marked last.
    bool AllFinished() const;
    /// Counters so far.
    const MergerReport& report() const { return report_; }

   private:
    struct Pending {
        std::int64_t first_arrival_ns = 0;
        std::map<std::uint32_t, DecodedFrame> frames;  ///< depth-coded frames not back-projected
        double bytes = 0.0;                            ///< of the frames' buffers
        std::map<std::uint32_t, std::vector<std::uint8_t>> messages;  ///< with keep_messages
    };
    /// A frame that came before its camera's clock was known (MergeClock::kMerger).
    struct Held {
        DecodedFrame decoded;
        double decode_ms = 0.0;
        double skew_ms = 0.0;
        std::vector<std::uint8_t> message;  ///< with keep_messages
    };
    std::vector<MergedInstant> File(DecodedFrame&& decoded, double decode_ms,
                                    const std::pair<const std::uint8_t*, std::size_t>& message,
                                    std::int64_t now_ns);
    /// Files a frame into its instant on the merger's clock: the sender's shifted by `shift`
    /// periods.
    std::vector<MergedInstant> FileShifted(DecodedFrame&& decoded, double decode_ms,
                                           const std::pair<const std::uint8_t*, std::size_t>& message,
                                           double skew_ms, std::int64_t shift, std::int64_t now_ns);
    std::vector<MergedInstant> MakeRoom(double bytes, bool new_instant, std::int64_t now_ns);
    DecodedFrame TakeSpare();
    void GiveBack(DecodedFrame&& frame);
    std::vector<MergedInstant> ReleaseUpTo(std::uint64_t sequence, std::int64_t now_ns,
                                           bool mark_absent);
    MergedInstant Release(std::uint64_t sequence, Pending& pending, std::int64_t now_ns,
                          bool mark_absent);
    bool IsComplete(const Pending& pending) const;
    CameraStats& StatsOf(std::uint32_t camera);
    std::optional<std::int64_t> ClockShift(std::uint32_t camera, double skew_ms, bool caught_up);
    void Note(std::string event);
    void RecordLatency(double ms);

    MergerParams params_;
    MergerReport report_;
    std::map<std::uint64_t, Pending> pending_;
    double pending_bytes_ = 0.0;
    std::set<std::uint32_t> absent_;
    std::map<std::uint32_t, std::uint64_t> finished_;  ///< camera → instant of its last frame
    std::map<std::uint32_t, std::uint64_t> first_instant_;  ///< camera → its earliest filed instant
    bool released_any_ = false;
    std::uint64_t released_up_to_ = 0;  ///< frames of instants <= this are late
    /// MergeClock::kMerger: each camera's latest skews, ms, oldest first (ClockShift).
    std::map<std::uint32_t, std::vector<double>> recent_skews_ms_;
    std::map<std::uint32_t, std::vector<Held>> held_;  ///< MergeClock::kMerger, arrival order
    std::vector<DecodedFrame> spare_frames_;  ///< decode buffers of released frames
    std::vector<std::vector<Eigen::Vector3f>> spare_clouds_;  ///< recycled instants' clouds
    std::uint64_t latency_rng_ = 0x9e3779b97f4a7c15;  ///< the latency sample's (seeded: repeatable)
};

/// A merger on a ZeroMQ PULL socket.
/// Where senders' frames come in (RunMerger, and RunRecorder recording the cameras directly):
/// the bound address, its limits and its security.
struct FrameIngestParams {
    std::string bind = "tcp://127.0.0.1:5555";  ///< address to bind (tcp://host:*, ipc:// work too)
    /// Called with the bound endpoint (resolves a `*` port) before the first receive.
    std::function<void(const std::string&)> on_bound;
    /// Larger messages are never received: ZeroMQ drops the connection that sends one before
    /// allocating it, bytes (> 0). The receive memory is at most receive_queue ×
    /// max_message_bytes per connected peer.
    std::size_t max_message_bytes = 16u << 20;
    /// Messages ZeroMQ queues per connected peer before the peer has to wait (>= 1).
    int receive_queue = 64;
    /// CURVE (ZeroMQ's authenticated encryption, libsodium): this end's Z85 secret key (40
    /// characters, CurveKeyPair). Empty = plain TCP, anyone may send.
    std::string curve_secret_key;
    /// With CURVE: the Z85 public keys of the senders allowed; a peer with another key is refused
    /// at the handshake and counted (MergerReport::rejected_peers). Empty = any peer that knows
    /// this end's public key.
    std::vector<std::string> curve_allowed_keys;
};

struct MergerRunParams : FrameIngestParams {
    MergerParams merge;       ///< the merge rule
    double duration_s = 0.0;  ///< stop after this long (0 = no limit)
    /// Stop after this long without any message once something was received (> 0).
    double idle_s = 2.0;
};

/// A CURVE key pair, Z85 (40 characters each).
struct CurveKeyPair {
    std::string public_key;
    std::string secret_key;
};

/// A fresh key pair (zmq_curve_keypair). Throws IoError when libzmq was built without CURVE.
CurveKeyPair MakeCurveKeyPair();

/// The public key of a Z85 secret key. Throws ConfigError when `secret_key` is not 40 Z85
/// characters.
std::string CurvePublicKey(const std::string& secret_key);

/// Receives until every camera has sent its last frame, the duration or idle time has passed
/// or `stop` is set, calling `on_release` for every instant; never blocks more than 50 ms
/// without checking. Throws IoError when the address cannot be bound.
MergerReport RunMerger(const MergerRunParams& params,
                       const std::function<void(const MergedInstant&)>& on_release,
                       const std::atomic<bool>* stop = nullptr);

/// What a sender does when its processing overran and capture periods went by without a frame.
enum class BehindPolicy {
    /// Skip them: those instants lack this camera and the merger releases them partial.
    kSkip,
    /// Send the latest missed ones (SenderParams::max_catch_up) at once, each at half the
    /// resolution each way (every other pixel of every other row: a quarter of the points and
    /// about a quarter of the work) and marked reduced; their instants can still complete.
    kCatchUpReduced,
};

/// A sender process's work: one camera.
struct SenderParams {
    std::string connect = "tcp://127.0.0.1:5555";  ///< merger address
    std::uint32_t camera_id = 0;                    ///< id stamped on its frames
    double fps = 30.0;          ///< acquisition rate (> 0); instants are system-clock periods
    std::uint64_t frames = 300;  ///< frames to acquire (> 0)
    /// No capture before this time, ns since the Unix epoch (0: start now). Cameras of a rig
    /// given the same start agree on their first instant even when they were launched apart.
    std::int64_t start_ns = 0;
    std::vector<FrameFilterParams> filters;  ///< applied in order
    /// Runs the filters; empty: FilterFrame (FilterFrameWithPcl for PCL's, `stream send --pcl`).
    FrameFilterFunction filter_function;
    CodecParams codec;                                            ///< compression
    Eigen::Isometry3f pose = Eigen::Isometry3f::Identity();       ///< camera → common frame
    int send_queue = 4;  ///< ZeroMQ send high-water mark, frames; a full queue drops the frame
    BehindPolicy behind = BehindPolicy::kSkip;  ///< missed capture periods
    /// kCatchUpReduced: missed periods caught up per overrun at most (>= 1); older ones are
    /// skipped, their instants being about to time out at the merger anyway.
    std::uint64_t max_catch_up = 3;
    /// Fault injection: this sender's clock runs this far ahead of the system clock, ms, as
    /// another host's would (its instants and capture times shift with it).
    double clock_offset_ms = 0.0;
    /// Fault injection: after this many frames, stop acquiring for `stall_s` (0 = never).
    std::uint64_t stall_after = 0;
    double stall_s = 0.0;  ///< length of the stall, s
    /// CURVE: the merger's Z85 public key; empty = plain TCP. Needs `curve_secret_key` too.
    std::string curve_server_key;
    /// CURVE: this sender's Z85 secret key (its public key is derived from it).
    std::string curve_secret_key;

    /// Throws ConfigError `stream.send: ...`.
    void Validate() const;
};

/// What a sender did.
struct SenderReport {
    std::uint64_t acquired = 0;  ///< frames acquired
    std::uint64_t sent = 0;      ///< frames handed to ZeroMQ
    std::uint64_t dropped = 0;   ///< frames dropped because the send queue was full
    std::uint64_t missed_periods = 0;  ///< capture periods skipped because processing overran
    /// Missed capture periods sent anyway at reduced density (BehindPolicy::kCatchUpReduced);
    /// not counted in missed_periods.
    std::uint64_t caught_up = 0;
    /// Capture periods between SenderParams::start_ns and the sender's first instant (it was
    /// ready only after its rig's start).
    std::uint64_t late_start_periods = 0;
    /// A live camera's frames taken in a period that already had one (the camera runs faster
    /// than SenderParams::fps): not sent.
    std::uint64_t surplus = 0;
    std::uint64_t bytes = 0;     ///< message bytes sent
    double filter_s = 0.0;       ///< total filter time
    double encode_s = 0.0;       ///< total encode time
};

/// Acquires `frames` frames at `fps` (cycling through `source`, a replayed camera), filters,
/// encodes and sends each without ever blocking on the network. Capture instants are the
/// system-clock periods; a frame that overruns its period skips to the next period start (no
/// burst to catch up; counted in missed_periods). Source frames on the mm depth grid
/// (BackProject of a depth image) are replayed as depth images: z pass-through filters and the
/// depth codecs then run on the 16-bit depth directly, with the same result as on the points. Throws ConfigError on invalid
/// params, InputError when `source` is empty.
SenderReport RunSender(const SenderParams& params, const std::vector<Frame>& source,
                       const std::atomic<bool>* stop = nullptr);

/// RunSender with a live camera: sends each of `camera`'s frames as it comes, up to
/// `params.frames`, as the instant whose period start is nearest its capture time (the device's
/// frame clock is its own: a frame a little before a period's start belongs to that period), or
/// as the instant after the previous frame's when within 3/4 period of it (a camera running
/// half a period off the periods' starts keeps one instant per frame through its jitter).
/// A second frame for an instant is not sent (SenderReport::surplus); periods without a frame
/// are counted in missed_periods (a live camera cannot catch up: `behind` is for replays only);
/// frames before `start_ns` are skipped. Depth images go out as depth when every filter is a z
/// pass-through and the codec a depth codec, back-projected by the camera's intrinsics
/// otherwise. Ends early when the camera has no more frames.
SenderReport RunSender(const SenderParams& params, DepthCamera& camera,
                       const std::atomic<bool>* stop = nullptr);

/// Nanoseconds since the Unix epoch on the system clock (shared by all processes of a host).
std::int64_t NowNs();

}  // namespace pipewall
