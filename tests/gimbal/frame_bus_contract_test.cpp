// One suite, every FrameBus: the in-memory bus always; SocketCAN only when
// GIMBAL_TEST_CAN names an interface that is up (e.g. GIMBAL_TEST_CAN=vcan0).
#include <gimbal/frame_bus.hpp>
#include <gimbal/memory_can_bus.hpp>
#include <gimbal/socketcan.hpp>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace {

using namespace std::chrono_literals;
using gimbal::CanFilter;
using gimbal::CanFrame;
using gimbal::Errc;
using gimbal::FrameBus;

constexpr std::int64_t kPatienceNs = 5'000'000'000;
constexpr std::int64_t kQuietNs = 50'000'000;  // how long "nothing arrives" is watched

CanFrame frame(std::uint32_t id, std::vector<std::uint8_t> bytes, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  f.dlc = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) f.data[i] = bytes[i];
  return f;
}

std::optional<CanFrame> receive_within(FrameBus& bus, std::int64_t timeout_ns) {
  auto r = bus.receive(bus.clock().now_ns() + timeout_ns);
  EXPECT_TRUE(r) << r.error().what();
  return r ? *r : std::nullopt;
}

struct MemoryCanLink {
  std::optional<std::string> open() {
    for (auto& e : ends) e = bus.attach();
    return std::nullopt;
  }
  gimbal::MemoryCanBus bus;
  std::unique_ptr<FrameBus> ends[3];
};

struct SocketCanLink {
  std::optional<std::string> open() {
    if (auto probe = gimbal::socketcan_probe(); !probe)
      return probe.error().message;  // "SocketCAN unavailable: this kernel has no AF_CAN support …"
    const char* name = std::getenv("GIMBAL_TEST_CAN");
    if (!name || !*name) return "set GIMBAL_TEST_CAN=<interface> (e.g. vcan0) to run against a real CAN interface";
    for (auto& e : ends) {
      gimbal::SocketCanOptions o;
      o.interface = name;
      auto bus = gimbal::open_socketcan(o);
      if (!bus) return "cannot open " + std::string(name) + ": " + bus.error().what();
      e = std::move(*bus);
    }
    return std::nullopt;
  }
  std::unique_ptr<FrameBus> ends[3];
};

template <class Link>
class FrameBusContract : public ::testing::Test {
 protected:
  void SetUp() override {
    if (auto skip = link.open()) GTEST_SKIP() << *skip;
  }
  FrameBus& a() { return *link.ends[0]; }
  FrameBus& b() { return *link.ends[1]; }
  FrameBus& c() { return *link.ends[2]; }
  Link link;
};

using Links = ::testing::Types<MemoryCanLink, SocketCanLink>;
TYPED_TEST_SUITE(FrameBusContract, Links);

TYPED_TEST(FrameBusContract, FrameReachesEveryOtherEndpointButNotTheSender) {
  const CanFrame sent = frame(0x123, {0xDE, 0xAD, 0xBE, 0xEF});
  ASSERT_TRUE(this->a().send(sent));
  EXPECT_EQ(receive_within(this->b(), kPatienceNs), sent);
  EXPECT_EQ(receive_within(this->c(), kPatienceNs), sent);
  EXPECT_EQ(receive_within(this->a(), kQuietNs), std::nullopt) << "own frames must not come back by default";
}

TYPED_TEST(FrameBusContract, ExtendedRemoteAndEmptyFramesRoundTrip) {
  CanFrame remote = frame(0x7FF, {});
  remote.remote = true;
  remote.dlc = 2;
  const std::vector<CanFrame> frames = {frame(0x1ABCDEF0, {1, 2, 3, 4, 5, 6, 7, 8}, true), remote, frame(0x000, {}),
                                        frame(0x123, {0x55}, true)};
  for (const CanFrame& f : frames) ASSERT_TRUE(this->a().send(f));
  for (const CanFrame& f : frames) EXPECT_EQ(receive_within(this->b(), kPatienceNs), f) << to_string(f);
}

TYPED_TEST(FrameBusContract, FramesKeepTheirOrder) {
  for (std::uint32_t i = 0; i < 100; ++i)
    ASSERT_TRUE(this->a().send(frame(0x100 + i, {static_cast<std::uint8_t>(i)})));
  for (std::uint32_t i = 0; i < 100; ++i) {
    auto f = receive_within(this->b(), kPatienceNs);
    ASSERT_TRUE(f.has_value()) << "frame " << i;
    EXPECT_EQ(f->id, 0x100 + i);
  }
}

TYPED_TEST(FrameBusContract, FiltersMatchIdUnderMaskAndOptionallyTheFormat) {
  const CanFilter filters[] = {
      {0x100, 0x700, false, false, false},  // any id 0x1xx, either format
      CanFilter::exact(0x18FF0001, true),   // one 29-bit id
  };
  ASSERT_TRUE(this->b().set_filters(filters));
  const CanFrame pass1 = frame(0x123, {1});
  const CanFrame pass2 = frame(0x18FF0001, {2}, true);
  const CanFrame pass3 = frame(0x155, {3}, true);  // 0x1xx matches an extended frame too: format not matched
  ASSERT_TRUE(this->a().send(frame(0x223, {9})));
  ASSERT_TRUE(this->a().send(pass1));
  ASSERT_TRUE(this->a().send(frame(0x18FF0002, {9}, true)));
  ASSERT_TRUE(this->a().send(pass2));
  ASSERT_TRUE(this->a().send(pass3));
  EXPECT_EQ(receive_within(this->b(), kPatienceNs), pass1);
  EXPECT_EQ(receive_within(this->b(), kPatienceNs), pass2);
  EXPECT_EQ(receive_within(this->b(), kPatienceNs), pass3);
  EXPECT_EQ(receive_within(this->b(), kQuietNs), std::nullopt);
}

TYPED_TEST(FrameBusContract, FormatMatchAndInvertedFilters) {
  const CanFilter std_only[] = {{0x123, 0x7FF, false, true, false}};
  ASSERT_TRUE(this->b().set_filters(std_only));
  const CanFilter not_0x123[] = {{0x123, 0x7FF, false, false, true}};
  ASSERT_TRUE(this->c().set_filters(not_0x123));
  const CanFrame standard = frame(0x123, {1});
  const CanFrame extended = frame(0x123, {2}, true);
  const CanFrame other = frame(0x321, {3});
  for (const CanFrame& f : {standard, extended, other}) ASSERT_TRUE(this->a().send(f));
  EXPECT_EQ(receive_within(this->b(), kPatienceNs), standard);
  EXPECT_EQ(receive_within(this->b(), kQuietNs), std::nullopt);
  EXPECT_EQ(receive_within(this->c(), kPatienceNs), other);
  EXPECT_EQ(receive_within(this->c(), kQuietNs), std::nullopt);
}

TYPED_TEST(FrameBusContract, EmptyFilterListReceivesNothing) {
  ASSERT_TRUE(this->b().set_filters({}));
  ASSERT_TRUE(this->a().send(frame(0x001, {1})));
  EXPECT_EQ(receive_within(this->c(), kPatienceNs), frame(0x001, {1}));
  EXPECT_EQ(receive_within(this->b(), kQuietNs), std::nullopt);
}

TYPED_TEST(FrameBusContract, ReceiveTimeoutReturnsNothingAfterTheDeadline) {
  const auto t0 = std::chrono::steady_clock::now();
  auto r = this->a().receive(this->a().clock().now_ns() + kQuietNs);
  const auto elapsed = std::chrono::steady_clock::now() - t0;
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(*r, std::nullopt);
  EXPECT_GE(elapsed, std::chrono::nanoseconds(kQuietNs) - 1ms);
  EXPECT_LT(elapsed, 5s);  // generous: the machine is shared
}

TYPED_TEST(FrameBusContract, ReceiveTimestampLiesBetweenSendAndReceive) {
  const std::int64_t before = this->b().clock().now_ns();
  ASSERT_TRUE(this->a().send(frame(0x42, {4, 2})));
  auto f = receive_within(this->b(), kPatienceNs);
  const std::int64_t after = this->b().clock().now_ns();
  ASSERT_TRUE(f.has_value());
  // Kernel stamps are wall-clock converted to monotonic: allow 1 ms for the conversion.
  EXPECT_GE(f->t_ns, before - 1'000'000);
  EXPECT_LE(f->t_ns, after + 1'000'000);
}

TYPED_TEST(FrameBusContract, StatsCountFramesBothWays) {
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(this->a().send(frame(0x10, {1})));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(receive_within(this->b(), kPatienceNs).has_value());
  EXPECT_EQ(this->a().stats().tx_frames, 3u);
  EXPECT_EQ(this->b().stats().rx_frames, 3u);
  EXPECT_EQ(this->b().stats().rx_overflow_drops, 0u);
  EXPECT_EQ(this->b().stats().errors.total(), 0u);
}

TYPED_TEST(FrameBusContract, ImpossibleFramesAreContractViolations) {
  CanFrame f = frame(0x800, {});
  EXPECT_THROW((void)this->a().send(f), std::invalid_argument);
  f = frame(0x123, {});
  f.dlc = 9;
  EXPECT_THROW((void)this->a().send(f), std::invalid_argument);
}

TYPED_TEST(FrameBusContract, CallsAfterCloseFailWithIoError) {
  this->a().close();
  this->a().close();
  auto s = this->a().send(frame(0x1, {}));
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, Errc::io_error);
  auto r = this->a().receive(this->a().clock().now_ns() + kQuietNs);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::io_error);
}

}  // namespace
