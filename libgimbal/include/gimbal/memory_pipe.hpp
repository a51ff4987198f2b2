#pragma once
// Two connected in-memory ByteStreams standing for a PC (host) and a USB-serial
// gateway (device), with the timing of a real link: a byte-rate cap (the baud),
// FTDI-like chunking of device→host traffic, and seeded fault injection. Time
// comes from an injected Clock, so with a FakeClock every test is exact.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <gimbal/byte_stream.hpp>
#include <gimbal/clock.hpp>
#include <gimbal/export.hpp>

namespace gimbal {

// Faults on one direction of the pipe, drawn from std::mt19937_64(seed) so a
// schedule replays exactly. Byte indices count the bytes handed to write() in
// that direction, from 0.
struct FaultSchedule {
  std::uint64_t seed = 1;
  double drop_prob = 0.0;    // the byte never arrives
  double flip_prob = 0.0;    // one random bit of the byte is inverted
  double insert_prob = 0.0;  // a random extra byte follows the byte (line noise)
  std::int64_t stall_at_byte = -1;  // the line goes quiet for stall_ms before this byte; -1: never
  std::int64_t stall_ms = 0;
  std::int64_t hangup_at_byte = -1;  // bytes [0, N) are delivered, then the link is lost both ways; -1: never

  bool any() const noexcept {
    return drop_prob > 0 || flip_prob > 0 || insert_prob > 0 || stall_at_byte >= 0 || hangup_at_byte >= 0;
  }
  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

struct MemoryPipeOptions {
  // Line rate in both directions [bit/s], 10 bits per byte (8N1); 0: unlimited.
  std::int64_t baud = 0;
  // FTDI chunking of device→host bytes: a USB packet carries up to chunk_bytes
  // payload bytes and goes out when full or latency_ms after its first byte
  // arrived (the FT232's latency timer). 0 disables chunking.
  int chunk_bytes = 62;
  int latency_ms = 16;
  FaultSchedule host_to_device;
  FaultSchedule device_to_host;
  // Not owned, must outlive the pipe; nullptr: steady_clock().
  Clock* clock = nullptr;

  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

// Both ends share one state; either may be destroyed first (that is a close()).
// write() never blocks: bytes queue without bound, each stamped with the time
// it arrives. read() returns the bytes whose arrival time has come. Closing one
// end (or an injected hangup) makes the other end's read() fail with
// Errc::link_lost once the bytes still in flight are read, and write() fail at once.
struct MemoryPipe {
  std::unique_ptr<ByteStream> host;
  std::unique_ptr<ByteStream> device;
};

// Throws std::invalid_argument when options fail validate().
GIMBAL_EXPORT MemoryPipe make_memory_pipe(const MemoryPipeOptions& options = {});

}  // namespace gimbal
