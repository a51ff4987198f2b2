#pragma once
// Driving the two servos through a Session: commands checked against the limits,
// the 250 Hz reference stream on absolute deadlines (Clock::sleep_until, i.e.
// clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) on a SteadyClock), late-tick and
// jitter statistics, cancellation by a flag, link-lost stop, and the safe stop
// (rate 0, then hold the measured angle).

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <gimbal/export.hpp>
#include <gimbal/servo_command.hpp>
#include <gimbal/session.hpp>

namespace gimbal {

struct ControlOptions {
  ControlLimits limits;
  ZeroOffsets zero;
  double tick_rate_hz = 250.0;
  // A tick is late when it starts more than this after its deadline.
  std::int64_t late_threshold_ns = 1'000'000;
  // Safe stop: rate 0 for this long (the servos brake), then hold the measured angle.
  double brake_s = 0.3;
  double hold_s = 0.1;  // hold references sent for this long before returning
  // Longest write of one reference [ms] (a blocked link fails the tick, not the loop).
  std::int64_t write_timeout_ms = 20;
  // false: a source that ends leaves its last command in force (e.g. an angle hold)
  // instead of the safe stop; cancellation, link loss and limits still stop.
  bool safe_stop_when_finished = true;
  // > 0: run() asks for SCHED_FIFO at this priority (1…99) for its thread, best
  // effort (needs CAP_SYS_NICE or an rtprio limit); RunSummary::realtime says whether
  // it took. The previous policy is restored when run() returns.
  int realtime_priority = 0;

  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

// Tick timing over a run: latency = start of the tick − its absolute deadline.
struct TickStats {
  std::uint64_t ticks = 0;
  std::uint64_t late_ticks = 0;  // latency > late_threshold_ns
  double p50_ms = 0.0, p99_ms = 0.0, max_ms = 0.0;
  std::uint64_t send_failures = 0;
};

// Collects tick latencies in constant memory (hours at 250 Hz cost nothing more):
// 1 µs bins up to 20 ms, the rarer longer ones kept exactly; quantiles are exact
// to the microsecond.
class GIMBAL_EXPORT JitterStats {
 public:
  JitterStats();
  void add(std::int64_t latency_ns, std::int64_t late_threshold_ns);
  TickStats summary() const;
  void reserve(std::size_t) {}

 private:
  static constexpr std::int64_t kBinNs = 1'000;
  static constexpr std::size_t kBins = 20'000;
  std::vector<std::uint32_t> bins_;     // latency / kBinNs, negatives in bin 0
  std::vector<std::int64_t> long_ns_;   // ≥ kBins · kBinNs
  std::uint64_t n_ = 0, late_ = 0;
  std::int64_t max_ns_ = 0;
};

enum class StopReason {
  finished,   // the source ended
  cancelled,  // the cancel flag was set (a signal)
  link_lost,  // no telemetry for link_lost_ms, or the stream failed
  limit,      // a command broke a limit (nothing of it was sent)
  time_limit, // run() was given a duration and it passed
  device_fault,  // the gateway reset or a servo stopped answering (Session::device_fault)
};
GIMBAL_EXPORT std::string_view to_string(StopReason r) noexcept;
GIMBAL_EXPORT std::optional<StopReason> parse_stop_reason(std::string_view s) noexcept;

struct TickInfo {
  std::int64_t tick = 0;
  double t_s = 0.0;            // tick / rate
  std::int64_t deadline_ns = 0;
  std::int64_t latency_ns = 0;
};

// What to send at a tick; nullopt ends the run.
using CommandSource = std::function<std::optional<GimbalCommand>(const TickInfo&)>;
// Called after each tick's reference went out (progress, recording); must be quick.
using TickObserver = std::function<void(const TickInfo&, const GimbalCommand&)>;

struct RunSummary {
  StopReason reason = StopReason::finished;
  std::string message;  // why it stopped, for people
  TickStats timing;
  double elapsed_s = 0.0;
  bool safe_stop_done = false;
  bool realtime = false;                    // the loop ran under SCHED_FIFO
  GIMBAL_EXPORT std::string brief() const;  // one line
};

// Not thread-safe: one thread drives a Controller. The Session may have its receiver
// running (the normal case) or not (tests: the loop then pumps while it waits).
class GIMBAL_EXPORT Controller {
 public:
  // Throws std::invalid_argument when options fail validate().
  Controller(Session& session, ControlOptions options = {});
  // Makes the servos safe (safe_stop) when any motion was commanded; never throws.
  ~Controller();
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // One reference now. Errc::invalid_data when a limit is broken (nothing sent),
  // the stream's errors otherwise.
  Result<void> send(const GimbalCommand& c);

  // Streams source(tick) at tick_rate_hz on absolute deadlines until it returns
  // nullopt, `cancel` is set (non-zero), the link is lost, the device faults, or a
  // command breaks a limit; then safe_stop(). `cancel` may be nullptr.
  RunSummary run(const CommandSource& source, const std::atomic<int>* cancel = nullptr,
                 const TickObserver& observer = {});

  // Rate 0 on every driven servo for brake_s, then angle hold at the measured angle
  // (when telemetry is there; else rate 0 stays). Returns whether the hold was sent.
  bool safe_stop();

  const ControlOptions& options() const noexcept { return o_; }
  std::uint8_t config_counter() const noexcept { return config_counter_; }

 private:
  Result<void> send_checked(const GimbalCommand& c);
  void stream_for(const GimbalCommand& c, double duration_s);

  Session& session_;
  ControlOptions o_;
  std::uint8_t config_counter_ = 0;
  bool moved_ = false;
  GimbalCommand last_;
};

}  // namespace gimbal
