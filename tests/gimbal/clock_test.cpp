#include <gimbal/clock.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <thread>

namespace {

using gimbal::FakeClock;
using gimbal::SteadyClock;

TEST(SteadyClock, SleepUntilReturnsNoEarlierThanTheDeadline) {
  SteadyClock clock;
  const std::int64_t t0 = clock.now_ns();
  const std::int64_t deadline = t0 + 2'000'000;
  clock.sleep_until(deadline);
  EXPECT_GE(clock.now_ns(), deadline);
  EXPECT_GE(clock.now_ns(), t0);
}

TEST(SteadyClock, SleepUntilAPastTimeReturnsAtOnce) {
  SteadyClock clock;
  const std::int64_t t0 = clock.now_ns();
  clock.sleep_until(t0 - 1'000'000'000);
  EXPECT_LT(clock.now_ns() - t0, 1'000'000'000);  // generous: the machine is shared
}

TEST(FakeClock, AutoAdvanceJumpsToTheDeadline) {
  FakeClock clock(1000);
  EXPECT_EQ(clock.now_ns(), 1000);
  clock.sleep_until(5000);
  EXPECT_EQ(clock.now_ns(), 5000);
  clock.sleep_until(10);  // the past: no change
  EXPECT_EQ(clock.now_ns(), 5000);
  clock.advance_ns(250);
  EXPECT_EQ(clock.now_ns(), 5250);
}

TEST(FakeClock, RefusesToGoBackwards) {
  FakeClock clock(100);
  EXPECT_THROW(clock.set_ns(99), std::invalid_argument);
  EXPECT_THROW(clock.advance_ns(-1), std::invalid_argument);
}

TEST(FakeClock, ManualModeBlocksUntilAnotherThreadAdvances) {
  FakeClock clock(0, /*auto_advance=*/false);
  std::atomic<bool> woke{false};
  std::thread sleeper([&] {
    clock.sleep_until(1'000);
    woke = true;
  });
  clock.advance_ns(500);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_FALSE(woke.load());
  clock.advance_ns(500);
  sleeper.join();
  EXPECT_TRUE(woke.load());
  EXPECT_EQ(clock.now_ns(), 1'000);
}

}  // namespace
