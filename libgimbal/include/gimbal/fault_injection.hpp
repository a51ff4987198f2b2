#pragma once
// Scheduled faults for reliability tests: a ByteStream wrapper that damages the
// bytes it writes (dropped bytes, bit flips, garbage bursts) and pulls the cable
// at a set time (the peer sees a hangup; with a replug callback a new link comes
// up after the outage), plus the device-side faults the virtual gimbal plays
// (gateway reset, a servo that stops answering; VirtualGimbal::schedule_faults).
//
// A plan is written as text so a CLI can take it (`gimbal-sim --faults`,
// `gimbal-ctl --sim-faults`): comma-separated events KIND@SECONDS[:ARG]
//   drop@2:40        the next 40 bytes written from t = 2 s are lost
//   flip@2:3         one random bit is inverted in each of the next 3 bytes
//   garbage@2:64     64 random bytes go out before the next write
//   unplug@2         the cable is pulled at 2 s for good
//   unplug@2:1.5     … and plugged back 1.5 s later (a new link via the replug callback)
//   reset@2          the gateway resets: its clock, sequence numbers, link settings
//                    and session state start over (the next Reference is a new config pulse)
//   silent@2:y       servo y (or x) stops answering on CAN: no more state, references lost
//   seed=7           the random stream of flip and garbage (default 1)
// Link times are seconds on the stream's clock since the wrapper was made;
// device times are seconds of gateway time. Random choices come from
// std::mt19937_64(seed), so a plan replays exactly.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <gimbal/byte_stream.hpp>
#include <gimbal/export.hpp>
#include <gimbal/protocol.hpp>

namespace gimbal {

enum class FaultKind { drop, flip, garbage, unplug, reset, silent };
GIMBAL_EXPORT std::string_view to_string(FaultKind k) noexcept;
GIMBAL_EXPORT std::optional<FaultKind> parse_fault_kind(std::string_view s) noexcept;
// True for the faults the link wrapper plays (drop, flip, garbage, unplug).
constexpr bool is_link_fault(FaultKind k) noexcept { return k <= FaultKind::unplug; }

struct FaultEvent {
  FaultKind kind = FaultKind::drop;
  std::int64_t at_ns = 0;
  std::uint32_t bytes = 0;           // drop, flip, garbage
  std::int64_t outage_ns = -1;       // unplug: -1 for good
  ServoId servo = ServoId::x;        // silent
};

struct FaultPlan {
  std::uint64_t seed = 1;
  std::vector<FaultEvent> events;  // any order

  bool empty() const noexcept { return events.empty(); }
  GIMBAL_EXPORT FaultPlan link_faults() const;    // the events is_link_fault() selects, same seed
  GIMBAL_EXPORT FaultPlan device_faults() const;  // the others
  GIMBAL_EXPORT std::string to_text() const;      // parse() reads it back
  GIMBAL_EXPORT std::optional<std::string> validate() const;
  // Errc::parse_error naming the event and what was expected.
  GIMBAL_EXPORT static Result<FaultPlan> parse(std::string_view text);
};

// What a FaultInjectingStream did, on top of the inner stream's own counters.
struct FaultCounters {
  std::uint64_t bytes_dropped = 0;
  std::uint64_t bits_flipped = 0;
  std::uint64_t garbage_bytes = 0;
  std::uint64_t unplugs = 0;
  std::uint64_t replugs = 0;
  std::uint64_t bytes_lost_unplugged = 0;  // written while the cable was out
};

// Returns the link after a replug (e.g. a new PTY, a new memory pipe end), or
// nullptr when none could be made (the link then stays down).
using ReplugFn = std::function<std::unique_ptr<ByteStream>()>;

// Wraps the writing side of a link (for the virtual gimbal: its device end, so the
// faults hit the uplink the PC decodes). While the cable is out, writes are
// swallowed and reads time out, as a gateway's UART sees a pulled USB cable; the
// peer sees the hangup because the inner stream is closed. After the outage the
// replug callback gives the new inner stream. Thread safety as ByteStream.
class GIMBAL_EXPORT FaultInjectingStream final : public ByteStream {
 public:
  // Throws std::invalid_argument for a null stream or a plan that fails validate();
  // device faults in the plan are ignored here.
  FaultInjectingStream(std::unique_ptr<ByteStream> inner, FaultPlan plan, ReplugFn replug = {});
  ~FaultInjectingStream() override;

  Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) override;
  Result<void> write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) override;
  void close() noexcept override;
  ByteStreamStats stats() const override;
  Clock& clock() const override;

  FaultCounters counters() const;
  bool plugged() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gimbal
