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

RecorderReport RunRecorder(const RecorderParams& params, const std::atomic<bool>* stop) {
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
    const fs::path partial = params.out + ".partial";
    std::error_code code;
    fs::remove_all(partial, code);
    CreateOutputDirectory(partial.string());
    // Removes the partial folder unless the recording was moved into place.
    struct Cleanup {
        fs::path folder;
        bool armed = true;
        ~Cleanup() {
            std::error_code ignored;
            if (armed) fs::remove_all(folder, ignored);
        }
    } cleanup{partial};

    RecorderReport report;
    std::vector<RecordingEntry> entries;
    // Stores one frame message as it came.
    const auto store = [&](std::uint64_t instant, std::int64_t capture_ns, std::uint32_t camera,
                           const void* data, std::size_t size) {
        const std::string name = std::to_string(instant) + "_" + std::to_string(camera) + ".pwf";
        std::ofstream file(partial / name, std::ios::binary);
        file.write(static_cast<const char*>(data), std::streamsize(size));
        if (!file) throw IoError((partial / name).string() + ": write failed");
        entries.push_back({instant, capture_ns, camera, name});
        ++report.frames;
        report.bytes += size;
    };
    // Receives for up to 50 ms and stores what came; true if anything did.
    std::function<bool()> receive;
    std::optional<MergedSubscriber> subscriber;
    std::optional<detail::FrameServer> server;
    bool have_previous = false;
    std::uint64_t previous = 0;
    std::vector<std::vector<std::uint8_t>> parts;
    std::map<std::uint64_t, std::set<std::uint32_t>> cameras_of_instant;
    std::map<std::uint32_t, std::uint64_t> last_instant_of_camera;
    std::vector<zmq::message_t> messages(64);
    if (!params.senders) {
        subscriber.emplace(params.subscribe);
        receive = [&] {
            if (!subscriber->Receive(parts, 50)) return false;
            ReceivedInstant received;
            try {
                received = ParseMergedMessage(std::move(parts));
            } catch (const IoError&) {
                ++report.malformed;
                return false;
            }
            if (have_previous && received.sequence > previous + 1) {
                report.gaps += received.sequence - previous - 1;
            }
            have_previous = true;
            previous = received.sequence;
            ++report.instants;
            report.instants_complete += received.complete;
            for (std::size_t i = 0; i < received.messages.size(); ++i) {
                store(received.sequence, received.capture_ns[i], received.cameras_present[i],
                      received.messages[i].data(), received.messages[i].size());
            }
            return true;
        };
    } else {
        server.emplace(*params.senders, "stream.record");
        receive = [&] {
            server->Wait(std::chrono::milliseconds(50));
            const std::size_t received = server->Drain(messages);
            bool stored = false;
            for (std::size_t i = 0; i < received; ++i) {
                const auto* data = static_cast<const std::uint8_t*>(messages[i].data());
                FrameMessageId id;
                try {
                    id = PeekFrameMessage(data, messages[i].size());
                } catch (const IoError&) {
                    ++report.malformed;
                    continue;
                }
                // Replay checks the same: a stored message is exactly as long as it says.
                if (id.message_bytes != messages[i].size() ||
                    !cameras_of_instant[id.sequence].insert(id.camera_id).second) {
                    ++report.malformed;
                    continue;
                }
                const auto last = last_instant_of_camera.find(id.camera_id);
                if (last == last_instant_of_camera.end()) {
                    last_instant_of_camera[id.camera_id] = id.sequence;
                } else {
                    if (id.sequence > last->second + 1) report.gaps += id.sequence - last->second - 1;
                    last->second = std::max(last->second, id.sequence);
                }
                store(id.sequence, id.capture_ns, id.camera_id, data, messages[i].size());
                stored = true;
            }
            report.instants = cameras_of_instant.size();
            return stored;
        };
    }
    const auto start = std::chrono::steady_clock::now();
    auto last_arrival = start;
    const auto elapsed_s = [](std::chrono::steady_clock::time_point since) {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
    };
    const std::string source = params.senders ? params.senders->bind : params.subscribe.connect;
    while (!(stop && stop->load())) {
        if (params.instants > 0 && report.instants >= params.instants) break;
        if (params.duration_s > 0.0 && elapsed_s(start) >= params.duration_s) break;
        if (report.frames > 0 && elapsed_s(last_arrival) >= params.idle_s) break;
        if (report.frames == 0 && elapsed_s(start) >= params.wait_s) {
            throw IoError("stream.record: nothing from " + source + " within " +
                          std::to_string(params.wait_s) + " s");
        }
        if (receive()) last_arrival = std::chrono::steady_clock::now();
    }
    if (server) {
        report.rejected_peers = server->RejectedPeers();
        for (const auto& [instant, cameras] : cameras_of_instant) {
            report.instants_complete += cameras.size() == last_instant_of_camera.size();
        }
    }
    if (report.frames == 0) throw IoError("stream.record: stopped before any frame came");
    // Instants arrive in order; the capture times of one instant's cameras need not.
    std::stable_sort(entries.begin(), entries.end(),
                     [](const RecordingEntry& a, const RecordingEntry& b) {
                         return a.capture_ns < b.capture_ns;
                     });
    std::ostringstream index;
    index << kIndexHeader << "\n";
    for (const auto& e : entries) {
        index << e.instant << "," << e.capture_ns << "," << e.camera << "," << e.file << "\n";
    }
    WriteTextFileAtomically((partial / "index.csv").string(), index.str());
    fs::rename(partial, params.out, code);
    if (code) throw IoError(params.out + ": cannot move the recording into place, got " +
                            code.message());
    cleanup.armed = false;
    report.seconds = elapsed_s(start);
    return report;
}

ReplayReport RunReplay(const ReplayParams& params, const std::atomic<bool>* stop) {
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

    const std::vector<RecordingEntry> entries = ReadRecordingIndex(params.folder);
    // Every frame checked before the first is sent: stored messages by their header and size,
    // image frames read and encoded now (reading a PCD takes longer than a period).
    std::vector<std::vector<std::uint8_t>> encoded(entries.size());
    std::map<std::uint32_t, std::size_t> last_of_camera;
    for (std::size_t i = 0; i < entries.size(); ++i) {
        const std::string path = (fs::path(params.folder) / entries[i].file).string();
        last_of_camera[entries[i].camera] = i;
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
        EncodeFrame(frame, params.codec, SenderStamp{i + 1, 0, false}, encoded[i]);
    }

    zmq::context_t context(1);
    zmq::socket_t socket(context, zmq::socket_type::push);
    socket.set(zmq::sockopt::sndhwm, params.send_queue);
    socket.set(zmq::sockopt::linger, 2000);  // lets the last frames leave, bounded
    detail::ConnectClient(socket, params.connect, params.curve_server_key, params.curve_secret_key,
                          "stream.replay");
    const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / params.fps));
    ReplayReport report;
    report.frames = entries.size();
    report.span_s = (entries.back().capture_ns - entries.front().capture_ns) * 1e-9;
    // The first frame keeps its place within its instant's period (a recording of another
    // clock's epoch, or of hand-numbered instants, has any capture time).
    std::int64_t first_offset =
        (entries.front().capture_ns - std::int64_t(entries.front().instant) * period_ns) %
        period_ns;
    if (first_offset < 0) first_offset += period_ns;
    const std::int64_t start_instant =
        (NowNs() + static_cast<std::int64_t>(params.lead_s * 1e9)) / period_ns + 1;
    report.instant_offset = start_instant - std::int64_t(entries.front().instant);
    const std::int64_t start_ns = start_instant * period_ns + first_offset;
    const std::int64_t capture_shift = start_ns - entries.front().capture_ns;
    std::vector<std::uint8_t> message;
    for (std::size_t i = 0; i < entries.size() && !(stop && stop->load()); ++i) {
        const RecordingEntry& entry = entries[i];
        message = IsPwf(entry.file)
                      ? ReadBytes((fs::path(params.folder) / entry.file).string())
                      : encoded[i];
        const std::int64_t capture_ns = entry.capture_ns + capture_shift;
        RestampFrameMessage(message, std::uint64_t(std::int64_t(entry.instant) +
                                                   report.instant_offset),
                            capture_ns, last_of_camera[entry.camera] == i);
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
    return report;
}

}  // namespace pipewall
