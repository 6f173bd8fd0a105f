#include "pipewall/stream/merged_sink.h"

#include <zmq.hpp>

#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "stream/detail/merge_transform.h"
#include "stream/detail/zmq_client.h"

namespace pipewall {

namespace {

constexpr std::uint32_t kMergedMagic = 0x314D5750;  // "PWM1"
constexpr std::uint8_t kFlagComplete = 1;
constexpr std::uint8_t kFlagReduced = 2;

std::string Extension(const std::string& path) {
    return std::filesystem::path(path).extension().string();
}

// The camera id of every point: the cloud's camera slices follow one another.
std::vector<std::uint32_t> PointCameras(const MergedInstant& instant) {
    std::vector<std::uint32_t> cameras;
    cameras.reserve(instant.cloud.size());
    for (std::size_t i = 0; i < instant.cameras_present.size(); ++i) {
        cameras.insert(cameras.end(), instant.camera_points[i], instant.cameras_present[i]);
    }
    return cameras;
}

void WriteRecords(std::ofstream& out, const MergedInstant& instant) {
    const std::vector<std::uint32_t> cameras = PointCameras(instant);
    // One buffer of whole records: 16 bytes a point, written at once.
    std::vector<char> records(instant.cloud.size() * 16);
    for (std::size_t i = 0; i < instant.cloud.size(); ++i) {
        std::memcpy(&records[16 * i], instant.cloud.points[i].data(), 12);
        std::memcpy(&records[16 * i + 12], &cameras[i], 4);
    }
    out.write(records.data(), static_cast<std::streamsize>(records.size()));
}

template <class T>
void Append(std::vector<std::uint8_t>& out, const T& value) {
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(&value);
    out.insert(out.end(), bytes, bytes + sizeof(T));
}

class ByteReader {
   public:
    explicit ByteReader(const std::vector<std::uint8_t>& in) : in_(in) {}
    template <class T>
    T Get() {
        if (in_.size() - offset_ < sizeof(T)) {
            throw IoError("stream.subscribe: instant header truncated, got " +
                          std::to_string(in_.size()) + " bytes");
        }
        T value;
        std::memcpy(&value, in_.data() + offset_, sizeof(T));
        offset_ += sizeof(T);
        return value;
    }
    bool AtEnd() const { return offset_ == in_.size(); }

   private:
    const std::vector<std::uint8_t>& in_;
    std::size_t offset_ = 0;
};

}  // namespace

void WriteMergedCloud(const std::string& path, const MergedInstant& instant) {
    const std::string extension = Extension(path);
    if (extension != ".ply" && extension != ".pcd") {
        throw IoError(path + ": merged clouds are written as .ply or .pcd, got '" + extension +
                      "'");
    }
    if (instant.camera_points.size() != instant.cameras_present.size()) {
        throw InputError(path + ": instant without per-camera point counts");
    }
    WriteFileAtomically(path, [&](const std::string& temporary) {
        std::ofstream out(temporary, std::ios::binary);
        const std::size_t n = instant.cloud.size();
        if (extension == ".ply") {
            out << "ply\nformat binary_little_endian 1.0\ncomment pipewall merged instant "
                << instant.sequence << "\nelement vertex " << n
                << "\nproperty float x\nproperty float y\nproperty float z\n"
                   "property uint camera\nend_header\n";
        } else {
            out << "# .PCD v0.7 - pipewall merged instant " << instant.sequence
                << "\nVERSION 0.7\nFIELDS x y z camera\nSIZE 4 4 4 4\nTYPE F F F U\n"
                   "COUNT 1 1 1 1\nWIDTH "
                << n << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\nDATA binary\n";
        }
        WriteRecords(out, instant);
        if (!out) throw IoError(path + ": write failed");
    });
}

void MergedFileSinkParams::Validate() const {
    if (directory.empty()) throw ConfigError("stream.merge.write: directory must be given, got ''");
    if (format != "ply" && format != "pcd") {
        throw ConfigError("stream.merge.write: format must be ply or pcd, got '" + format + "'");
    }
    if (every < 1) throw ConfigError("stream.merge.write: every must be >= 1, got 0");
    if (queue < 1) throw ConfigError("stream.merge.write: queue must be >= 1, got 0");
}

struct MergedFileSink::Impl {
    MergedFileSinkParams params;
    MergedFileSinkReport report;
    std::mutex mutex;
    std::condition_variable wake;
    std::deque<MergedInstant> queue;
    bool done = false;
    std::exception_ptr error;
    std::thread writer;

    void Write() {
        for (;;) {
            MergedInstant instant;
            {
                std::unique_lock<std::mutex> lock(mutex);
                wake.wait(lock, [&] { return done || !queue.empty(); });
                if (queue.empty()) return;
                instant = std::move(queue.front());
                queue.pop_front();
            }
            try {
                const std::string path = (std::filesystem::path(params.directory) /
                                          ("merged_" + std::to_string(instant.sequence) + "." +
                                           params.format))
                                             .string();
                WriteMergedCloud(path, instant);
                std::lock_guard<std::mutex> lock(mutex);
                ++report.written;
                report.points += instant.cloud.size();
            } catch (...) {
                std::lock_guard<std::mutex> lock(mutex);
                if (!error) error = std::current_exception();
            }
        }
    }
};

MergedFileSink::MergedFileSink(MergedFileSinkParams params) : impl_(std::make_unique<Impl>()) {
    params.Validate();
    CreateOutputDirectory(params.directory);
    impl_->params = std::move(params);
    impl_->writer = std::thread([this] { impl_->Write(); });
}

MergedFileSink::~MergedFileSink() {
    if (!impl_->writer.joinable()) return;
    {
        std::lock_guard<std::mutex> lock(impl_->mutex);
        impl_->done = true;
    }
    impl_->wake.notify_one();
    impl_->writer.join();
}

void MergedFileSink::Offer(const MergedInstant& instant) {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    const bool due = impl_->report.offered++ % impl_->params.every == 0;
    if (!due) return;
    if (impl_->queue.size() >= impl_->params.queue) {
        ++impl_->report.busy;
        return;
    }
    MergedInstant copy = instant;
    copy.messages.clear();
    impl_->queue.push_back(std::move(copy));
    impl_->wake.notify_one();
}

MergedFileSinkReport MergedFileSink::Finish() {
    {
        std::lock_guard<std::mutex> lock(impl_->mutex);
        impl_->done = true;
    }
    impl_->wake.notify_one();
    if (impl_->writer.joinable()) impl_->writer.join();
    if (impl_->error) std::rethrow_exception(impl_->error);
    return impl_->report;
}

struct MergedPublisher::Impl {
    zmq::context_t context{1};
    zmq::socket_t socket{context, zmq::socket_type::pub};
    std::string endpoint;
    MergedPublisherReport report;
    std::vector<std::uint8_t> header;
};

MergedPublisher::MergedPublisher(const MergedPublisherParams& params)
    : impl_(std::make_unique<Impl>()) {
    if (params.send_queue < 1) {
        throw ConfigError("stream.merge.publish: send_queue must be >= 1, got " +
                          std::to_string(params.send_queue));
    }
    zmq::socket_t& socket = impl_->socket;
    socket.set(zmq::sockopt::linger, 500);  // lets the last instants leave, bounded
    // A multipart message counts one per part against the high-water mark.
    socket.set(zmq::sockopt::sndhwm, params.send_queue * 64);
    if (!params.curve_secret_key.empty()) {
        if (params.curve_secret_key.size() != 40) {
            throw ConfigError("stream.merge.publish: curve secret key must be 40 Z85 characters, "
                              "got " + std::to_string(params.curve_secret_key.size()));
        }
        socket.set(zmq::sockopt::curve_server, true);
        socket.set(zmq::sockopt::curve_secretkey, params.curve_secret_key);
    }
    try {
        socket.bind(params.bind);
    } catch (const zmq::error_t& e) {
        throw IoError("stream.merge.publish: cannot bind " + params.bind + ", got " + e.what());
    }
    impl_->endpoint = socket.get(zmq::sockopt::last_endpoint);
}

MergedPublisher::~MergedPublisher() = default;

std::string MergedPublisher::endpoint() const { return impl_->endpoint; }

const MergedPublisherReport& MergedPublisher::report() const { return impl_->report; }

void MergedPublisher::Publish(const MergedInstant& instant) {
    if (instant.messages.size() != instant.cameras_present.size()) {
        throw InputError("stream.merge.publish: instant " + std::to_string(instant.sequence) +
                         " carries no frame messages (merger without keep_messages)");
    }
    std::vector<std::uint8_t>& header = impl_->header;
    header.clear();
    Append(header, kMergedMagic);
    Append(header, std::uint8_t((instant.complete ? kFlagComplete : 0) |
                                (instant.reduced ? kFlagReduced : 0)));
    Append(header, instant.sequence);
    Append(header, instant.release_ns);
    Append(header, std::uint32_t(instant.cameras_present.size()));
    Append(header, std::uint32_t(instant.cameras_missing.size()));
    for (std::size_t i = 0; i < instant.cameras_present.size(); ++i) {
        Append(header, instant.cameras_present[i]);
        Append(header, PeekFrameMessage(instant.messages[i].data(), instant.messages[i].size())
                           .capture_ns);
    }
    for (std::uint32_t id : instant.cameras_missing) Append(header, id);
    zmq::socket_t& socket = impl_->socket;
    const bool more = !instant.messages.empty();
    if (!socket.send(zmq::buffer(header), more ? zmq::send_flags::sndmore | zmq::send_flags::dontwait
                                               : zmq::send_flags::dontwait)) {
        ++impl_->report.dropped;
        return;
    }
    // Once the first part is queued, ZeroMQ takes the rest of the message (atomic delivery).
    for (std::size_t i = 0; i < instant.messages.size(); ++i) {
        const bool last = i + 1 == instant.messages.size();
        socket.send(zmq::buffer(instant.messages[i]),
                    last ? zmq::send_flags::none : zmq::send_flags::sndmore);
    }
    ++impl_->report.published;
}

struct MergedSubscriber::Impl {
    zmq::context_t context{1};
    zmq::socket_t socket{context, zmq::socket_type::sub};
};

MergedSubscriber::MergedSubscriber(const MergedSubscriberParams& params)
    : impl_(std::make_unique<Impl>()) {
    if (params.receive_queue < 1) {
        throw ConfigError("stream.subscribe: receive_queue must be >= 1, got " +
                          std::to_string(params.receive_queue));
    }
    if (params.max_message_bytes == 0 ||
        params.max_message_bytes > std::size_t(std::numeric_limits<std::int64_t>::max())) {
        throw ConfigError("stream.subscribe: max_message_bytes must be > 0, got " +
                          std::to_string(params.max_message_bytes));
    }
    if (params.curve_server_key.empty() != params.curve_secret_key.empty()) {
        throw ConfigError("stream.subscribe: CURVE needs both curve_server_key and "
                          "curve_secret_key, got one");
    }
    zmq::socket_t& socket = impl_->socket;
    socket.set(zmq::sockopt::linger, 0);
    socket.set(zmq::sockopt::rcvhwm, params.receive_queue * 64);
    socket.set(zmq::sockopt::maxmsgsize, static_cast<std::int64_t>(params.max_message_bytes));
    socket.set(zmq::sockopt::subscribe, "");
    detail::ConnectClient(socket, params.connect, params.curve_server_key, params.curve_secret_key,
                          "stream.subscribe");
}

MergedSubscriber::~MergedSubscriber() = default;

bool MergedSubscriber::Receive(std::vector<std::vector<std::uint8_t>>& parts, int timeout_ms) {
    zmq::pollitem_t item{impl_->socket.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, std::chrono::milliseconds(timeout_ms)) == 0) return false;
    parts.clear();
    for (;;) {
        zmq::message_t part;
        if (!impl_->socket.recv(part, zmq::recv_flags::dontwait)) return !parts.empty();
        const auto* data = static_cast<const std::uint8_t*>(part.data());
        parts.emplace_back(data, data + part.size());
        if (!part.more()) return true;
    }
}

ReceivedInstant ParseMergedMessage(std::vector<std::vector<std::uint8_t>> parts) {
    if (parts.empty()) throw IoError("stream.subscribe: empty message");
    ByteReader reader(parts.front());
    if (reader.Get<std::uint32_t>() != kMergedMagic) {
        throw IoError("stream.subscribe: not a merged instant (bad magic)");
    }
    ReceivedInstant received;
    const auto flags = reader.Get<std::uint8_t>();
    received.complete = (flags & kFlagComplete) != 0;
    received.reduced = (flags & kFlagReduced) != 0;
    received.sequence = reader.Get<std::uint64_t>();
    received.release_ns = reader.Get<std::int64_t>();
    const auto present = reader.Get<std::uint32_t>();
    const auto missing = reader.Get<std::uint32_t>();
    if (std::uint64_t(present) + 1 != parts.size()) {
        throw IoError("stream.subscribe: instant " + std::to_string(received.sequence) +
                      " names " + std::to_string(present) + " frames, got " +
                      std::to_string(parts.size() - 1));
    }
    for (std::uint32_t i = 0; i < present; ++i) {
        received.cameras_present.push_back(reader.Get<std::uint32_t>());
        received.capture_ns.push_back(reader.Get<std::int64_t>());
    }
    for (std::uint32_t i = 0; i < missing; ++i) {
        received.cameras_missing.push_back(reader.Get<std::uint32_t>());
    }
    if (!reader.AtEnd()) throw IoError("stream.subscribe: instant header has trailing bytes");
    received.messages.assign(std::make_move_iterator(parts.begin() + 1),
                             std::make_move_iterator(parts.end()));
    return received;
}

MergedInstant AssembleReceived(const ReceivedInstant& received) {
    MergedInstant instant;
    instant.sequence = received.sequence;
    instant.release_ns = received.release_ns;
    instant.complete = received.complete;
    instant.reduced = received.reduced;
    instant.cameras_present = received.cameras_present;
    instant.cameras_missing = received.cameras_missing;
    std::vector<DecodedFrame> frames(received.messages.size());
    std::size_t total = 0;
    for (std::size_t i = 0; i < frames.size(); ++i) {
        DecodeFrame(received.messages[i].data(), received.messages[i].size(), frames[i], false);
        instant.camera_points.push_back(frames[i].valid_points);
        total += frames[i].valid_points;
    }
    instant.cloud.points.resize(total);
    Eigen::Vector3f* out = instant.cloud.points.data();
    for (std::size_t i = 0; i < frames.size(); ++i) {
        detail::WriteTransformed(frames[i], out);
        out += frames[i].valid_points;
    }
    return instant;
}

}  // namespace pipewall
