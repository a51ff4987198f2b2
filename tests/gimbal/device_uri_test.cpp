#include <gimbal/device_uri.hpp>
#include <gimbal/pty.hpp>
#include <gimbal/socketcan.hpp>

#include <gtest/gtest.h>

namespace {

using gimbal::DeviceKind;
using gimbal::DeviceUri;
using gimbal::Errc;
using gimbal::parse_device_uri;

struct Case {
  const char* text;
  DeviceKind kind;
  const char* target;
  int baud;
};

void PrintTo(const Case& c, std::ostream* os) { *os << '"' << c.text << '"'; }

class DeviceUriAccepts : public ::testing::TestWithParam<Case> {};

TEST_P(DeviceUriAccepts, ParsesKindTargetAndBaud) {
  const Case& c = GetParam();
  auto u = parse_device_uri(c.text);
  ASSERT_TRUE(u) << u.error().what();
  EXPECT_EQ(u->kind, c.kind);
  EXPECT_EQ(u->target, c.target);
  EXPECT_EQ(u->baud, c.baud);
  auto again = parse_device_uri(gimbal::to_string(*u));
  ASSERT_TRUE(again) << gimbal::to_string(*u);
  EXPECT_EQ(*again, *u);
}

INSTANTIATE_TEST_SUITE_P(
    Forms, DeviceUriAccepts,
    ::testing::Values(Case{"serial:/dev/ttyUSB0@1000000", DeviceKind::serial, "/dev/ttyUSB0", 1000000},
                      Case{"serial:/dev/ttyUSB0", DeviceKind::serial, "/dev/ttyUSB0", 115200},
                      Case{"/dev/ttyUSB1", DeviceKind::serial, "/dev/ttyUSB1", 115200},
                      Case{"/dev/ttyACM0@500000", DeviceKind::serial, "/dev/ttyACM0", 500000},
                      Case{"serial:/dev/serial/by-id/usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0@1000000",
                           DeviceKind::serial, "/dev/serial/by-id/usb-FTDI_FT232R_USB_UART_A50285BI-if00-port0",
                           1000000},
                      Case{"ftdi:A50285BI", DeviceKind::ftdi, "A50285BI", 115200},
                      Case{"ftdi:A50285BI@1000000", DeviceKind::ftdi, "A50285BI", 1000000},
                      Case{"socketcan:can0", DeviceKind::socketcan, "can0", 115200},
                      Case{"socketcan:vcan0", DeviceKind::socketcan, "vcan0", 115200},
                      Case{"sim", DeviceKind::sim, "", 115200}, Case{"sim:", DeviceKind::sim, "", 115200},
                      Case{"pty", DeviceKind::pty, "", 115200},
                      Case{"replay:runs/2013-05-01.log", DeviceKind::replay, "runs/2013-05-01.log", 115200}));

class DeviceUriRejects : public ::testing::TestWithParam<const char*> {};

TEST_P(DeviceUriRejects, WithAParseErrorListingTheForms) {
  auto u = parse_device_uri(GetParam());
  ASSERT_FALSE(u) << GetParam() << " parsed as " << gimbal::to_string(*u);
  EXPECT_EQ(u.error().code, Errc::parse_error);
  EXPECT_NE(u.error().message.find("serial:/dev/ttyUSB0[@BAUD]"), std::string::npos) << u.error().message;
  EXPECT_NE(u.error().message.find("socketcan:can0"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(Malformed, DeviceUriRejects,
                         ::testing::Values("", "usb:0403", "serial:", "serial:@115200", "/dev/ttyUSB0@",
                                           "/dev/ttyUSB0@fast", "/dev/ttyUSB0@-9600", "/dev/ttyUSB0@250000",
                                           "ftdi:", "ftdi:@115200", "socketcan:", "socketcan:can0@1000000",
                                           "socketcan:an-interface-name-too-long", "sim:fast", "pty:x",
                                           "replay:", "ttyUSB0"));

TEST(DeviceUri, KindNamesRoundTrip) {
  for (auto k : {DeviceKind::serial, DeviceKind::ftdi, DeviceKind::socketcan, DeviceKind::sim, DeviceKind::pty,
                 DeviceKind::replay})
    EXPECT_EQ(gimbal::parse_device_kind(gimbal::to_string(k)), k);
  EXPECT_EQ(gimbal::parse_device_kind("fake"), std::nullopt);
  EXPECT_NE(gimbal::device_uri_forms().find("ftdi:SERIALNO"), std::string_view::npos);
}

TEST(DeviceUri, SerialUriOpensAPtySlaveAtTheGivenBaud) {
  auto pty = gimbal::Pty::open();
  ASSERT_TRUE(pty) << pty.error().what();
  auto uri = parse_device_uri("serial:" + (*pty)->slave_path() + "@1000000");
  ASSERT_TRUE(uri);
  auto stream = gimbal::open_byte_stream(*uri);
  ASSERT_TRUE(stream) << stream.error().what();
  const std::uint8_t hello[] = {'h', 'i'};
  ASSERT_TRUE((*stream)->write_for(hello, std::chrono::seconds(5)));
  std::uint8_t buf[2] = {};
  auto n = (*pty)->master().read_for(buf, std::chrono::seconds(5));
  ASSERT_TRUE(n);
  EXPECT_GE(*n, 1u);
  EXPECT_EQ(buf[0], 'h');
}

TEST(DeviceUri, FtdiUriWithoutAMatchingGatewayIsUnavailable) {
  gimbal::DeviceOpenOptions o;
  o.usb.sysfs_root = "/nonexistent-sysfs-root";
  auto uri = parse_device_uri("ftdi:NO-SUCH-SERIAL");
  ASSERT_TRUE(uri);
  auto stream = gimbal::open_byte_stream(*uri, o);
  ASSERT_FALSE(stream);
  EXPECT_EQ(stream.error().code, Errc::unavailable);
  EXPECT_NE(stream.error().message.find("NO-SUCH-SERIAL"), std::string::npos) << stream.error().message;
}

TEST(DeviceUri, FactoriesRefuseKindsThatOtherLayersOpen) {
  for (const char* text : {"sim", "pty", "replay:x.log", "socketcan:can0"}) {
    auto stream = gimbal::open_byte_stream(*parse_device_uri(text));
    ASSERT_FALSE(stream) << text;
    EXPECT_EQ(stream.error().code, Errc::unsupported) << text;
  }
  auto bus = gimbal::open_frame_bus(*parse_device_uri("/dev/ttyUSB0"));
  ASSERT_FALSE(bus);
  EXPECT_EQ(bus.error().code, Errc::unsupported);
}

TEST(DeviceUri, SocketCanUriReportsAKernelWithoutCan) {
  if (gimbal::socketcan_probe()) GTEST_SKIP() << "this kernel has AF_CAN";
  auto bus = gimbal::open_frame_bus(*parse_device_uri("socketcan:can0"));
  ASSERT_FALSE(bus);
  EXPECT_EQ(bus.error().code, Errc::unavailable);
  EXPECT_NE(bus.error().message.find("SocketCAN unavailable"), std::string::npos) << bus.error().message;
}

}  // namespace
