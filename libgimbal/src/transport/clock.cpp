#include <gimbal/clock.hpp>

#include <time.h>

#include <cerrno>
#include <condition_variable>
#include <mutex>
#include <stdexcept>

namespace gimbal {

Clock::~Clock() = default;

std::int64_t SteadyClock::now_ns() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

void SteadyClock::sleep_until(std::int64_t t_ns) {
  if (t_ns <= 0) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  // clock_nanosleep returns the error number itself; EINTR → sleep again to the same absolute time.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

Clock& steady_clock() {
  static SteadyClock clock;
  return clock;
}

struct FakeClock::Impl {
  mutable std::mutex mutex;
  std::condition_variable advanced;
  std::int64_t now_ns = 0;
  bool auto_advance = true;
};

FakeClock::FakeClock(std::int64_t start_ns, bool auto_advance) : impl_(std::make_unique<Impl>()) {
  impl_->now_ns = start_ns;
  impl_->auto_advance = auto_advance;
}

FakeClock::~FakeClock() = default;

std::int64_t FakeClock::now_ns() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->now_ns;
}

void FakeClock::sleep_until(std::int64_t t_ns) {
  std::unique_lock lock(impl_->mutex);
  if (impl_->now_ns >= t_ns) return;
  if (impl_->auto_advance) {
    impl_->now_ns = t_ns;
    lock.unlock();
    impl_->advanced.notify_all();
    return;
  }
  impl_->advanced.wait(lock, [&] { return impl_->now_ns >= t_ns || impl_->auto_advance; });
  if (impl_->now_ns < t_ns) impl_->now_ns = t_ns;
}

void FakeClock::advance_ns(std::int64_t dt_ns) {
  if (dt_ns < 0) throw std::invalid_argument("FakeClock::advance_ns: negative step");
  {
    std::lock_guard lock(impl_->mutex);
    impl_->now_ns += dt_ns;
  }
  impl_->advanced.notify_all();
}

void FakeClock::set_ns(std::int64_t t_ns) {
  {
    std::lock_guard lock(impl_->mutex);
    if (t_ns < impl_->now_ns) throw std::invalid_argument("FakeClock::set_ns: time cannot go backwards");
    impl_->now_ns = t_ns;
  }
  impl_->advanced.notify_all();
}

void FakeClock::set_auto_advance(bool on) {
  {
    std::lock_guard lock(impl_->mutex);
    impl_->auto_advance = on;
  }
  impl_->advanced.notify_all();
}

}  // namespace gimbal
