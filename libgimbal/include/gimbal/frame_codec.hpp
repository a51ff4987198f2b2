#pragma once
// Framing of the PC ⇄ gateway UART link (docs/protocol.md, "Frame"):
//
//   A5 5A | version | type | seq | len | payload[len] | crc16 (LE)
//
// CRC-16/CCITT-FALSE over version…payload. Every multi-byte field is little-endian;
// every signed field is offset-binary (value + 2^(bits−1), sent unsigned), as in the
// seed. `seq` counts per type (each type is one stream, per direction), so the
// receiver counts frames lost on the way, including those the sender dropped for a
// full buffer (the sender assigns seq before queueing).
//
// Pure code: no I/O, no allocation; every function is safe on any input bytes.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <type_traits>

#include <gimbal/export.hpp>
#include <gimbal/protocol.hpp>
#include <imucal/error.hpp>

namespace gimbal {

inline constexpr std::uint8_t kSync0 = 0xA5;
inline constexpr std::uint8_t kSync1 = 0x5A;
inline constexpr std::size_t kFrameHeaderBytes = 6;
inline constexpr std::size_t kFrameCrcBytes = 2;
inline constexpr std::size_t kFrameOverheadBytes = kFrameHeaderBytes + kFrameCrcBytes;
// A longer `len` is a header error: it bounds how long a false sync can stall resync.
inline constexpr std::size_t kMaxPayloadBytes = 96;
inline constexpr std::size_t kMaxFrameBytes = kFrameOverheadBytes + kMaxPayloadBytes;

using FrameBuffer = std::array<std::uint8_t, kMaxFrameBytes>;

// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor
// (check value of "123456789" is 0x29B1). Pass a previous result as `crc` to continue.
GIMBAL_EXPORT std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> bytes,
                                              std::uint16_t crc = 0xFFFF) noexcept;

// A frame that passed sync, version, length and CRC. `payload` points into the
// decoder's buffer or the caller's input and is valid only during the callback.
struct FrameView {
  std::uint8_t type = 0;  // raw byte: may be a type this version does not know
  std::uint8_t seq = 0;
  std::span<const std::uint8_t> payload;
};

// Writes one frame into `out`; returns its size (kFrameOverheadBytes + payload size).
// Throws std::invalid_argument if payload exceeds kMaxPayloadBytes or `out` is too small.
GIMBAL_EXPORT std::size_t encode_frame(std::uint8_t type, std::uint8_t seq,
                                       std::span<const std::uint8_t> payload,
                                       std::span<std::uint8_t> out);

// Writes a message's payload (no header, no CRC) into `out`; returns its size.
// Throws std::invalid_argument if `out` is too small or a field breaks its
// documented range (calibration chunk length 1…64, offset + length ≤ total).
GIMBAL_EXPORT std::size_t encode_payload(const Message& m, std::span<std::uint8_t> out);

// encode_payload + encode_frame with the message's type.
GIMBAL_EXPORT std::size_t encode_message(const Message& m, std::uint8_t seq, std::span<std::uint8_t> out);

// Payload → message. Errc::unsupported for an unknown type byte, Errc::invalid_data
// for a payload length that does not match the type or a field out of range.
GIMBAL_EXPORT imucal::Result<Message> decode_message(const FrameView& frame);

// Keeps one sequence counter per type, as a sender does. Not thread-safe.
class GIMBAL_EXPORT FrameEncoder {
 public:
  // Encodes `m` with its type's next seq and advances that counter.
  std::size_t encode(const Message& m, std::span<std::uint8_t> out);
  std::uint8_t next_seq(MessageType t) const noexcept { return seq_[static_cast<std::uint8_t>(t)]; }
  void reset() noexcept { seq_.fill(0); }

 private:
  std::array<std::uint8_t, 256> seq_{};
};

struct DecoderStats {
  std::uint64_t bytes_fed = 0;
  std::uint64_t good = 0;           // frames delivered (valid CRC)
  std::uint64_t corrupt = 0;        // header_errors + crc_errors
  std::uint64_t header_errors = 0;  // sync seen but version or len invalid
  std::uint64_t crc_errors = 0;
  std::uint64_t dropped = 0;        // frames missing by per-type seq gaps (mod 256)
  std::uint64_t duplicates = 0;     // a type's seq repeated
  std::uint64_t bytes_discarded = 0;  // bytes not part of a delivered frame
  friend bool operator==(const DecoderStats&, const DecoderStats&) = default;
};

// Byte stream → frames. Resynchronises after garbage, partial frames and bit errors
// by rescanning for sync from the byte after any failed candidate, so an intact frame
// is never lost to a bad one before it. Holds at most one partial frame
// (kMaxFrameBytes) and never allocates. Not thread-safe; the handler must not call
// back into the same decoder (std::logic_error). An exception from the handler
// propagates and drops the decoder's partial frame.
//
// Drop counting: per type, a seq step of d > 1 counts d − 1 drops; a step of 0 is a
// duplicate. 256 or more consecutive losses of one type are indistinguishable from
// fewer (the device counters inside telemetry, 16-bit, still show them).
class GIMBAL_EXPORT FrameDecoder {
 public:
  FrameDecoder() noexcept;

  // Calls `on_frame(const FrameView&)` for every complete, intact frame, in order.
  template <class F>
  void feed(std::span<const std::uint8_t> bytes, F&& on_frame) {
    using Fn = std::remove_reference_t<F>;
    auto thunk = [](void* ctx, const FrameView& f) { (*static_cast<Fn*>(ctx))(f); };
    feed_impl(bytes, thunk, const_cast<void*>(static_cast<const void*>(std::addressof(on_frame))));
  }

  const DecoderStats& stats() const noexcept { return stats_; }
  std::uint64_t dropped(std::uint8_t type) const noexcept { return dropped_by_type_[type]; }
  std::size_t buffered_bytes() const noexcept { return n_; }

  // Forgets the partial frame and the seq history (e.g. after reopening the port at
  // another baud); statistics are kept. reset_stats() zeroes them.
  void reset() noexcept;
  void reset_stats() noexcept;

 private:
  using Thunk = void (*)(void*, const FrameView&);
  void feed_impl(std::span<const std::uint8_t> bytes, Thunk thunk, void* ctx);
  std::size_t scan(const std::uint8_t* p, std::size_t n, Thunk thunk, void* ctx);
  void count_seq(std::uint8_t type, std::uint8_t seq) noexcept;

  FrameBuffer buf_{};
  std::size_t n_ = 0;
  bool in_feed_ = false;
  DecoderStats stats_{};
  std::array<std::uint16_t, 256> last_seq_{};  // kNoSeq until a type is seen
  std::array<std::uint64_t, 256> dropped_by_type_{};
};

}  // namespace gimbal
