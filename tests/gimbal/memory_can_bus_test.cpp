// MemoryCanBus specifics beyond the FrameBus contract.
#include <gimbal/memory_can_bus.hpp>

#include <gtest/gtest.h>

#include <stdexcept>

namespace {

using gimbal::CanErrorClass;
using gimbal::CanFrame;
using gimbal::FakeClock;
using gimbal::MemoryCanBus;
using gimbal::MemoryCanBusOptions;
using gimbal::MemoryCanEndpointOptions;

CanFrame frame(std::uint32_t id) {
  CanFrame f;
  f.id = id;
  f.dlc = 1;
  f.data[0] = static_cast<std::uint8_t>(id);
  return f;
}

TEST(MemoryCanBus, FullReceiveQueueDropsAndCountsLikeRxqOverflow) {
  FakeClock clock;
  MemoryCanBusOptions o;
  o.rx_queue_frames = 4;
  o.clock = &clock;
  MemoryCanBus bus(o);
  auto a = bus.attach();
  auto b = bus.attach();
  for (std::uint32_t i = 0; i < 10; ++i) ASSERT_TRUE(a->send(frame(i)));
  for (std::uint32_t i = 0; i < 4; ++i) {
    auto f = b->receive(0);
    ASSERT_TRUE(f && f->has_value());
    EXPECT_EQ((*f)->id, i);  // the oldest survive, as in a socket queue
  }
  auto none = b->receive(0);
  ASSERT_TRUE(none);
  EXPECT_FALSE(none->has_value());
  EXPECT_EQ(b->stats().rx_overflow_drops, 6u);
  EXPECT_EQ(b->stats().rx_frames, 4u);
}

TEST(MemoryCanBus, TimestampsComeFromTheBusClock) {
  FakeClock clock(1'000);
  MemoryCanBusOptions o;
  o.clock = &clock;
  MemoryCanBus bus(o);
  auto a = bus.attach();
  auto b = bus.attach();
  clock.advance_ns(250);
  ASSERT_TRUE(a->send(frame(1)));
  clock.advance_ns(5'000);
  auto f = b->receive(clock.now_ns());
  ASSERT_TRUE(f && f->has_value());
  EXPECT_EQ((*f)->t_ns, 1'250);
}

TEST(MemoryCanBus, ReceiveTimeoutAdvancesAFakeClockToTheDeadline) {
  FakeClock clock;
  MemoryCanBusOptions o;
  o.clock = &clock;
  MemoryCanBus bus(o);
  auto a = bus.attach();
  auto r = a->receive(40'000'000);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->has_value());
  EXPECT_EQ(clock.now_ns(), 40'000'000);
}

TEST(MemoryCanBus, ReceiveOwnAndLoopbackOptionsFollowSocketCan) {
  MemoryCanBus bus;
  MemoryCanEndpointOptions own;
  own.receive_own = true;
  MemoryCanEndpointOptions quiet;
  quiet.loopback = false;
  auto a = bus.attach(own);
  auto q = bus.attach(quiet);
  auto b = bus.attach();
  ASSERT_TRUE(a->send(frame(7)));
  auto self = a->receive(a->clock().now_ns() + 1'000'000'000);
  ASSERT_TRUE(self && self->has_value());
  EXPECT_EQ(**self, frame(7));
  ASSERT_TRUE(q->send(frame(8)));  // loopback off: no other endpoint sees it
  auto r = b->receive(b->clock().now_ns() + 1'000'000'000);
  ASSERT_TRUE(r && r->has_value());
  EXPECT_EQ(**r, frame(7));
  r = b->receive(b->clock().now_ns() + 20'000'000);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->has_value());
}

TEST(MemoryCanBus, InjectedErrorsAreCountedByClass) {
  MemoryCanBus bus;
  auto a = bus.attach();
  auto b = bus.attach();
  bus.inject_error(CanErrorClass::bus_off);
  bus.inject_error(CanErrorClass::no_ack);
  bus.inject_error(CanErrorClass::no_ack);
  EXPECT_EQ(a->stats().errors.bus_off, 1u);
  EXPECT_EQ(b->stats().errors.no_ack, 2u);
  EXPECT_EQ(b->stats().errors.total(), 3u);
}

TEST(MemoryCanBus, EndpointsDetachWhenDestroyedAndMayOutliveTheBus) {
  std::unique_ptr<gimbal::FrameBus> survivor;
  {
    MemoryCanBus bus;
    survivor = bus.attach();
    { auto temp = bus.attach(); EXPECT_EQ(bus.endpoint_count(), 2u); }
    EXPECT_EQ(bus.endpoint_count(), 1u);
  }
  EXPECT_TRUE(survivor->send(frame(1)));
}

TEST(MemoryCanBus, InvalidOptionsThrow) {
  MemoryCanBusOptions o;
  o.rx_queue_frames = 0;
  EXPECT_TRUE(o.validate().has_value());
  EXPECT_THROW(MemoryCanBus{o}, std::invalid_argument);
}

TEST(CanErrorClass, NamesRoundTrip) {
  for (auto c : {CanErrorClass::tx_timeout, CanErrorClass::controller, CanErrorClass::no_ack, CanErrorClass::bus_off,
                 CanErrorClass::restarted})
    EXPECT_EQ(gimbal::parse_can_error_class(gimbal::to_string(c)), c);
  EXPECT_EQ(gimbal::parse_can_error_class("bit_error"), std::nullopt);
}

}  // namespace
