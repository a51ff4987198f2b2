#pragma once
// Time source for every deadline in libgimbal. Deadlines are absolute
// nanoseconds on the clock that a transport or session reports (`clock()`), so
// retries and partial reads never stretch a timeout.

#include <cstdint>
#include <memory>

#include <gimbal/export.hpp>

namespace gimbal {

class GIMBAL_EXPORT Clock {
 public:
  virtual ~Clock();
  // Monotonic time [ns]; the epoch is the clock's own (CLOCK_MONOTONIC for SteadyClock).
  virtual std::int64_t now_ns() const = 0;
  // Returns once now_ns() >= t_ns (immediately when t_ns is past).
  virtual void sleep_until(std::int64_t t_ns) = 0;
  // True when time passes without anybody calling sleep_until() (a real clock).
  // Waiters on other events (a condition variable) may then block for real;
  // on a fake clock they must call sleep_until() instead.
  virtual bool advances_by_itself() const noexcept = 0;
};

// CLOCK_MONOTONIC; sleeps with clock_nanosleep(TIMER_ABSTIME), so a signal or a
// late wake never drifts. Stateless and thread-safe.
class GIMBAL_EXPORT SteadyClock final : public Clock {
 public:
  std::int64_t now_ns() const override;
  void sleep_until(std::int64_t t_ns) override;
  bool advances_by_itself() const noexcept override { return true; }
};

// Manually driven time for deterministic tests. Thread-safe.
// In auto-advance mode (the default) sleep_until(t) jumps the clock to t, so a
// single-threaded test never blocks. In manual mode sleep_until(t) blocks until
// another thread advances the clock to t.
class GIMBAL_EXPORT FakeClock final : public Clock {
 public:
  explicit FakeClock(std::int64_t start_ns = 0, bool auto_advance = true);
  ~FakeClock() override;
  std::int64_t now_ns() const override;
  void sleep_until(std::int64_t t_ns) override;
  bool advances_by_itself() const noexcept override { return false; }

  void advance_ns(std::int64_t dt_ns);  // dt_ns >= 0, else std::invalid_argument
  void set_ns(std::int64_t t_ns);       // never backwards, else std::invalid_argument
  void set_auto_advance(bool on);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A process-wide SteadyClock for objects constructed without a clock. It has no
// state, so sharing it is not a hidden singleton of mutable data.
GIMBAL_EXPORT Clock& steady_clock();

}  // namespace gimbal
