// SerialPort and Pty specifics beyond the ByteStream contract.
#include <gimbal/pty.hpp>
#include <gimbal/serial_port.hpp>

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <stdexcept>
#include <vector>

namespace {

using namespace std::chrono_literals;
using gimbal::Errc;
using gimbal::SerialOptions;
using gimbal::SerialPort;

std::unique_ptr<gimbal::Pty> open_pty() {
  auto p = gimbal::Pty::open();
  if (!p) throw std::runtime_error(p.error().what());
  return std::move(*p);
}

TEST(SerialPort, OpensAPtySlaveAtTheGatewayBauds) {
  auto pty = open_pty();
  for (int baud : {115200, 500000, 1000000}) {
    SerialOptions o;
    o.baud = baud;
    auto port = SerialPort::open(pty->slave_path(), o);
    ASSERT_TRUE(port) << baud << ": " << port.error().what();
    EXPECT_EQ((*port)->baud(), baud);
    EXPECT_EQ((*port)->path(), pty->slave_path());
  }
}

TEST(SerialPort, SupportedBaudsAreAscendingAndIncludeTheGatewayRates) {
  const auto bauds = SerialPort::supported_bauds();
  ASSERT_FALSE(bauds.empty());
  for (std::size_t i = 1; i < bauds.size(); ++i) EXPECT_LT(bauds[i - 1], bauds[i]);
  EXPECT_TRUE(SerialPort::is_supported_baud(115200));
  EXPECT_TRUE(SerialPort::is_supported_baud(1000000));
  EXPECT_FALSE(SerialPort::is_supported_baud(250000));
}

TEST(SerialPort, NonStandardBaudIsUnsupportedAndTheMessageListsTheRates) {
  auto pty = open_pty();
  SerialOptions o;
  o.baud = 12345;
  auto port = SerialPort::open(pty->slave_path(), o);
  ASSERT_FALSE(port);
  EXPECT_EQ(port.error().code, Errc::unsupported);
  EXPECT_NE(port.error().message.find("115200"), std::string::npos);
}

TEST(SerialPort, InvalidOptionsThrow) {
  SerialOptions o;
  o.baud = 0;
  EXPECT_TRUE(o.validate().has_value());
  EXPECT_THROW((void)SerialPort::open("/dev/null", o), std::invalid_argument);
}

TEST(SerialPort, MissingDeviceIsUnavailable) {
  auto port = SerialPort::open("/dev/ttyUSB-does-not-exist");
  ASSERT_FALSE(port);
  EXPECT_EQ(port.error().code, Errc::unavailable);
  EXPECT_EQ(port.error().file, "/dev/ttyUSB-does-not-exist");
}

TEST(SerialPort, NonTtyIsRefusedAsNotASerialPort) {
  // Not "ioctl(TIOCEXCL): Inappropriate ioctl for device": the path is the mistake.
  auto port = SerialPort::open("/dev/null");
  ASSERT_FALSE(port);
  EXPECT_EQ(port.error().code, Errc::unsupported);
  EXPECT_EQ(port.error().what(), "/dev/null: not a serial port (TTY)");
}

TEST(SerialPort, FtdiOnlyCallsFailQuietlyOnAPty) {
  auto pty = open_pty();
  auto port = SerialPort::open(pty->slave_path());  // low_latency requested by default
  ASSERT_TRUE(port) << port.error().what();
  EXPECT_FALSE((*port)->low_latency_active());
  EXPECT_FALSE((*port)->stats().line_counters_valid);
}

TEST(SerialPort, ExclusiveOpenRefusesASecondOpen) {
  if (::geteuid() == 0) GTEST_SKIP() << "TIOCEXCL does not apply to root (CAP_SYS_ADMIN)";
  auto pty = open_pty();
  auto first = SerialPort::open(pty->slave_path());
  ASSERT_TRUE(first) << first.error().what();
  auto second = SerialPort::open(pty->slave_path());
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().code, Errc::io_error);
}

TEST(SerialPort, LineIsRawWithoutEchoOrTranslation) {
  auto pty = open_pty();
  auto port = SerialPort::open(pty->slave_path());
  ASSERT_TRUE(port) << port.error().what();
  // Bytes a cooked tty would eat or change: CR, LF, ^C, ^D, ^S, ^Q, DEL, 0xFF.
  const std::vector<std::uint8_t> tricky = {'\r', '\n', 0x03, 0x04, 0x13, 0x11, 0x7f, 0xff, 0x00};
  ASSERT_TRUE(pty->master().write_for(tricky, 5s));
  std::vector<std::uint8_t> got(tricky.size());
  std::size_t n = 0;
  while (n < got.size()) {
    auto r = (*port)->read_for(std::span(got).subspan(n), 5s);
    ASSERT_TRUE(r && *r > 0);
    n += *r;
  }
  EXPECT_EQ(got, tricky);
  std::uint8_t echo[16];
  auto r = pty->master().read_for(echo, 50ms);
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 0u) << "the slave echoed input back to the master";
}

TEST(Pty, SlavePathIsADevPtsNode) {
  auto pty = open_pty();
  EXPECT_EQ(pty->slave_path().rfind("/dev/pts/", 0), 0u) << pty->slave_path();
  EXPECT_EQ(::access(pty->slave_path().c_str(), R_OK | W_OK), 0);
}

TEST(Pty, MasterSurvivesAClientClosingTheSlave) {
  auto pty = open_pty();
  {
    auto port = SerialPort::open(pty->slave_path());
    ASSERT_TRUE(port);
  }
  std::uint8_t buf[4];
  auto r = pty->master().read_for(buf, 20ms);
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(*r, 0u);
  auto again = SerialPort::open(pty->slave_path());  // a second client, after the first left
  ASSERT_TRUE(again) << again.error().what();
}

}  // namespace
