#include "pipewall/stream/recording.h"

#include <zmq.hpp>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "core/timing.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/stream/stream.h"
#include "stream/detail/frame_server.h"
#include "stream/detail/zmq_client.h"

namespace fs = std::filesystem;

namespace pipewall {

namespace {

constexpr const char* kIndexHeader = "instant,capture_ns,camera,file";

template <class T>
T ParseNumber(const std::string& text, const std::string& where, const char* key) {
    T value{};
    const char* end = text.data() + text.size();
    const auto [ptr, error] = std::from_chars(text.data(), end, value);
    if (error != std::errc() || ptr != end || text.empty()) {
        throw IoError(where + ": " + key + " must be an integer, got '" + text + "'");
    }
    return value;
}

bool IsPwf(const std::string& file) { return fs::path(file).extension() == ".pwf"; }

std::vector<std::uint8_t> ReadBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path + ": cannot open");
    std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                    std::istreambuf_iterator<char>());
    if (in.bad()) throw IoError(path + ": read failed");
    return bytes;
}

// The header of a stored frame message, its stated size checked against the file's.
FrameMessageId CheckPwf(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path + ": cannot open");
    std::vector<std::uint8_t> header(kFrameMessageHeaderBytes);
    in.read(reinterpret_cast<char*>(header.data()), std::streamsize(header.size()));
    FrameMessageId id;
    try {
        id = PeekFrameMessage(header.data(), std::size_t(in.gcount()));
    } catch (const IoError& e) {
        throw IoError(path + ": " + e.what());
    }
    const auto size = fs::file_size(path);
    if (size != id.message_bytes) {
        throw IoError(path + ": truncated or padded frame message, header says " +
                      std::to_string(id.message_bytes) + " bytes, got " + std::to_string(size));
    }
    return id;
}

}  // namespace

std::vector<RecordingEntry> ReadRecordingIndex(const std::string& folder) {
    const std::string index = (fs::path(folder) / "index.csv").string();
    std::ifstream in(index);
    if (!in) throw IoError(index + ": cannot open the recording's index");
    std::string line;
    if (!std::getline(in, line) || line != kIndexHeader) {
        throw IoError(index + ":1: header must be '" + kIndexHeader + "', got '" + line + "'");
    }
    std::vector<RecordingEntry> entries;
    std::map<std::uint64_t, std::set<std::uint32_t>> cameras_of_instant;
    for (std::size_t number = 2; std::getline(in, line); ++number) {
        if (line.empty()) continue;
        const std::string where = index + ":" + std::to_string(number);
        std::vector<std::string> fields;
        std::stringstream split(line);
        for (std::string field; std::getline(split, field, ',');) fields.push_back(field);
        if (fields.size() != 4) {
            throw IoError(where + ": 4 fields expected, got " + std::to_string(fields.size()));
        }
        RecordingEntry entry;
        entry.instant = ParseNumber<std::uint64_t>(fields[0], where, "instant");
        entry.capture_ns = ParseNumber<std::int64_t>(fields[1], where, "capture_ns");
        entry.camera = ParseNumber<std::uint32_t>(fields[2], where, "camera");
        entry.file = fields[3];
        const fs::path file(entry.file);
        if (entry.file.empty() || file.is_absolute() ||
            std::find(file.begin(), file.end(), "..") != file.end()) {
            throw IoError(where + ": file must be a path inside the recording, got '" +
                          entry.file + "'");
        }
        if (!fs::is_regular_file(fs::path(folder) / file)) {
            throw IoError(where + ": no such frame file, got '" + entry.file + "'");
        }
        if (!entries.empty() && entry.capture_ns < entries.back().capture_ns) {
            throw IoError(where + ": capture_ns must not decrease, got " + fields[1] + " after " +
                          std::to_string(entries.back().capture_ns));
        }
        if (!cameras_of_instant[entry.instant].insert(entry.camera).second) {
            throw IoError(where + ": camera " + fields[2] + " twice in instant " + fields[0]);
        }
        entries.push_back(std::move(entry));
    }
    if (in.bad()) throw IoError(index + ": read failed");
    if (entries.empty()) throw IoError(index + ": no frames, got only the header");
    return entries;
}

namespace {

void ValidateRecorderParams(const RecorderParams& params) {
    if (params.out.empty()) throw ConfigError("stream.record: out must be given, got ''");
    if (!(params.idle_s > 0.0) || !(params.wait_s > 0.0) || !(params.duration_s >= 0.0)) {
        throw ConfigError("stream.record: idle_s and wait_s must be > 0 and duration_s >= 0, got " +
                          std::to_string(params.idle_s) + ", " + std::to_string(params.wait_s) +
                          ", " + std::to_string(params.duration_s));
    }
    if (fs::exists(params.out)) {
        throw ConfigError("stream.record: " + params.out + " exists; a recording goes to a new "
                          "folder");
    }
}

std::string RecordingIndexCsv(const std::vector<RecordingEntry>& entries) {
    std::ostringstream index;
    index << kIndexHeader << "\n";
    for (const auto& e : entries) {
        index << e.instant << "," << e.capture_ns << "," << e.camera << "," << e.file << "\n";
    }
    return index.str();
}

// A recording while it is made, in `<out>.partial`: removed unless MoveIntoPlace moved it, so
// a failed run leaves no recording.
class PartialRecording {
   public:
    explicit PartialRecording(const std::string& out) : out_(out), folder_(out + ".partial") {
        std::error_code ignored;
        fs::remove_all(folder_, ignored);
        CreateOutputDirectory(folder_.string());
    }
    ~PartialRecording() {
        std::error_code ignored;
        if (!moved_) fs::remove_all(folder_, ignored);
    }
    PartialRecording(const PartialRecording&) = delete;
    PartialRecording& operator=(const PartialRecording&) = delete;

    // Stores one frame message as it came.
    void Store(std::uint64_t instant, std::int64_t capture_ns, std::uint32_t camera,
               const void* data, std::size_t size, RecorderReport& report) {
        const std::string name = std::to_string(instant) + "_" + std::to_string(camera) + ".pwf";
        std::ofstream file(folder_ / name, std::ios::binary);
        file.write(static_cast<const char*>(data), std::streamsize(size));
        if (!file) throw IoError((folder_ / name).string() + ": write failed");
        entries_.push_back({instant, capture_ns, camera, name});
        ++report.frames;
        report.bytes += size;
    }

    // Writes the index and renames the folder to `out`.
    void MoveIntoPlace() {
        // Instants arrive in order; the capture times of one instant's cameras need not.
        std::stable_sort(entries_.begin(), entries_.end(),
                         [](const RecordingEntry& a, const RecordingEntry& b) {
                             return a.capture_ns < b.capture_ns;
                         });
        WriteTextFileAtomically((folder_ / "index.csv").string(), RecordingIndexCsv(entries_));
        std::error_code code;
        fs::rename(folder_, out_, code);
        if (code) throw IoError(out_ + ": cannot move the recording into place, got " +
                                code.message());
        moved_ = true;
    }

   private:
    std::string out_;
    fs::path folder_;
    std::vector<RecordingEntry> entries_;
    bool moved_ = false;
};

// A merger's published instants: each frame stored under the instant's sequence number.
class MergedInstantSource {
   public:
    explicit MergedInstantSource(const MergedSubscriberParams& params) : subscriber_(params) {}

    // Receives for up to 50 ms and stores what came; true if anything did.
    bool Receive(PartialRecording& recording, RecorderReport& report) {
        if (!subscriber_.Receive(parts_, 50)) return false;
        ReceivedInstant received;
        try {
            received = ParseMergedMessage(std::move(parts_));
        } catch (const IoError&) {
            ++report.malformed;
            return false;
        }
        if (have_previous_ && received.sequence > previous_ + 1) {
            report.gaps += received.sequence - previous_ - 1;
        }
        have_previous_ = true;
        previous_ = received.sequence;
        ++report.instants;
        report.instants_complete += received.complete;
        for (std::size_t i = 0; i < received.messages.size(); ++i) {
            recording.Store(received.sequence, received.capture_ns[i], received.cameras_present[i],
                            received.messages[i].data(), received.messages[i].size(), report);
        }
        return true;
    }

   private:
    MergedSubscriber subscriber_;
    std::vector<std::vector<std::uint8_t>> parts_;
    bool have_previous_ = false;
    std::uint64_t previous_ = 0;
};

// Every camera's stream as its sender pushes it: each frame message stored under the instant
// its sender stamped.
class SenderStreamSource {
   public:
    explicit SenderStreamSource(const FrameIngestParams& params)
        : server_(params, "stream.record") {}

    // Receives for up to 50 ms and stores what came; true if anything did.
    bool Receive(PartialRecording& recording, RecorderReport& report) {
        server_.Wait(std::chrono::milliseconds(50));
        const std::size_t received = server_.Drain(messages_);
        bool stored = false;
        for (std::size_t i = 0; i < received; ++i) {
            const auto* data = static_cast<const std::uint8_t*>(messages_[i].data());
            const std::optional<FrameMessageId> id = Admit(data, messages_[i].size());
            if (!id) {
                ++report.malformed;
                continue;
            }
            CountGap(*id, report);
            recording.Store(id->sequence, id->capture_ns, id->camera_id, data, messages_[i].size(),
                            report);
            stored = true;
        }
        report.instants = cameras_of_instant_.size();
        return stored;
    }

    // The counts only the end of the recording settles.
    void CountAtEnd(RecorderReport& report) {
        report.rejected_peers = server_.RejectedPeers();
        for (const auto& [instant, cameras] : cameras_of_instant_) {
            report.instants_complete += cameras.size() == last_instant_of_camera_.size();
        }
    }

   private:
    // The message's header; none for a malformed message or a camera's instant that came twice.
    std::optional<FrameMessageId> Admit(const std::uint8_t* data, std::size_t size) {
        FrameMessageId id;
        try {
            id = PeekFrameMessage(data, size);
        } catch (const IoError&) {
            return std::nullopt;
        }
        // Replay checks the same: a stored message is exactly as long as it says.
        if (id.message_bytes != size ||
            !cameras_of_instant_[id.sequence].insert(id.camera_id).second) {
            return std::nullopt;
        }
        return id;
    }

    void CountGap(const FrameMessageId& id, RecorderReport& report) {
        const auto last = last_instant_of_camera_.find(id.camera_id);
        if (last == last_instant_of_camera_.end()) {
            last_instant_of_camera_[id.camera_id] = id.sequence;
        } else {
            if (id.sequence > last->second + 1) report.gaps += id.sequence - last->second - 1;
            last->second = std::max(last->second, id.sequence);
        }
    }

    detail::FrameServer server_;
    std::map<std::uint64_t, std::set<std::uint32_t>> cameras_of_instant_;
    std::map<std::uint32_t, std::uint64_t> last_instant_of_camera_;
    std::vector<zmq::message_t> messages_ = std::vector<zmq::message_t>(64);
};

// Calls `receive` until the limits say stop or `stop` is set. Throws IoError when nothing came
// within wait_s.
void ReceiveUntilDone(const RecorderParams& params, const std::atomic<bool>* stop,
                      std::chrono::steady_clock::time_point start,
                      const std::function<bool()>& receive, const RecorderReport& report) {
    auto last_arrival = start;
    const std::string source = params.senders ? params.senders->bind : params.subscribe.connect;
    while (!(stop && stop->load())) {
        if (params.instants > 0 && report.instants >= params.instants) break;
        if (params.duration_s > 0.0 && detail::SecondsSince(start) >= params.duration_s) break;
        if (report.frames > 0 && detail::SecondsSince(last_arrival) >= params.idle_s) break;
        if (report.frames == 0 && detail::SecondsSince(start) >= params.wait_s) {
            throw IoError("stream.record: nothing from " + source + " within " +
                          std::to_string(params.wait_s) + " s");
        }
        if (receive()) last_arrival = std::chrono::steady_clock::now();
    }
}

}  // namespace

RecorderReport RunRecorder(const RecorderParams& params, const std::atomic<bool>* stop) {
    ValidateRecorderParams(params);
    PartialRecording recording(params.out);
    RecorderReport report;
    std::function<bool()> receive;
    std::optional<MergedInstantSource> merged;
    std::optional<SenderStreamSource> senders;
    if (!params.senders) {
        merged.emplace(params.subscribe);
        receive = [&] { return merged->Receive(recording, report); };
    } else {
        senders.emplace(*params.senders);
        receive = [&] { return senders->Receive(recording, report); };
    }
    const auto start = std::chrono::steady_clock::now();
    ReceiveUntilDone(params, stop, start, receive, report);
    if (senders) senders->CountAtEnd(report);
    if (report.frames == 0) throw IoError("stream.record: stopped before any frame came");
    recording.MoveIntoPlace();
    report.seconds = detail::SecondsSince(start);
    return report;
}

namespace {

void ValidateReplayParams(const ReplayParams& params) {
    if (!(params.fps > 0.0) || !std::isfinite(params.fps)) {
        throw ConfigError("stream.replay: fps must be > 0, got " + std::to_string(params.fps));
    }
    if (!(params.lead_s >= 0.0) || !std::isfinite(params.lead_s)) {
        throw ConfigError("stream.replay: lead_s must be >= 0, got " + std::to_string(params.lead_s));
    }
    if (params.send_queue < 1) {
        throw ConfigError("stream.replay: send_queue must be >= 1, got " +
                          std::to_string(params.send_queue));
    }
    params.codec.Validate();
    // Validates the sender-side settings shared with RunSender (CURVE keys).
    SenderParams sender;
    sender.curve_server_key = params.curve_server_key;
    sender.curve_secret_key = params.curve_secret_key;
    sender.Validate();
}

// A recording ready to send: every frame checked before the first is sent, stored messages by
// their header and size, image frames read and encoded now (reading a PCD takes longer than a
// period).
struct LoadedRecording {
    std::vector<RecordingEntry> entries;
    std::vector<std::vector<std::uint8_t>> encoded;  // of the image frames; empty for .pwf
    std::map<std::uint32_t, std::size_t> last_of_camera;  // entry index
};

LoadedRecording LoadRecording(const ReplayParams& params) {
    LoadedRecording loaded;
    loaded.entries = ReadRecordingIndex(params.folder);
    const std::vector<RecordingEntry>& entries = loaded.entries;
    loaded.encoded.resize(entries.size());
    for (std::size_t i = 0; i < entries.size(); ++i) {
        const std::string path = (fs::path(params.folder) / entries[i].file).string();
        loaded.last_of_camera[entries[i].camera] = i;
        if (IsPwf(entries[i].file)) {
            const FrameMessageId id = CheckPwf(path);
            if (id.camera_id != entries[i].camera) {
                throw IoError(path + ": frame of camera " + std::to_string(id.camera_id) +
                              ", the index says " + std::to_string(entries[i].camera));
            }
            continue;
        }
        Frame frame = ReadFrame(path);
        frame.camera_id = entries[i].camera;
        EncodeFrame(frame, params.codec, SenderStamp{i + 1, 0, false}, loaded.encoded[i]);
    }
    return loaded;
}

zmq::socket_t ConnectReplaySocket(zmq::context_t& context, const ReplayParams& params) {
    zmq::socket_t socket(context, zmq::socket_type::push);
    socket.set(zmq::sockopt::sndhwm, params.send_queue);
    socket.set(zmq::sockopt::linger, 2000);  // lets the last frames leave, bounded
    detail::ConnectClient(socket, params.connect, params.curve_server_key, params.curve_secret_key,
                          "stream.replay");
    return socket;
}

// How the recorded stamps map to the replay's: instant + instant_offset, capture_ns +
// capture_shift.
struct ReplaySchedule {
    std::int64_t instant_offset = 0;
    std::int64_t capture_shift = 0;
};

// Starts the replay lead_s from now, on an instant boundary.
ReplaySchedule ScheduleReplay(const std::vector<RecordingEntry>& entries, double fps,
                              double lead_s) {
    const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / fps));
    // The first frame keeps its place within its instant's period (a recording of another
    // clock's epoch, or of hand-numbered instants, has any capture time).
    std::int64_t first_offset =
        (entries.front().capture_ns - std::int64_t(entries.front().instant) * period_ns) %
        period_ns;
    if (first_offset < 0) first_offset += period_ns;
    const std::int64_t start_instant =
        (NowNs() + static_cast<std::int64_t>(lead_s * 1e9)) / period_ns + 1;
    ReplaySchedule schedule;
    schedule.instant_offset = start_instant - std::int64_t(entries.front().instant);
    const std::int64_t start_ns = start_instant * period_ns + first_offset;
    schedule.capture_shift = start_ns - entries.front().capture_ns;
    return schedule;
}

// Sends each frame, re-stamped, when its capture time comes; counts into `report`.
void SendAtCaptureTimes(zmq::socket_t& socket, const LoadedRecording& loaded,
                        const std::string& folder, const ReplaySchedule& schedule,
                        const std::atomic<bool>* stop, ReplayReport& report) {
    const std::vector<RecordingEntry>& entries = loaded.entries;
    std::vector<std::uint8_t> message;
    for (std::size_t i = 0; i < entries.size() && !(stop && stop->load()); ++i) {
        const RecordingEntry& entry = entries[i];
        message = IsPwf(entry.file) ? ReadBytes((fs::path(folder) / entry.file).string())
                                    : loaded.encoded[i];
        const std::int64_t capture_ns = entry.capture_ns + schedule.capture_shift;
        RestampFrameMessage(message, std::uint64_t(std::int64_t(entry.instant) +
                                                   schedule.instant_offset),
                            capture_ns, loaded.last_of_camera.at(entry.camera) == i);
        std::this_thread::sleep_until(std::chrono::system_clock::time_point(
            std::chrono::duration_cast<std::chrono::system_clock::duration>(
                std::chrono::nanoseconds(capture_ns))));
        report.max_late_ms = std::max(report.max_late_ms, (NowNs() - capture_ns) * 1e-6);
        if (socket.send(zmq::buffer(message), zmq::send_flags::dontwait)) {
            ++report.sent;
        } else {
            ++report.dropped;
        }
    }
}

}  // namespace

ReplayReport RunReplay(const ReplayParams& params, const std::atomic<bool>* stop) {
    ValidateReplayParams(params);
    const LoadedRecording loaded = LoadRecording(params);
    zmq::context_t context(1);
    zmq::socket_t socket = ConnectReplaySocket(context, params);
    ReplayReport report;
    report.frames = loaded.entries.size();
    report.span_s = (loaded.entries.back().capture_ns - loaded.entries.front().capture_ns) * 1e-9;
    const ReplaySchedule schedule = ScheduleReplay(loaded.entries, params.fps, params.lead_s);
    report.instant_offset = schedule.instant_offset;
    SendAtCaptureTimes(socket, loaded, params.folder, schedule, stop, report);
    return report;
}

}  // namespace pipewall
