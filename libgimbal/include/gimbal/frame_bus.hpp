#pragma once
// A CAN frame transport (SocketCAN socket, in-memory bus). The CAN-side session
// sends and receives gimbal::CanFrame through this interface only.

#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

#include <gimbal/can_frame.hpp>
#include <gimbal/clock.hpp>
#include <gimbal/export.hpp>
#include <imucal/error.hpp>

namespace gimbal {

using imucal::Errc;
using imucal::Error;
using imucal::Result;

// SocketCAN's receive filter. A frame passes when
//   (frame.id & mask) == (id & mask)
// and, when match_format, frame.extended == extended; `invert` negates the
// match (CAN_INV_FILTER). A frame is received when it passes any filter of the
// list. CanFilter{} passes everything; an empty list passes nothing.
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
  bool extended = false;
  bool match_format = false;
  bool invert = false;

  bool matches(const CanFrame& f) const noexcept {
    bool m = (f.id & mask) == (id & mask) && (!match_format || f.extended == extended);
    return invert ? !m : m;
  }
  // One id exactly, in its own format (11-bit unless extended).
  static CanFilter exact(std::uint32_t frame_id, bool is_extended = false) noexcept {
    return {frame_id, is_extended ? 0x1FFFFFFFu : 0x7FFu, is_extended, true, false};
  }
};

inline bool passes(std::span<const CanFilter> filters, const CanFrame& f) noexcept {
  for (const CanFilter& flt : filters)
    if (flt.matches(f)) return true;
  return false;
}

// The bus error classes worth a caller's attention (per-bit protocol errors,
// which can flood a bus, are not reported).
enum class CanErrorClass {
  tx_timeout,  // the driver gave up sending (CAN_ERR_TX_TIMEOUT)
  controller,  // warning/passive levels, controller buffer overflows (CAN_ERR_CRTL)
  no_ack,      // nobody acknowledged a frame: no other node, or bitrate mismatch (CAN_ERR_ACK)
  bus_off,     // the controller left the bus (CAN_ERR_BUSOFF)
  restarted,   // the controller came back after bus-off (CAN_ERR_RESTARTED)
};
GIMBAL_EXPORT std::string_view to_string(CanErrorClass c) noexcept;
GIMBAL_EXPORT std::optional<CanErrorClass> parse_can_error_class(std::string_view s) noexcept;

struct CanErrorCounts {
  std::uint64_t tx_timeout = 0;
  std::uint64_t controller = 0;
  std::uint64_t no_ack = 0;
  std::uint64_t bus_off = 0;
  std::uint64_t restarted = 0;

  std::uint64_t& operator[](CanErrorClass c) noexcept {
    switch (c) {
      case CanErrorClass::tx_timeout: return tx_timeout;
      case CanErrorClass::controller: return controller;
      case CanErrorClass::no_ack: return no_ack;
      case CanErrorClass::bus_off: return bus_off;
      case CanErrorClass::restarted: break;
    }
    return restarted;
  }
  std::uint64_t total() const noexcept { return tx_timeout + controller + no_ack + bus_off + restarted; }
};

struct FrameBusStats {
  std::uint64_t rx_frames = 0;  // data/remote frames handed to receive()'s callers
  std::uint64_t tx_frames = 0;
  // Frames the receive queue had to drop because nobody read fast enough
  // (SocketCAN: SO_RXQ_OVFL, a count since the socket was opened).
  std::uint64_t rx_overflow_drops = 0;
  std::uint64_t tx_busy = 0;  // send() calls answered Errc::busy
  CanErrorCounts errors;      // error frames by class
};

// Thread safety: one receiving thread and one sending thread at a time; stats()
// and close() from any thread. Deadlines are absolute nanoseconds on clock().
class GIMBAL_EXPORT FrameBus {
 public:
  virtual ~FrameBus();

  // Queues one frame without waiting. Errc::busy when the transmit queue is
  // full (ENOBUFS): back-pressure, try again later. Throws std::invalid_argument
  // for a frame that cannot exist (dlc > 8, id out of range).
  virtual Result<void> send(const CanFrame& frame) = 0;

  // The next frame that passes the filters, with t_ns on clock(); std::nullopt
  // when deadline_ns passes first. Error frames are counted in stats(), not returned.
  virtual Result<std::optional<CanFrame>> receive(std::int64_t deadline_ns) = 0;

  // Replaces the receive filters (see CanFilter).
  virtual Result<void> set_filters(std::span<const CanFilter> filters) = 0;

  virtual FrameBusStats stats() const = 0;
  virtual Clock& clock() const = 0;
  // Idempotent; later calls fail with Errc::io_error. Wakes a blocked receive().
  virtual void close() noexcept = 0;
};

// Contract check shared by every implementation: throws std::invalid_argument.
GIMBAL_EXPORT void check_frame(const CanFrame& frame);

}  // namespace gimbal
