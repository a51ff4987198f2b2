#pragma once
// A bidirectional byte link (a UART behind a USB-serial gateway, a PTY, an
// in-memory pipe). The protocol codec and session sit on this interface only.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>

#include <gimbal/clock.hpp>
#include <gimbal/export.hpp>
#include <imucal/error.hpp>

namespace gimbal {

using imucal::Errc;
using imucal::Error;
using imucal::Result;

struct ByteStreamStats {
  std::uint64_t rx_bytes = 0;
  std::uint64_t tx_bytes = 0;
  // UART line errors where the driver counts them (FTDI via TIOCGICOUNT);
  // `line_counters_valid` is false where it does not (PTY, in-memory pipe).
  bool line_counters_valid = false;
  std::uint64_t framing_errors = 0;
  std::uint64_t parity_errors = 0;
  std::uint64_t overrun_errors = 0;
  std::uint64_t breaks = 0;
  // In-memory pipe fault injection: bytes dropped / bit-flipped / inserted on the way *in*.
  std::uint64_t faults_dropped = 0;
  std::uint64_t faults_flipped = 0;
  std::uint64_t faults_inserted = 0;
};

// Thread safety: one reader thread and one writer thread may use a stream at
// the same time; close() may be called from either. Everything else is single-threaded.
// Deadlines are absolute nanoseconds on clock().
class GIMBAL_EXPORT ByteStream {
 public:
  virtual ~ByteStream();

  // Waits until at least one byte is available or deadline_ns passes, then
  // returns up to buf.size() bytes. Returns 0 (not an error) on timeout.
  // Errors: Errc::link_lost on hangup (peer closed, USB cable pulled), after
  // every byte that arrived before it has been read; Errc::io_error otherwise
  // (also after close()).
  virtual Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) = 0;

  // Writes all of `data` or fails: Errc::timeout when deadline_ns passes first
  // (the message says how many bytes went), Errc::link_lost on hangup.
  virtual Result<void> write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) = 0;

  // Idempotent; a peer then sees a hangup. Never throws.
  virtual void close() noexcept = 0;

  virtual ByteStreamStats stats() const = 0;
  virtual Clock& clock() const = 0;

  Result<std::size_t> read_for(std::span<std::uint8_t> buf, std::chrono::nanoseconds timeout) {
    return read(buf, clock().now_ns() + timeout.count());
  }
  Result<void> write_for(std::span<const std::uint8_t> data, std::chrono::nanoseconds timeout) {
    return write(data, clock().now_ns() + timeout.count());
  }
};

}  // namespace gimbal
