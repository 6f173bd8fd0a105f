#pragma once

#include <string>
#include <zmq.hpp>

#include "pipewall/error.h"
#include "pipewall/stream/stream.h"

namespace pipewall::detail {

/// Connects a client socket (sender, replayer, subscriber) to `endpoint`, as a CURVE client of
/// `server_key` with `secret_key` when they are given. Throws IoError naming `where` and the
/// endpoint when ZeroMQ cannot connect.
inline void ConnectClient(zmq::socket_t& socket, const std::string& endpoint,
                          const std::string& server_key, const std::string& secret_key,
                          const std::string& where) {
    if (!server_key.empty()) {
        socket.set(zmq::sockopt::curve_serverkey, server_key);
        socket.set(zmq::sockopt::curve_secretkey, secret_key);
        socket.set(zmq::sockopt::curve_publickey, CurvePublicKey(secret_key));
    }
    try {
        socket.connect(endpoint);
    } catch (const zmq::error_t& e) {
        throw IoError(where + ": cannot connect " + endpoint + ", got " + e.what());
    }
}

}  // namespace pipewall::detail
