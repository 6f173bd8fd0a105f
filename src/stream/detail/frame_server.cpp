#include "stream/detail/frame_server.h"

#include <cstring>
#include <limits>

#include "pipewall/error.h"

namespace pipewall::detail {

void CheckCurveKey(const std::string& key, const std::string& where) {
    std::uint8_t binary[32];
    if (key.size() != 40 || zmq_z85_decode(binary, key.c_str()) == nullptr) {
        throw ConfigError(where + " must be a Z85 CURVE key of 40 characters, got " +
                          std::to_string(key.size()) + " characters");
    }
}

namespace {

// The monitor events of a refused peer: wrong or no encryption, or a key not allowed.
constexpr int kFailedHandshakeEvents = ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL |
                                       ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL |
                                       ZMQ_EVENT_HANDSHAKE_FAILED_AUTH;

std::string Z85(const std::uint8_t* binary) {
    char text[41];
    zmq_z85_encode(text, binary, 32);
    return text;
}

// The server's side of ZeroMQ's authentication protocol (ZAP, RFC 27): libzmq asks, for every
// CURVE handshake, whether the peer's public key may connect.
void AnswerZap(zmq::socket_t& zap, const std::set<std::string>& allowed) {
    std::vector<zmq::message_t> request;
    for (bool more = true; more;) {
        zmq::message_t frame;
        if (!zap.recv(frame, zmq::recv_flags::dontwait)) return;
        more = frame.more();
        request.push_back(std::move(frame));
    }
    // version, request id, domain, address, identity, mechanism, credentials...
    const bool known = request.size() >= 7 && request[5].to_string() == "CURVE" &&
                       request[6].size() == 32 &&
                       allowed.count(Z85(static_cast<const std::uint8_t*>(request[6].data())));
    const std::string id = request.size() > 1 ? request[1].to_string() : "";
    const std::string status = known ? "200" : "400";
    const std::string text = known ? "OK" : "key not allowed";
    zap.send(zmq::buffer(std::string("1.0")), zmq::send_flags::sndmore);
    zap.send(zmq::buffer(id), zmq::send_flags::sndmore);
    zap.send(zmq::buffer(status), zmq::send_flags::sndmore);
    zap.send(zmq::buffer(text), zmq::send_flags::sndmore);
    zap.send(zmq::buffer(std::string()), zmq::send_flags::sndmore);
    zap.send(zmq::buffer(std::string()), zmq::send_flags::none);
}

// Reads the socket monitor's events; returns how many were failed handshakes.
std::uint64_t CountFailedHandshakes(zmq::socket_t& monitor) {
    std::uint64_t failed = 0;
    for (;;) {
        zmq::message_t event;
        if (!monitor.recv(event, zmq::recv_flags::dontwait)) return failed;
        std::uint16_t code = 0;
        if (event.size() >= sizeof code) std::memcpy(&code, event.data(), sizeof code);
        failed += (code & kFailedHandshakeEvents) != 0;
        while (event.more() && monitor.recv(event, zmq::recv_flags::dontwait)) {
        }
    }
}

}  // namespace

FrameServer::FrameServer(const FrameIngestParams& params, const std::string& where)
    : socket_(context_, zmq::socket_type::pull), monitor_(context_, zmq::socket_type::pair) {
    if (params.max_message_bytes == 0 ||
        params.max_message_bytes > std::size_t(std::numeric_limits<std::int64_t>::max())) {
        throw ConfigError(where + ": max_message_bytes must be > 0, got " +
                          std::to_string(params.max_message_bytes));
    }
    if (params.receive_queue < 1) {
        throw ConfigError(where + ": receive_queue must be >= 1, got " +
                          std::to_string(params.receive_queue));
    }
    const bool curve = !params.curve_secret_key.empty();
    if (curve) CheckCurveKey(params.curve_secret_key, where + ": curve_secret_key");
    if (!curve && !params.curve_allowed_keys.empty()) {
        throw ConfigError(where + ": curve_allowed_keys needs curve_secret_key, got none");
    }
    for (const auto& key : params.curve_allowed_keys) {
        CheckCurveKey(key, where + ": curve_allowed_keys");
        allowed_.insert(key);
    }
    // The ZAP handler must be bound before the socket it authenticates for binds.
    if (!allowed_.empty()) {
        zap_.emplace(context_, zmq::socket_type::rep);
        zap_->set(zmq::sockopt::linger, 0);
        zap_->bind("inproc://zeromq.zap.01");
    }
    socket_.set(zmq::sockopt::linger, 0);
    socket_.set(zmq::sockopt::rcvhwm, params.receive_queue);
    socket_.set(zmq::sockopt::maxmsgsize, static_cast<std::int64_t>(params.max_message_bytes));
    if (curve) {
        socket_.set(zmq::sockopt::curve_server, true);
        socket_.set(zmq::sockopt::curve_secretkey, params.curve_secret_key);
    }
    if (zmq_socket_monitor(socket_.handle(), "inproc://pipewall.frames.monitor",
                           kFailedHandshakeEvents) != 0) {
        throw IoError(where + ": cannot monitor the socket, got " + zmq_strerror(zmq_errno()));
    }
    monitor_.connect("inproc://pipewall.frames.monitor");
    try {
        socket_.bind(params.bind);
    } catch (const zmq::error_t& e) {
        throw IoError(where + ": cannot bind " + params.bind + ", got " + e.what());
    }
    if (params.on_bound) params.on_bound(socket_.get(zmq::sockopt::last_endpoint));
}

void FrameServer::Wait(std::chrono::milliseconds timeout) {
    std::vector<zmq::pollitem_t> items = {{socket_.handle(), 0, ZMQ_POLLIN, 0},
                                          {monitor_.handle(), 0, ZMQ_POLLIN, 0}};
    if (zap_) items.push_back({zap_->handle(), 0, ZMQ_POLLIN, 0});
    zmq::poll(items, timeout);
    if (zap_) AnswerZap(*zap_, allowed_);
    rejected_peers_ += CountFailedHandshakes(monitor_);
}

std::size_t FrameServer::Drain(std::vector<zmq::message_t>& messages) {
    std::size_t received = 0;
    while (received < messages.size() &&
           socket_.recv(messages[received], zmq::recv_flags::dontwait)) {
        ++received;
    }
    return received;
}

std::uint64_t FrameServer::RejectedPeers() {
    rejected_peers_ += CountFailedHandshakes(monitor_);
    return rejected_peers_;
}

}  // namespace pipewall::detail
