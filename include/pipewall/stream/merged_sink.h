#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pipewall/stream/stream.h"

namespace pipewall {

/// Writes a merged instant's cloud with each point's camera id as a `camera` field (uint32):
/// binary little-endian `.ply` (float x y z, uint camera) or binary `.pcd` (x y z F, camera U),
/// chosen by extension, atomically. Throws IoError on another extension or a write failure.
void WriteMergedCloud(const std::string& path, const MergedInstant& instant);

/// Where and how often a merger writes its merged clouds.
struct MergedFileSinkParams {
    std::string directory;       ///< merged_<instant>.<format> go here (created)
    std::string format = "ply";  ///< "ply" or "pcd"
    /// Every N-th released instant is written (>= 1): a VGA rig of 8 cameras merges ~29 MB a
    /// instant, more than a disk takes 30 times a second.
    std::uint64_t every = 30;
    /// Instants waiting for the writer at most (>= 1); one more is not written and counted
    /// (MergedFileSinkReport::busy) rather than slowing the merger.
    std::size_t queue = 2;

    /// Throws ConfigError `stream.merge.write: ...`.
    void Validate() const;
};

struct MergedFileSinkReport {
    std::uint64_t offered = 0;  ///< instants the merger released
    std::uint64_t written = 0;  ///< files written
    std::uint64_t busy = 0;     ///< due instants not written because the writer was behind
    std::uint64_t points = 0;   ///< points written
};

/// Writes every N-th merged instant on a thread of its own (the merger does not wait for the
/// disk).
class MergedFileSink {
   public:
    explicit MergedFileSink(MergedFileSinkParams params);
    ~MergedFileSink();
    MergedFileSink(const MergedFileSink&) = delete;
    MergedFileSink& operator=(const MergedFileSink&) = delete;

    /// Counts the instant and copies it for the writer when it is due.
    void Offer(const MergedInstant& instant);
    /// Waits for the writer; rethrows its first error (IoError naming the file).
    MergedFileSinkReport Finish();

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// A merger's republication of its instants on a ZeroMQ PUB socket. One multipart message per
/// instant: a header (instant, release time, complete/reduced, the present cameras with their
/// capture times, the missing ones), then the present cameras' frame messages as received
/// (MergerParams::keep_messages), so a subscriber gets the merged scene for ~2 MB an instant
/// instead of a 29 MB cloud.
struct MergedPublisherParams {
    std::string bind = "tcp://127.0.0.1:5556";  ///< address to bind
    /// Instants ZeroMQ queues per subscriber; beyond, that subscriber misses instants (counted
    /// as MergedPublisherReport::dropped only where ZeroMQ reports it: PUB drops silently per
    /// subscriber, so a subscriber counts its own gaps).
    int send_queue = 16;
    /// CURVE: the publisher's Z85 secret key; empty = plain TCP.
    std::string curve_secret_key;
};

struct MergedPublisherReport {
    std::uint64_t published = 0;  ///< instants handed to ZeroMQ
    std::uint64_t dropped = 0;    ///< instants ZeroMQ refused
};

class MergedPublisher {
   public:
    /// Binds; throws IoError when the address cannot be bound.
    explicit MergedPublisher(const MergedPublisherParams& params);
    ~MergedPublisher();
    MergedPublisher(const MergedPublisher&) = delete;
    MergedPublisher& operator=(const MergedPublisher&) = delete;

    /// The bound endpoint (a `*` port resolved).
    std::string endpoint() const;
    /// Publishes without blocking. Throws InputError when the instant has no messages (the
    /// merger ran without keep_messages).
    void Publish(const MergedInstant& instant);
    const MergedPublisherReport& report() const;

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// A published instant as a subscriber receives it.
struct ReceivedInstant {
    std::uint64_t sequence = 0;
    std::int64_t release_ns = 0;
    bool complete = false;
    bool reduced = false;
    std::vector<std::uint32_t> cameras_present;
    std::vector<std::int64_t> capture_ns;  ///< of each present camera's frame
    std::vector<std::uint32_t> cameras_missing;
    std::vector<std::vector<std::uint8_t>> messages;  ///< frame messages, cameras_present order
};

/// A SUB socket on a MergedPublisher.
struct MergedSubscriberParams {
    std::string connect = "tcp://127.0.0.1:5556";  ///< publisher address
    /// Published instants queued here before ZeroMQ drops new ones (>= 1).
    int receive_queue = 64;
    /// Larger messages are never received (ZeroMQ drops the connection first), bytes (> 0).
    std::size_t max_message_bytes = std::size_t(256) << 20;
    /// CURVE: the publisher's Z85 public key; empty = plain TCP. Needs curve_secret_key too.
    std::string curve_server_key;
    std::string curve_secret_key;  ///< CURVE: this subscriber's Z85 secret key
};

class MergedSubscriber {
   public:
    /// Connects; throws ConfigError on bad params, IoError when the address is unusable.
    explicit MergedSubscriber(const MergedSubscriberParams& params);
    ~MergedSubscriber();
    MergedSubscriber(const MergedSubscriber&) = delete;
    MergedSubscriber& operator=(const MergedSubscriber&) = delete;

    /// Waits up to `timeout_ms` for one published message; false when none came. Its parts go
    /// to `parts` (ParseMergedMessage).
    bool Receive(std::vector<std::vector<std::uint8_t>>& parts, int timeout_ms);

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// Parses the parts of one published message. Throws IoError `stream.subscribe: ...` on a
/// malformed header or a part count that does not match it.
ReceivedInstant ParseMergedMessage(std::vector<std::vector<std::uint8_t>> parts);

/// The merged cloud of a received instant: its frames decoded and moved by their poses, camera by
/// camera (MergedInstant::cloud's order and values). Throws IoError on a malformed frame.
MergedInstant AssembleReceived(const ReceivedInstant& received);

}  // namespace pipewall
