// The pure half of the SocketCAN transport (kernel structs, error frames, cmsgs),
// which needs no AF_CAN, and how open_socketcan() reports a kernel without CAN.
#include <gimbal/socketcan.hpp>

#include <gtest/gtest.h>

#include <stdexcept>

#include "../../libgimbal/src/transport/socketcan/socketcan_codec.hpp"

namespace {

namespace sc = gimbal::detail::socketcan;
using gimbal::CanFilter;
using gimbal::CanFrame;
using gimbal::Errc;

// What the kernel's can_rcv_filter() computes for one filter.
bool kernel_match(const can_filter& k, canid_t frame_id) {
  const canid_t id = k.can_id & ~CAN_INV_FILTER;
  const bool m = (frame_id & k.can_mask) == (id & k.can_mask);
  return (k.can_id & CAN_INV_FILTER) ? !m : m;
}

TEST(SocketCanCodec, KernelFiltersAgreeWithCanFilterMatching) {
  const CanFilter filters[] = {CanFilter{},
                               {0x100, 0x700, false, false, false},
                               {0x123, 0x7FF, false, true, false},
                               {0x123, 0x7FF, false, false, true},
                               CanFilter::exact(0x18FF0001, true),
                               {0x00FF0000, 0x00FF0000, true, true, false}};
  const CanFrame frames[] = {
      [] { CanFrame f; f.id = 0x123; return f; }(),
      [] { CanFrame f; f.id = 0x123; f.extended = true; return f; }(),
      [] { CanFrame f; f.id = 0x18FF0001; f.extended = true; return f; }(),
      [] { CanFrame f; f.id = 0x7FF; f.remote = true; return f; }(),
      [] { CanFrame f; f.id = 0x1FF; return f; }(),
      [] { CanFrame f; f.id = 0x12FF3456; f.extended = true; return f; }(),
  };
  for (const CanFilter& flt : filters) {
    const can_filter k = sc::to_kernel_filter(flt);
    for (const CanFrame& f : frames)
      EXPECT_EQ(kernel_match(k, sc::to_kernel_frame(f).can_id), flt.matches(f))
          << std::hex << "filter id " << flt.id << " mask " << flt.mask << ", frame " << to_string(f);
  }
}

TEST(SocketCanCodec, ExactExtendedFilterSetsTheFormatBits) {
  const can_filter k = sc::to_kernel_filter(CanFilter::exact(0x18FF0001, true));
  EXPECT_EQ(k.can_id, 0x18FF0001u | CAN_EFF_FLAG);
  EXPECT_EQ(k.can_mask, CAN_EFF_MASK | CAN_EFF_FLAG);
  EXPECT_EQ(sc::to_kernel_filters({}).size(), 0u);
}

TEST(SocketCanCodec, FramesRoundTripThroughTheKernelStruct) {
  CanFrame ext;
  ext.id = 0x1ABCDEF0;
  ext.extended = true;
  ext.dlc = 8;
  ext.data = {1, 2, 3, 4, 5, 6, 7, 8};
  const can_frame k = sc::to_kernel_frame(ext);
  EXPECT_EQ(k.can_id, 0x1ABCDEF0u | CAN_EFF_FLAG);
  EXPECT_EQ(k.len, 8);
  EXPECT_EQ(sc::from_kernel_frame(k), ext);

  CanFrame rtr;
  rtr.id = 0x321;
  rtr.remote = true;
  rtr.dlc = 4;
  const can_frame kr = sc::to_kernel_frame(rtr);
  EXPECT_EQ(kr.can_id, 0x321u | CAN_RTR_FLAG);
  EXPECT_EQ(sc::from_kernel_frame(kr), rtr);
}

TEST(SocketCanCodec, ErrorFramesAreClassifiedAndPerBitErrorsIgnored) {
  can_frame k{};
  k.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_BUSERROR;
  k.len = CAN_ERR_DLC;
  k.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  ASSERT_TRUE(sc::is_error_frame(k));
  const auto c = sc::classify_error_frame(k);
  EXPECT_EQ(c.bus_off, 1u);
  EXPECT_EQ(c.controller, 1u);
  EXPECT_EQ(c.total(), 2u);  // PROT and BUSERROR are per-bit errors: not counted

  k.can_id = CAN_ERR_FLAG | CAN_ERR_ACK | CAN_ERR_TX_TIMEOUT | CAN_ERR_RESTARTED;
  const auto c2 = sc::classify_error_frame(k);
  EXPECT_EQ(c2.no_ack, 1u);
  EXPECT_EQ(c2.tx_timeout, 1u);
  EXPECT_EQ(c2.restarted, 1u);

  can_frame data{};
  data.can_id = CAN_ERR_BUSOFF;  // a data frame whose id merely has that bit
  EXPECT_FALSE(sc::is_error_frame(data));
  EXPECT_EQ(sc::classify_error_frame(data).total(), 0u);
  EXPECT_EQ(sc::kErrorMask & (CAN_ERR_PROT | CAN_ERR_BUSERROR), 0u);
}

TEST(SocketCanCodec, ControlMessagesYieldTimestampAndDropCount) {
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t))] = {};
  msghdr msg{};
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  cmsghdr* c = CMSG_FIRSTHDR(&msg);
  c->cmsg_level = SOL_SOCKET;
  c->cmsg_type = SCM_TIMESTAMPNS;
  c->cmsg_len = CMSG_LEN(sizeof(timespec));
  const timespec ts{1'700'000'000, 123'456'789};
  std::memcpy(CMSG_DATA(c), &ts, sizeof ts);
  c = CMSG_NXTHDR(&msg, c);
  ASSERT_NE(c, nullptr);
  c->cmsg_level = SOL_SOCKET;
  c->cmsg_type = SO_RXQ_OVFL;
  c->cmsg_len = CMSG_LEN(sizeof(std::uint32_t));
  const std::uint32_t drops = 17;
  std::memcpy(CMSG_DATA(c), &drops, sizeof drops);

  const sc::RxMeta meta = sc::parse_rx_cmsgs(msg);
  ASSERT_TRUE(meta.t_realtime_ns.has_value());
  EXPECT_EQ(*meta.t_realtime_ns, 1'700'000'000'123'456'789);
  ASSERT_TRUE(meta.rxq_drops.has_value());
  EXPECT_EQ(*meta.rxq_drops, 17u);

  msghdr empty{};
  const sc::RxMeta none = sc::parse_rx_cmsgs(empty);
  EXPECT_FALSE(none.t_realtime_ns.has_value());
  EXPECT_FALSE(none.rxq_drops.has_value());
}

TEST(SocketCanCodec, WallClockStampsMoveToTheMonotonicClock) {
  // Stamp 3 ms before "now" on the wall clock → 3 ms before "now" on the monotonic clock.
  EXPECT_EQ(sc::realtime_to_monotonic(1'000'000'000'000 - 3'000'000, 1'000'000'000'000, 42'000'000), 39'000'000);
}

TEST(SocketCan, KernelWithoutAfCanIsReportedAsUnavailable) {
  auto probe = gimbal::socketcan_probe();
  if (probe) GTEST_SKIP() << "this kernel has AF_CAN; the unavailable path cannot be seen here";
  EXPECT_EQ(probe.error().code, Errc::unavailable);
  EXPECT_NE(probe.error().message.find("SocketCAN unavailable"), std::string::npos) << probe.error().message;
  gimbal::SocketCanOptions o;
  o.interface = "can0";
  auto bus = gimbal::open_socketcan(o);
  ASSERT_FALSE(bus);
  EXPECT_EQ(bus.error().code, Errc::unavailable);
  EXPECT_EQ(bus.error().file, "can0");
}

TEST(SocketCan, MissingInterfaceIsUnavailable) {
  if (auto probe = gimbal::socketcan_probe(); !probe) GTEST_SKIP() << "this kernel has no AF_CAN";
  gimbal::SocketCanOptions o;
  o.interface = "nocan42";
  auto bus = gimbal::open_socketcan(o);
  ASSERT_FALSE(bus);
  EXPECT_EQ(bus.error().code, Errc::unavailable);
}

TEST(SocketCan, InvalidOptionsThrow) {
  gimbal::SocketCanOptions o;
  EXPECT_TRUE(o.validate().has_value());  // no interface
  EXPECT_THROW((void)gimbal::open_socketcan(o), std::invalid_argument);
  o.interface = "a-name-longer-than-15";
  EXPECT_TRUE(o.validate().has_value());
  o.interface = "vcan0";
  EXPECT_FALSE(o.validate().has_value());
}

}  // namespace
