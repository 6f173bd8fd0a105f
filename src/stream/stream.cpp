#include "pipewall/stream/stream.h"

#include <tbb/parallel_for.h>
#include <zmq.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "stream/detail/frame_server.h"
#include "stream/detail/merge_transform.h"
#include "stream/detail/zmq_client.h"
#include "pipewall/error.h"
#include "pipewall/stream/depth_camera.h"
#include "pipewall/stream/reduced_frame.h"

namespace pipewall {

namespace {

std::vector<std::uint32_t> Sorted(std::vector<std::uint32_t> ids) {
    std::sort(ids.begin(), ids.end());
    return ids;
}

// In double: a frame's capture time is the sender's word, and int64 differences of two such
// could overflow.
double MsBetween(std::int64_t from_ns, std::int64_t to_ns) {
    return (double(to_ns) - double(from_ns)) * 1e-6;
}

// Instant s of a rig at `fps` is the system-clock period starting at s × this, ns: senders stamp
// it and the merger checks it against its clock with the same rounding.
std::int64_t InstantPeriodNs(double fps) { return static_cast<std::int64_t>(std::llround(1e9 / fps)); }

}  // namespace

namespace detail {

void WriteTransformed(const DecodedFrame& decoded, Eigen::Vector3f* out) {
    const Frame& frame = decoded.frame;
    if (decoded.depth.depth_mm.empty()) {
        for (const auto& p : frame.points) {
            if (p.allFinite()) *out++ = frame.pose * p;
        }
        return;
    }
    const CameraIntrinsics& k = frame.intrinsics;
    const Eigen::Matrix3f rotation = frame.pose.linear();
    const Eigen::Vector3f translation = frame.pose.translation();
    const float inverse_fx = static_cast<float>(1.0 / k.fx);
    const float inverse_fy = static_cast<float>(1.0 / k.fy);
    const int width = decoded.depth.width;
    std::vector<Eigen::Vector3f> column_term(width);
    for (int u = 0; u < width; ++u) {
        column_term[u] = rotation.col(0) * ((float(u) - float(k.cx)) * inverse_fx);
    }
    const std::uint16_t* codes = decoded.depth.depth_mm.data();
    const float step = decoded.depth_step;
    for (int v = 0; v < decoded.depth.height; ++v) {
        const float ray_y = (float(v) - float(k.cy)) * inverse_fy;
        const Eigen::Vector3f row_term = rotation.col(1) * ray_y + rotation.col(2);
        const std::uint16_t* row = codes + std::size_t(v) * width;
        for (int u = 0; u < width; ++u) {
            if (row[u] == 0) continue;
            const float z = float(row[u]) * step;
            *out++ = (column_term[u] + row_term) * z + translation;
        }
    }
}

}  // namespace detail

std::int64_t NowNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
}

const char* MergeClockName(MergeClock clock) {
    return clock == MergeClock::kSender ? "sender" : "merger";
}

void MergerParams::Validate() const {
    if (cameras.empty()) throw ConfigError("stream.merge: cameras must not be empty, got none");
    std::vector<std::uint32_t> ids = Sorted(cameras);
    if (std::adjacent_find(ids.begin(), ids.end()) != ids.end()) {
        throw ConfigError("stream.merge: camera ids must be distinct, got a duplicate");
    }
    const auto positive = [](const char* key, double value) {
        if (value > 0.0 && std::isfinite(value)) return;
        std::ostringstream message;
        message << "stream.merge: " << key << " must be > 0, got " << value;
        throw ConfigError(message.str());
    };
    positive("timeout_ms", timeout_ms);
    positive("fps", fps);
    positive("max_skew_ms", max_skew_ms);
    positive("max_pending_bytes", max_pending_bytes);
    if (max_pending_instants < 1) {
        throw ConfigError("stream.merge: max_pending_instants must be >= 1, got 0");
    }
    if (latency_samples < 1) {
        throw ConfigError("stream.merge: latency_samples must be >= 1, got 0");
    }
}

double MergerReport::LatencyPercentile(double p) const {
    if (latency_ms.empty()) return std::numeric_limits<double>::quiet_NaN();
    if (p >= 100.0) return latency_max_ms;
    std::vector<double> sorted = latency_ms;
    std::sort(sorted.begin(), sorted.end());
    const std::size_t rank = static_cast<std::size_t>(std::ceil(p / 100.0 * sorted.size()));
    return sorted[std::clamp<std::size_t>(rank, 1, sorted.size()) - 1];
}

double CameraStats::Fps() const {
    if (received < 2 || last_capture_ns <= first_capture_ns) return 0.0;
    return (received - 1) * 1e9 / (double(last_capture_ns) - double(first_capture_ns));
}

Merger::Merger(MergerParams params) : params_(std::move(params)) {
    params_.Validate();
    for (std::uint32_t id : params_.cameras) {
        CameraStats stats;
        stats.camera_id = id;
        report_.cameras.push_back(stats);
    }
}

CameraStats& Merger::StatsOf(std::uint32_t camera) {
    for (auto& stats : report_.cameras) {
        if (stats.camera_id == camera) return stats;
    }
    throw InputError("stream.merge: unknown camera, got " + std::to_string(camera));
}

std::optional<std::int64_t> Merger::ClockShift(std::uint32_t camera, double skew_ms,
                                               bool caught_up) {
    // A skew is the clock offset minus the frame's delay (queueing, transport), so the least
    // delayed frames tell the offset best: the second largest skew of the last 5 s
    // (at 30 fps; a queue that builds up under load must not pass for a clock that slows), which
    // one far-future frame does not move. Known from the third frame on; it changes only when
    // the estimate leaves it by 3/4 period, so that a delay jitter around half a period does not
    // make it flap. A caught-up frame is stamped with the period it missed, so its delay holds
    // the sender's lateness: a sender that starts late sends those first, and three of them
    // would set the estimate periods off; they are filed by the estimate, not measured.
    constexpr std::size_t kWindow = 150;
    std::vector<double>& recent = recent_skews_ms_[camera];
    CameraStats& stats = StatsOf(camera);
    if (!caught_up) {
        if (recent.size() == kWindow) recent.erase(recent.begin());
        recent.push_back(skew_ms);
    }
    if (recent.size() < 3) return std::nullopt;
    if (caught_up) return stats.clock_shift_periods;
    std::vector<double> sorted = recent;
    std::nth_element(sorted.begin(), sorted.end() - 2, sorted.end());
    const double periods = sorted[sorted.size() - 2] / (double(InstantPeriodNs(params_.fps)) * 1e-6);
    if (std::abs(periods - double(stats.clock_shift_periods)) <= 0.75) {
        return stats.clock_shift_periods;
    }
    const auto shift = static_cast<std::int64_t>(std::llround(periods));
    Note("camera " + std::to_string(camera) + " clock " + std::to_string(shift) +
         " periods off the merger's: its instants shifted by as many");
    stats.clock_shift_periods = shift;
    return shift;
}

void Merger::RecordLatency(double ms) {
    ++report_.latency_count;
    report_.latency_max_ms = report_.latency_count == 1 ? ms : std::max(report_.latency_max_ms, ms);
    std::vector<double>& kept = report_.latency_ms;
    if (kept.size() < params_.latency_samples) {
        kept.push_back(ms);
        return;
    }
    // Reservoir sampling (Vitter's algorithm R): the n-th value replaces a kept one with
    // probability samples / n, which keeps every value seen equally likely to be kept.
    latency_rng_ ^= latency_rng_ << 13;  // xorshift64
    latency_rng_ ^= latency_rng_ >> 7;
    latency_rng_ ^= latency_rng_ << 17;
    const std::uint64_t slot = latency_rng_ % report_.latency_count;
    if (slot < kept.size()) kept[slot] = ms;
}

void Merger::Note(std::string event) {
    if (report_.events.size() < kMaxEventsKept) {
        report_.events.push_back(std::move(event));
    } else {
        ++report_.events_not_kept;
    }
}

bool Merger::IsComplete(const Pending& pending) const {
    for (std::uint32_t id : params_.cameras) {
        if (!absent_.count(id) && !pending.frames.count(id)) return false;
    }
    return true;
}

std::vector<MergedInstant> Merger::Accept(const std::uint8_t* data, std::size_t size,
                                          std::int64_t now_ns) {
    return AcceptAll({{data, size}}, now_ns);
}

std::vector<MergedInstant> Merger::AcceptAll(
    const std::vector<std::pair<const std::uint8_t*, std::size_t>>& messages,
    std::int64_t now_ns) {
    const std::size_t n = messages.size();
    std::vector<DecodedFrame> decoded(n);
    for (auto& frame : decoded) frame = TakeSpare();
    std::vector<char> ok(n, 0);
    std::vector<double> decode_ms(n, 0.0);
    std::vector<char> out_of_memory(n, 0);
    const auto decode = [&](std::size_t i) {
        const auto start = std::chrono::steady_clock::now();
        try {
            DecodeFrame(messages[i].first, messages[i].second, decoded[i], false);
            ok[i] = 1;
        } catch (const IoError&) {
        } catch (const std::bad_alloc&) {
            // One message's failure, not the merger's: the others of the batch still merge.
            out_of_memory[i] = 1;
            decoded[i] = DecodedFrame{};
        }
        decode_ms[i] = std::chrono::duration<double, std::milli>(
                           std::chrono::steady_clock::now() - start)
                           .count();
    };
    if (n == 1) {
        decode(0);
    } else {
        tbb::parallel_for(std::size_t(0), n, decode);
    }
    std::vector<MergedInstant> released;
    for (std::size_t i = 0; i < n; ++i) {
        if (!ok[i]) {
            ++(out_of_memory[i] ? report_.out_of_memory : report_.malformed);
            GiveBack(std::move(decoded[i]));
            continue;
        }
        try {
            for (auto& instant : File(std::move(decoded[i]), decode_ms[i], messages[i], now_ns)) {
                released.push_back(std::move(instant));
            }
        } catch (const std::bad_alloc&) {
            ++report_.out_of_memory;
        }
    }
    return released;
}

std::vector<MergedInstant> Merger::File(
    DecodedFrame&& decoded, double decode_ms,
    const std::pair<const std::uint8_t*, std::size_t>& message, std::int64_t now_ns) {
    const std::uint32_t camera = decoded.frame.camera_id;
    if (std::find(params_.cameras.begin(), params_.cameras.end(), camera) ==
        params_.cameras.end()) {
        ++report_.unknown_camera;
        GiveBack(std::move(decoded));
        return {};
    }
    CameraStats& stats = StatsOf(camera);
    const std::uint64_t sequence = decoded.frame.sequence;
    const std::int64_t period_ns = InstantPeriodNs(params_.fps);
    // No sender stamps a time past 2^62 ns (the year 2116) or before the epoch; refused before
    // the clock shift's int64 arithmetic on them could overflow (found by fuzzing).
    constexpr std::int64_t kLatestStampNs = std::int64_t(1) << 62;
    if (decoded.frame.capture_ns < 0 || decoded.frame.capture_ns >= kLatestStampNs ||
        sequence >= std::uint64_t(kLatestStampNs / period_ns)) {
        ++stats.skewed;
        GiveBack(std::move(decoded));
        return {};
    }
    const double skew_ms = (double(sequence) * double(period_ns) - double(now_ns)) * 1e-6;
    if (params_.clock == MergeClock::kSender) {
        return FileShifted(std::move(decoded), decode_ms, message, skew_ms, 0, now_ns);
    }
    // The sender's clock at capture less the merger's at capture (arrival less the filter and
    // encode time the sender reports): its offset less only the transport delay. The instant
    // start would also count the sender's processing as offset, and a camera whose clock is
    // 0.35 period behind came out 2 periods behind instead of the nearest 1 (netns benchmark).
    const double clock_skew_ms =
        (double(decoded.frame.capture_ns) - double(now_ns)) * 1e-6 +
        (double(decoded.stamp.filter_us) + double(decoded.encode_us)) * 1e-3;
    const std::optional<std::int64_t> estimated =
        ClockShift(camera, clock_skew_ms, decoded.stamp.reduced);
    std::vector<Held>& held = held_[camera];
    if (!estimated) {
        if (held.size() == kMaxHeldBeforeClock) {
            ++stats.skewed;
            GiveBack(std::move(decoded));
        } else {
            std::vector<std::uint8_t> kept;
            if (params_.keep_messages) kept.assign(message.first, message.first + message.second);
            held.push_back({std::move(decoded), decode_ms, skew_ms, std::move(kept)});
        }
        return {};
    }
    std::vector<MergedInstant> released;
    for (Held& frame : held) {
        for (auto& instant : FileShifted(std::move(frame.decoded), frame.decode_ms,
                                         {frame.message.data(), frame.message.size()},
                                         frame.skew_ms, *estimated, now_ns)) {
            released.push_back(std::move(instant));
        }
    }
    held.clear();
    for (auto& instant :
         FileShifted(std::move(decoded), decode_ms, message, skew_ms, *estimated, now_ns)) {
        released.push_back(std::move(instant));
    }
    return released;
}

std::vector<MergedInstant> Merger::FileShifted(
    DecodedFrame&& decoded, double decode_ms,
    const std::pair<const std::uint8_t*, std::size_t>& message, double skew_ms,
    std::int64_t shift, std::int64_t now_ns) {
    const std::uint32_t camera = decoded.frame.camera_id;
    CameraStats& stats = StatsOf(camera);
    const std::int64_t period_ns = InstantPeriodNs(params_.fps);
    if (shift > 0 && std::uint64_t(shift) > decoded.frame.sequence) {
        ++stats.skewed;  // an instant before the epoch on the merger's clock
        GiveBack(std::move(decoded));
        return {};
    }
    const std::uint64_t sequence = std::uint64_t(std::int64_t(decoded.frame.sequence) - shift);
    decoded.frame.sequence = sequence;
    decoded.frame.capture_ns -= shift * period_ns;
    const double merger_skew_ms = skew_ms - double(shift) * double(period_ns) * 1e-6;
    // Checked before the frame's counters count: a frame from the far future says nothing true.
    if (merger_skew_ms > params_.max_skew_ms) {
        ++stats.skewed;
        GiveBack(std::move(decoded));
        return {};
    }
    stats.skew_ms = skew_ms;
    const double bytes = double(decoded.frame.points.size()) * sizeof(Eigen::Vector3f) +
                         double(decoded.depth.depth_mm.size()) * sizeof(std::uint16_t) +
                         (params_.keep_messages ? double(message.second) : 0.0);
    if (bytes > params_.max_pending_bytes) {
        ++report_.oversized;
        GiveBack(std::move(decoded));
        return {};
    }
    if (stats.first_attempted == 0) stats.first_attempted = decoded.stamp.frames_attempted;
    stats.last_attempted = std::max(stats.last_attempted, decoded.stamp.frames_attempted);
    if (decoded.stamp.last) finished_[camera] = sequence;
    if (absent_.erase(camera)) {
        Note("camera " + std::to_string(camera) + " back at instant " + std::to_string(sequence));
    }
    if (released_any_ && sequence <= released_up_to_) {
        ++stats.late;
        GiveBack(std::move(decoded));
        return {};
    }
    const auto existing = pending_.find(sequence);
    if (existing != pending_.end() && existing->second.frames.count(camera)) {
        ++stats.late;  // a duplicate of an instant already filed
        GiveBack(std::move(decoded));
        return {};
    }
    std::vector<MergedInstant> released = MakeRoom(bytes, existing == pending_.end(), now_ns);
    if (released_any_ && sequence <= released_up_to_) {
        ++stats.late;  // its own instant was among those released to make room
        GiveBack(std::move(decoded));
        return released;
    }
    Pending& pending = pending_[sequence];
    if (pending.frames.empty()) pending.first_arrival_ns = now_ns;
    pending.bytes += bytes;
    pending_bytes_ += bytes;
    report_.peak_pending_bytes = std::max(report_.peak_pending_bytes, pending_bytes_);
    ++stats.received;
    const auto [first, inserted] = first_instant_.emplace(camera, sequence);
    if (!inserted) first->second = std::min(first->second, sequence);
    stats.reduced += decoded.stamp.reduced;
    const std::int64_t capture = decoded.frame.capture_ns;
    if (stats.received == 1 || capture < stats.first_capture_ns) stats.first_capture_ns = capture;
    stats.last_capture_ns = std::max(stats.last_capture_ns, capture);
    stats.bytes += decoded.message_bytes;
    stats.filter_ms += decoded.stamp.filter_us * 1e-3;
    stats.encode_ms += decoded.encode_us * 1e-3;
    stats.decode_ms += decode_ms;
    pending.frames.emplace(camera, std::move(decoded));
    if (params_.keep_messages) {
        pending.messages[camera].assign(message.first, message.first + message.second);
    }
    if (!IsComplete(pending)) return released;
    for (auto& instant : ReleaseUpTo(sequence, now_ns, false)) released.push_back(std::move(instant));
    return released;
}

std::vector<MergedInstant> Merger::MakeRoom(double bytes, bool new_instant, std::int64_t now_ns) {
    std::vector<MergedInstant> released;
    while (!pending_.empty() &&
           (pending_bytes_ + bytes > params_.max_pending_bytes ||
            (new_instant && pending_.size() >= params_.max_pending_instants))) {
        ++report_.forced_releases;
        for (auto& instant : ReleaseUpTo(pending_.begin()->first, now_ns, false)) {
            released.push_back(std::move(instant));
        }
    }
    return released;
}

std::vector<MergedInstant> Merger::ReleaseUpTo(std::uint64_t sequence, std::int64_t now_ns,
                                               bool mark_absent) {
    std::vector<MergedInstant> released;
    while (!pending_.empty() && pending_.begin()->first <= sequence) {
        auto node = pending_.extract(pending_.begin());
        pending_bytes_ -= node.mapped().bytes;
        try {
            released.push_back(Release(node.key(), node.mapped(), now_ns, mark_absent));
        } catch (const std::bad_alloc&) {
            // The instant's cloud did not fit: it is lost, the merger and the next ones are not.
            ++report_.out_of_memory;
            released_any_ = true;
            released_up_to_ = std::max(released_up_to_, node.key());
        }
    }
    return released;
}

MergedInstant Merger::Release(std::uint64_t sequence, Pending& pending, std::int64_t now_ns,
                              bool mark_absent) {
    const auto start = std::chrono::steady_clock::now();
    MergedInstant instant;
    instant.sequence = sequence;
    std::vector<const DecodedFrame*> frames;
    std::vector<std::size_t> offsets = {0};
    std::size_t pixels = 0;
    for (const auto& [camera, decoded] : pending.frames) {
        instant.cameras_present.push_back(camera);
        instant.camera_points.push_back(decoded.valid_points);
        instant.reduced = instant.reduced || decoded.stamp.reduced;
        frames.push_back(&decoded);
        offsets.push_back(offsets.back() + decoded.valid_points);
        pixels += decoded.frame.organized ? decoded.frame.points.size() +
                                                decoded.depth.depth_mm.size()
                                          : decoded.valid_points;
        StatsOf(camera).points += decoded.valid_points;
    }
    if (!spare_clouds_.empty()) {
        instant.cloud.points = std::move(spare_clouds_.back());
        spare_clouds_.pop_back();
        instant.cloud.points.clear();
    }
    // Room for every pixel, so that a recycled cloud fits the next instant whatever its count.
    instant.cloud.points.reserve(pixels);
    instant.cloud.points.resize(offsets.back());
    Eigen::Vector3f* cloud = instant.cloud.points.data();
    // One task per camera: the frames write disjoint slices.
    tbb::parallel_for(std::size_t(0), frames.size(), [&](std::size_t i) {
        detail::WriteTransformed(*frames[i], cloud + offsets[i]);
    });
    const std::int64_t assemble_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                         std::chrono::steady_clock::now() - start)
                                         .count();
    instant.release_ns = now_ns + assemble_ns;
    report_.assemble_ms += assemble_ns * 1e-6;
    for (auto& [camera, decoded] : pending.frames) {
        RecordLatency(MsBetween(decoded.frame.capture_ns, instant.release_ns));
        GiveBack(std::move(decoded));
    }
    bool at_ends = true;
    for (std::uint32_t id : Sorted(params_.cameras)) {
        if (pending.frames.count(id)) continue;
        instant.cameras_missing.push_back(id);
        const auto finished = finished_.find(id);
        const auto first = first_instant_.find(id);
        at_ends = at_ends && (first == first_instant_.end() || first->second > sequence ||
                              (finished != finished_.end() && finished->second < sequence));
        if (mark_absent && absent_.insert(id).second) {
            Note("camera " + std::to_string(id) + " missing from instant " +
                 std::to_string(sequence) + ", no longer waited for");
        }
    }
    for (auto& [camera, message] : pending.messages) instant.messages.push_back(std::move(message));
    instant.complete = instant.cameras_missing.empty();
    ++(instant.complete ? report_.instants_complete : report_.instants_partial);
    report_.instants_partial_at_ends += !instant.complete && at_ends;
    report_.instants_reduced += instant.complete && instant.reduced;
    released_any_ = true;
    released_up_to_ = std::max(released_up_to_, sequence);
    return instant;
}

std::vector<MergedInstant> Merger::Poll(std::int64_t now_ns) {
    const std::int64_t timeout_ns = static_cast<std::int64_t>(params_.timeout_ms * 1e6);
    std::uint64_t expired = 0;
    bool any = false;
    for (const auto& [sequence, pending] : pending_) {
        if (now_ns - pending.first_arrival_ns >= timeout_ns) {
            expired = sequence;
            any = true;
        }
    }
    if (!any) return {};
    return ReleaseUpTo(expired, now_ns, true);
}

std::vector<MergedInstant> Merger::Flush(std::int64_t now_ns) {
    for (auto& [camera, held] : held_) {
        StatsOf(camera).skewed += held.size();  // their camera's clock never became known
        held.clear();
    }
    if (pending_.empty()) return {};
    return ReleaseUpTo(pending_.rbegin()->first, now_ns, false);
}

std::int64_t Merger::NextDeadline() const {
    std::int64_t deadline = std::numeric_limits<std::int64_t>::max();
    const std::int64_t timeout_ns = static_cast<std::int64_t>(params_.timeout_ms * 1e6);
    for (const auto& [sequence, pending] : pending_) {
        deadline = std::min(deadline, pending.first_arrival_ns + timeout_ns);
    }
    return deadline;
}

DecodedFrame Merger::TakeSpare() {
    if (spare_frames_.empty()) return {};
    DecodedFrame spare = std::move(spare_frames_.back());
    spare_frames_.pop_back();
    return spare;
}

void Merger::GiveBack(DecodedFrame&& frame) {
    // Enough for the instants in flight; beyond that memory goes back to the allocator.
    if (spare_frames_.size() < 4 * params_.cameras.size()) {
        spare_frames_.push_back(std::move(frame));
    }
}

void Merger::Recycle(MergedInstant&& instant) {
    // Two: an instant released by timeout often comes with the next one.
    if (spare_clouds_.size() < 2) spare_clouds_.push_back(std::move(instant.cloud.points));
}

bool Merger::AllFinished() const { return finished_.size() == params_.cameras.size(); }

CurveKeyPair MakeCurveKeyPair() {
    char public_key[41], secret_key[41];
    if (zmq_curve_keypair(public_key, secret_key) != 0) {
        throw IoError(std::string("stream: cannot make a CURVE key pair, got ") +
                      zmq_strerror(zmq_errno()));
    }
    return {public_key, secret_key};
}

std::string CurvePublicKey(const std::string& secret_key) {
    detail::CheckCurveKey(secret_key, "stream: curve secret key");
    char public_key[41];
    if (zmq_curve_public(public_key, secret_key.c_str()) != 0) {
        throw IoError(std::string("stream: cannot derive a CURVE public key, got ") +
                      zmq_strerror(zmq_errno()));
    }
    return public_key;
}

MergerReport RunMerger(const MergerRunParams& params,
                       const std::function<void(const MergedInstant&)>& on_release,
                       const std::atomic<bool>* stop) {
    if (!(params.idle_s > 0.0)) {
        throw ConfigError("stream.merge: idle_s must be > 0, got " + std::to_string(params.idle_s));
    }
    Merger merger(params.merge);
    detail::FrameServer server(params, "stream.merge");
    const auto deliver = [&](std::vector<MergedInstant> instants) {
        for (auto& instant : instants) {
            if (on_release) on_release(instant);
            merger.Recycle(std::move(instant));
        }
    };
    const std::int64_t start_ns = NowNs();
    std::int64_t last_message_ns = 0;
    // Reused every round: a drain fills up to a round of frames per camera.
    std::vector<zmq::message_t> messages(2 * params.merge.cameras.size());
    while (!(stop && stop->load())) {
        const std::int64_t now = NowNs();
        if (params.duration_s > 0.0 && now - start_ns >= params.duration_s * 1e9) break;
        if (last_message_ns != 0 && now - last_message_ns >= params.idle_s * 1e9) break;
        if (merger.AllFinished()) break;
        const std::int64_t deadline = merger.NextDeadline();
        const long wait_ms = std::clamp<std::int64_t>((deadline - now) / 1'000'000 + 1, 0, 50);
        server.Wait(std::chrono::milliseconds(wait_ms));
        // Drain what is queued and decode it concurrently.
        const std::size_t received = server.Drain(messages);
        if (received > 0) {
            last_message_ns = NowNs();
            std::vector<std::pair<const std::uint8_t*, std::size_t>> views;
            for (std::size_t i = 0; i < received; ++i) {
                views.emplace_back(static_cast<const std::uint8_t*>(messages[i].data()),
                                   messages[i].size());
            }
            deliver(merger.AcceptAll(views, last_message_ns));
        }
        deliver(merger.Poll(NowNs()));
    }
    deliver(merger.Flush(NowNs()));
    MergerReport report = merger.report();
    report.rejected_peers = server.RejectedPeers();
    for (auto& stats : report.cameras) {
        const std::uint64_t attempted =
            stats.last_attempted == 0 ? 0 : stats.last_attempted - stats.first_attempted + 1;
        stats.dropped = attempted > stats.received ? attempted - stats.received : 0;
    }
    report.seconds = (NowNs() - start_ns) * 1e-9;
    return report;
}

void SenderParams::Validate() const {
    const auto fail = [](const char* what, double value) {
        std::ostringstream message;
        message << "stream.send: " << what << ", got " << value;
        throw ConfigError(message.str());
    };
    if (!(fps > 0.0) || !std::isfinite(fps)) fail("fps must be > 0", fps);
    if (frames == 0) fail("frames must be > 0", 0);
    if (send_queue < 1) fail("send_queue must be >= 1", send_queue);
    if (!(stall_s >= 0.0)) fail("stall_s must be >= 0", stall_s);
    if (max_catch_up < 1) fail("max_catch_up must be >= 1", 0);
    if (!std::isfinite(clock_offset_ms) || std::abs(clock_offset_ms) > 1e9) {
        fail("clock_offset_ms must be finite and within 1e9", clock_offset_ms);
    }
    if (curve_server_key.empty() != curve_secret_key.empty()) {
        throw ConfigError("stream.send: CURVE needs both curve_server_key and curve_secret_key, "
                          "got one");
    }
    if (!curve_server_key.empty()) {
        detail::CheckCurveKey(curve_server_key, "stream.send: curve_server_key");
        detail::CheckCurveKey(curve_secret_key, "stream.send: curve_secret_key");
    }
    codec.Validate();
}

namespace {

// True when the frame is exactly BackProject of its own depth image, i.e. a depth camera's frame.
bool OnDepthGrid(const Frame& frame) {
    if (!frame.organized || frame.points.empty()) return false;
    const Frame projected = BackProject(ToDepthImage(frame), frame.intrinsics);
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        const bool finite = frame.points[i].allFinite();
        if (finite != projected.points[i].allFinite()) return false;
        if (finite && frame.points[i] != projected.points[i]) return false;
    }
    return true;
}

// Whether depth images can go out as depth: every filter is a z pass-through (a pixel's z is its
// depth exactly, so the depth path gives FilterFrame's result) and the codec a depth codec.
bool SendsDepth(const SenderParams& params) {
    if (params.codec.codec == FrameCodec::kPointsZstd) return false;
    for (const auto& filter : params.filters) {
        const auto* pass = std::get_if<PassThroughParams>(&filter);
        if (!pass || pass->field != PassThroughField::kZ) return false;
    }
    return true;
}

// The source as depth images when every frame is on the depth grid and SendsDepth; empty
// otherwise.
std::vector<DepthImage> DepthSource(const SenderParams& params, const std::vector<Frame>& source) {
    if (!SendsDepth(params)) return {};
    std::vector<DepthImage> depths;
    for (const auto& frame : source) {
        if (!OnDepthGrid(frame)) return {};
        depths.push_back(ToDepthImage(frame));
    }
    return depths;
}

// The z pass-throughs of FilterFrame on a depth image, from `in` into `out`.
void PassDepth(const DepthImage& in, const Frame& header,
               const std::vector<FrameFilterParams>& filters, DepthImage& out) {
    out.width = in.width;
    out.height = in.height;
    out.depth_mm.resize(in.depth_mm.size());
    const std::uint16_t* from = in.depth_mm.data();
    for (const auto& filter : filters) {
        const auto& pass = std::get<PassThroughParams>(filter);
        std::size_t valid = 0;
        for (std::size_t i = 0; i < out.depth_mm.size(); ++i) {
            const std::uint16_t d = from[i];
            valid += d != 0;
            out.depth_mm[i] = d != 0 && PassThroughKeeps(pass, d) ? d : 0;
        }
        if (valid == 0) {
            // FilterFrame's error for a frame without points.
            FilterFrame(BackProject(out, header.intrinsics), filter);
        }
        from = out.depth_mm.data();
    }
    if (filters.empty()) out.depth_mm = in.depth_mm;
}

// One camera's frames out: filters, encodes and sends each without ever blocking on the network.
// The replay and the live camera loops of RunSender share it.
class FrameOutlet {
   public:
    explicit FrameOutlet(const SenderParams& params)
        : params_(params), context_(1), socket_(context_, zmq::socket_type::push) {
        socket_.set(zmq::sockopt::sndhwm, params.send_queue);
        socket_.set(zmq::sockopt::linger, 500);  // lets the last frames leave, bounded
        detail::ConnectClient(socket_, params.connect, params.curve_server_key,
                              params.curve_secret_key, "stream.send");
    }

    // A frame on the depth grid, every filter a z pass-through (DepthSource).
    void SendDepth(const DepthImage& depth, const CameraIntrinsics& intrinsics, std::int64_t instant,
                   std::int64_t capture_ns, bool reduced, bool last) {
        const auto start = std::chrono::steady_clock::now();
        frame_.intrinsics = reduced ? HalveIntrinsics(intrinsics) : intrinsics;
        if (reduced) {
            PassDepth(HalveDepthImage(depth), frame_, params_.filters, depth_);
        } else {
            PassDepth(depth, frame_, params_.filters, depth_);
        }
        Stamp(instant, capture_ns);
        const SenderStamp stamp = Counted(start, reduced, last);
        const auto encode_start = std::chrono::steady_clock::now();
        EncodeDepthFrame(depth_, frame_, params_.codec, stamp, message_);
        Send(encode_start);
    }

    void SendFrame(const Frame& recorded, std::int64_t instant, std::int64_t capture_ns,
                   bool reduced, bool last) {
        const auto start = std::chrono::steady_clock::now();
        frame_ = reduced ? HalveFrame(recorded) : recorded;
        Stamp(instant, capture_ns);
        for (const auto& filter : params_.filters) {
            frame_ = (params_.filter_function ? params_.filter_function(frame_, filter)
                                              : FilterFrame(frame_, filter))
                         .frame;
        }
        const SenderStamp stamp = Counted(start, reduced, last);
        const auto encode_start = std::chrono::steady_clock::now();
        EncodeFrame(frame_, params_.codec, stamp, message_);
        Send(encode_start);
    }

    SenderReport report;

   private:
    void Stamp(std::int64_t instant, std::int64_t capture_ns) {
        frame_.camera_id = params_.camera_id;
        frame_.sequence = static_cast<std::uint64_t>(instant);
        frame_.capture_ns = capture_ns;
        frame_.pose = params_.pose;
        ++report.acquired;
    }

    SenderStamp Counted(std::chrono::steady_clock::time_point filter_start, bool reduced,
                        bool last) {
        const double filter_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - filter_start).count();
        report.filter_s += filter_s;
        SenderStamp stamp;
        stamp.frames_attempted = report.acquired;
        stamp.filter_us = static_cast<std::uint32_t>(std::lround(filter_s * 1e6));
        stamp.last = last;
        stamp.reduced = reduced;
        return stamp;
    }

    void Send(std::chrono::steady_clock::time_point encode_start) {
        report.encode_s +=
            std::chrono::duration<double>(std::chrono::steady_clock::now() - encode_start).count();
        if (socket_.send(zmq::buffer(message_), zmq::send_flags::dontwait)) {
            ++report.sent;
            report.bytes += message_.size();
        } else {
            ++report.dropped;
        }
    }

    const SenderParams& params_;
    zmq::context_t context_;
    zmq::socket_t socket_;
    // Reused every frame: fresh megabyte buffers would page-fault on every frame.
    Frame frame_;
    DepthImage depth_;
    std::vector<std::uint8_t> message_;
};

// Sleeps until `ns` on the sender's clock (system clock + offset).
void SleepUntil(std::int64_t ns, std::int64_t offset_ns) {
    std::this_thread::sleep_until(std::chrono::system_clock::time_point(
        std::chrono::duration_cast<std::chrono::system_clock::duration>(
            std::chrono::nanoseconds(ns - offset_ns))));
}

std::int64_t OffsetNs(const SenderParams& params) {
    return static_cast<std::int64_t>(std::llround(params.clock_offset_ms * 1e6));
}

}  // namespace

SenderReport RunSender(const SenderParams& params, const std::vector<Frame>& source,
                       const std::atomic<bool>* stop) {
    params.Validate();
    if (source.empty()) throw InputError("stream.send: no source frames, got 0");
    const std::vector<DepthImage> depth_source = DepthSource(params, source);
    FrameOutlet outlet(params);
    SenderReport& report = outlet.report;
    const std::int64_t period_ns = InstantPeriodNs(params.fps);
    const std::int64_t offset_ns = OffsetNs(params);
    const auto clock_ns = [offset_ns] { return NowNs() + offset_ns; };
    std::uint64_t i = 0;
    // Acquires source frame i for `instant`, filters, encodes and sends it.
    const auto acquire = [&](std::int64_t instant, std::int64_t capture_ns, bool reduced) {
        const std::size_t k = i % source.size();
        const bool last = i + 1 == params.frames;
        if (depth_source.empty()) {
            outlet.SendFrame(source[k], instant, capture_ns, reduced, last);
        } else {
            outlet.SendDepth(depth_source[k], source[k].intrinsics, instant, capture_ns, reduced,
                             last);
        }
        ++i;
    };
    // Instants are periods of the shared system clock, so cameras started apart still agree.
    std::int64_t next_instant = std::max(clock_ns(), params.start_ns) / period_ns + 1;
    // A sender ready after its rig's start has missed the periods since.
    if (params.start_ns > 0) {
        report.late_start_periods = std::uint64_t(next_instant - 1 - params.start_ns / period_ns);
    }
    while (i < params.frames && !(stop && stop->load())) {
        if (params.stall_after > 0 && i == params.stall_after) {
            std::this_thread::sleep_for(std::chrono::duration<double>(params.stall_s));
            next_instant = clock_ns() / period_ns + 1;
        }
        const std::int64_t now_instant = clock_ns() / period_ns;
        if (now_instant >= next_instant) {  // processing overran: skip to the coming period
            std::uint64_t missed = now_instant - next_instant + 1;
            if (params.behind == BehindPolicy::kCatchUpReduced) {
                const std::uint64_t catch_up = std::min(missed, params.max_catch_up);
                missed -= catch_up;
                for (std::int64_t instant = now_instant + 1 - std::int64_t(catch_up);
                     instant <= now_instant && i < params.frames; ++instant) {
                    // Stamped with its period's start, when the camera would have taken it.
                    acquire(instant, instant * period_ns, true);
                    ++report.caught_up;
                }
            }
            report.missed_periods += missed;
            next_instant = now_instant + 1;
            if (i == params.frames) break;
        }
        SleepUntil(next_instant * period_ns, offset_ns);
        acquire(next_instant, clock_ns(), false);
        ++next_instant;
    }
    return report;
}

SenderReport RunSender(const SenderParams& params, DepthCamera& camera,
                       const std::atomic<bool>* stop) {
    params.Validate();
    FrameOutlet outlet(params);
    SenderReport& report = outlet.report;
    const bool as_depth = SendsDepth(params);
    const std::int64_t period_ns = InstantPeriodNs(params.fps);
    const std::int64_t offset_ns = OffsetNs(params);
    DepthImage depth;
    std::int64_t capture_ns = 0;
    std::optional<std::int64_t> previous;
    while (report.acquired < params.frames && !(stop && stop->load())) {
        if (!camera.Next(depth, capture_ns)) break;
        capture_ns += offset_ns;
        if (capture_ns < params.start_ns) continue;
        std::int64_t instant = (capture_ns + period_ns / 2) / period_ns;
        // A frame within 3/4 period of the instant after the previous one keeps to it: a camera
        // whose frames come about half a period off the periods' starts would otherwise flip
        // between neighbours with every jitter, a missed period and a surplus frame each time
        // (seen on a busy machine); the 3/4 bound keeps the instants on the clock.
        const double periods = double(capture_ns) / double(period_ns);
        if (previous && std::abs(periods - double(*previous + 1)) <= 0.75) instant = *previous + 1;
        if (previous && instant <= *previous) {
            ++report.surplus;
            continue;
        }
        if (previous) {
            report.missed_periods += std::uint64_t(instant - *previous - 1);
        } else if (params.start_ns > 0) {
            const std::int64_t first = (params.start_ns + period_ns - 1) / period_ns;
            report.late_start_periods = std::uint64_t(std::max<std::int64_t>(0, instant - first));
        }
        previous = instant;
        const bool last = report.acquired + 1 == params.frames;
        if (as_depth) {
            outlet.SendDepth(depth, camera.intrinsics(), instant, capture_ns, false, last);
        } else {
            outlet.SendFrame(BackProject(depth, camera.intrinsics()), instant, capture_ns, false,
                             last);
        }
    }
    return report;
}

}  // namespace pipewall
