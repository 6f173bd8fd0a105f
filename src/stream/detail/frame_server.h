#pragma once

#include <zmq.hpp>

#include <chrono>
#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "pipewall/stream/stream.h"

namespace pipewall::detail {

/// Throws ConfigError `<where> must be a Z85 CURVE key...` unless `key` is 40 Z85 characters.
void CheckCurveKey(const std::string& key, const std::string& where);

/// The socket senders push frames to (the merger's, or a per-camera recorder's): a bound PULL
/// socket with a message-size cap and a receive queue, as a CURVE server when a secret key is
/// given, its peers' keys checked against an allow list (ZAP) when one is given, and failed
/// handshakes counted.
class FrameServer {
   public:
    /// Checks `params` and binds. Throws ConfigError (named by `where`) on bad limits or keys,
    /// IoError when the address cannot be bound.
    FrameServer(const FrameIngestParams& params, const std::string& where);

    /// Waits up to `timeout` for a message, answering handshakes meanwhile.
    void Wait(std::chrono::milliseconds timeout);
    /// Receives up to `messages.size()` queued messages without waiting; returns how many.
    std::size_t Drain(std::vector<zmq::message_t>& messages);
    /// Peers refused at the handshake so far.
    std::uint64_t RejectedPeers();

   private:
    zmq::context_t context_{1};
    std::set<std::string> allowed_;
    std::optional<zmq::socket_t> zap_;
    zmq::socket_t socket_;
    zmq::socket_t monitor_;
    std::uint64_t rejected_peers_ = 0;
};

}  // namespace pipewall::detail
