#pragma once
// The live feed: the process that drives the gimbal publishes its decoded telemetry
// on a local socket, so others can watch a running job without opening the device
// a second time (a second open of a serial port corrupts both streams).
//
// An abstract Unix-domain SOCK_SEQPACKET socket (Linux; no file to clean up, gone
// when the publisher exits) named from the device: live_feed_name(). One writer,
// any number of readers, each of the same user (or root; SO_PEERCRED).
// The writer never waits on a reader: every send is MSG_DONTWAIT; a reader whose
// socket buffer is full misses that message, which is counted for that reader and
// told to it in the next status message. publish() runs on a thread of its own
// (the recorder's drain thread, or start()'s), never on the 250 Hz loop.
//
// Messages (one datagram each, host byte order: the socket is local):
//   hello   once on connect: device, job, telemetry mode, row rate, the writer's pid
//   samples a batch of TelemetrySample with the feed's sequence number of the first
//   status  about once a second: link health and what this reader missed

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <gimbal/export.hpp>
#include <gimbal/session.hpp>
#include <gimbal/telemetry.hpp>

namespace gimbal {

// The abstract socket name (without the leading NUL) of the feed of a device, e.g.
// "gimbal-imucal/live/serial:/dev/pts/3" (the tty path resolved through symlinks)
// or "gimbal-imucal/live/sim:4242" (the in-process sim, by the publisher's pid).
// `device` is a device URI (device_uri.hpp); Errc::parse_error when it is none.
GIMBAL_EXPORT Result<std::string> live_feed_name(std::string_view device, int sim_pid = 0);
inline constexpr std::string_view kLiveFeedPrefix = "gimbal-imucal/live/";
// The feeds published on this machine now (from /proc/net/unix), names as above.
GIMBAL_EXPORT std::vector<std::string> list_live_feeds();

struct LiveHello {
  std::string device;  // the connection's description
  std::string job;     // "profile calibration.txt (PERIODIC, 12 rows)"
  TelemetryMode telemetry = TelemetryMode::full;
  double rate_hz = 250.0;  // rows per second in the feed
  std::int64_t pid = 0;
};

struct LiveStatus {
  double job_t_s = 0.0;     // device time since the first sample
  bool link_up = false;
  double frames_per_s = 0.0;
  std::uint64_t corrupt = 0, dropped = 0;  // the session's decoder counters
  std::uint64_t samples_published = 0;     // feed samples so far
  std::uint64_t missed_messages = 0;       // this reader's messages not sent (its buffer was full)
  std::uint64_t missed_samples = 0;        // the samples in them
};

struct LiveSamples {
  std::uint64_t first_seq = 0;  // feed sequence number of samples[0] (counts from 0)
  std::vector<TelemetrySample> samples;
};

using LiveMessage = std::variant<LiveHello, LiveSamples, LiveStatus>;

// Wire format, for the reader and tests. decode: Errc::parse_error for a datagram
// that is not a whole message of this version.
GIMBAL_EXPORT std::vector<std::uint8_t> encode_live_message(const LiveMessage& m);
GIMBAL_EXPORT Result<LiveMessage> decode_live_message(std::span<const std::uint8_t> datagram);

struct LiveFeedOptions {
  std::string name;  // live_feed_name()
  LiveHello hello;
  // Socket send buffer asked for per reader (the kernel caps it at wmem_max).
  int send_buffer_bytes = 1 << 20;
  std::size_t max_readers = 16;
  std::size_t max_samples_per_message = 32;
};

struct LiveFeedStats {
  std::uint64_t samples = 0;         // published
  std::uint64_t readers_total = 0;   // accepted since open
  std::size_t readers_now = 0;
  std::uint64_t readers_refused = 0;  // another user, or max_readers
  std::uint64_t missed_messages = 0;  // over all readers
};

// publish()/publish_status() from one thread at a time; stats() from any.
class GIMBAL_EXPORT LiveFeed {
 public:
  // Binds and listens. Errc::busy when another process publishes that name,
  // Errc::io_error otherwise.
  static Result<std::unique_ptr<LiveFeed>> open(const LiveFeedOptions& options);
  ~LiveFeed();  // stop(), closes every reader; never throws
  LiveFeed(const LiveFeed&) = delete;
  LiveFeed& operator=(const LiveFeed&) = delete;

  const std::string& name() const noexcept;
  // Accepts waiting readers, then sends the samples (batched) to each; never blocks.
  void publish(std::span<const TelemetrySample> samples);
  // Sends the status (each reader gets its own missed counts); never blocks.
  void publish_status(LiveStatus status);
  // Status from the session's health, at most once per second of host time.
  void publish_health_if_due(const Session& session);
  LiveFeedStats stats() const;

  // When nobody else takes the session's samples (no recording): a thread drains
  // session.take_samples() every 20 ms and publishes them.
  void start(Session& session);
  void stop() noexcept;

 private:
  struct Impl;
  explicit LiveFeed(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// One reader of a feed.
class GIMBAL_EXPORT LiveFeedReader {
 public:
  // Errc::unavailable when no feed has that name (nothing running on that device).
  static Result<std::unique_ptr<LiveFeedReader>> connect(const std::string& name);
  ~LiveFeedReader();
  LiveFeedReader(const LiveFeedReader&) = delete;
  LiveFeedReader& operator=(const LiveFeedReader&) = delete;

  // The next message within timeout_ms: nullopt on timeout; Errc::link_lost when
  // the publisher closed the feed (the job ended); Errc::parse_error for a bad one.
  Result<std::optional<LiveMessage>> next(int timeout_ms);
  int fd() const noexcept { return fd_; }

 private:
  explicit LiveFeedReader(int fd) : fd_(fd) {}
  int fd_ = -1;
  std::vector<std::uint8_t> buf_;
};

}  // namespace gimbal
