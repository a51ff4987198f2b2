// One suite, every ByteStream: the in-memory pipe and a real PTY (SerialPort on
// the slave, the raw master descriptor on the other end).
#include <gimbal/byte_stream.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/pty.hpp>
#include <gimbal/serial_port.hpp>

#include <gtest/gtest.h>

#include <chrono>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace std::chrono_literals;
using gimbal::ByteStream;
using gimbal::Errc;

// Generous bounds: the machine is shared, so only gross timing errors fail.
constexpr auto kPatience = 10s;
constexpr auto kShortTimeout = 50ms;
constexpr auto kTimeoutSlack = 5s;

struct MemoryPipeLink {
  MemoryPipeLink() : pipe(gimbal::make_memory_pipe()) {}
  ByteStream& a() { return *pipe.host; }
  ByteStream& b() { return *pipe.device; }
  void hang_up_b() { pipe.device->close(); }
  gimbal::MemoryPipe pipe;
};

struct PtyLink {
  PtyLink() {
    auto p = gimbal::Pty::open();
    if (!p) throw std::runtime_error(p.error().what());
    pty = std::move(*p);
    auto s = gimbal::SerialPort::open(pty->slave_path());
    if (!s) throw std::runtime_error(s.error().what());
    port = std::move(*s);
  }
  ByteStream& a() { return *port; }
  ByteStream& b() { return pty->master(); }
  void hang_up_b() { pty->master().close(); }
  std::unique_ptr<gimbal::Pty> pty;
  std::unique_ptr<gimbal::SerialPort> port;
};

// Reads until `n` bytes arrived, an error, or kPatience.
std::vector<std::uint8_t> read_exactly(ByteStream& s, std::size_t n) {
  std::vector<std::uint8_t> out(n);
  std::size_t got = 0;
  const std::int64_t deadline = s.clock().now_ns() + std::chrono::nanoseconds(kPatience).count();
  while (got < n && s.clock().now_ns() < deadline) {
    auto r = s.read(std::span(out).subspan(got), deadline);
    if (!r) break;
    got += *r;
  }
  out.resize(got);
  return out;
}

std::vector<std::uint8_t> bytes_of(std::string_view s) { return {s.begin(), s.end()}; }

template <class Link>
class ByteStreamContract : public ::testing::Test {
 protected:
  Link link;
};

using Links = ::testing::Types<MemoryPipeLink, PtyLink>;
TYPED_TEST_SUITE(ByteStreamContract, Links);

TYPED_TEST(ByteStreamContract, BytesRoundTripInBothDirections) {
  const auto ping = bytes_of("ping\r\n\x03\x7f\x00\xff");
  const auto pong = bytes_of(std::string("pong\x11\x13", 6));
  ASSERT_TRUE(this->link.a().write_for(ping, kPatience));
  EXPECT_EQ(read_exactly(this->link.b(), ping.size()), ping);
  ASSERT_TRUE(this->link.b().write_for(pong, kPatience));
  EXPECT_EQ(read_exactly(this->link.a(), pong.size()), pong);
  EXPECT_EQ(this->link.a().stats().tx_bytes, ping.size());
  EXPECT_EQ(this->link.a().stats().rx_bytes, pong.size());
}

TYPED_TEST(ByteStreamContract, LargeTransferArrivesCompleteAndInOrder) {
  std::vector<std::uint8_t> data(64 * 1024);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<std::uint8_t>((i * 7 + i / 256) & 0xff);
  std::vector<std::uint8_t> received;
  std::thread reader([&] { received = read_exactly(this->link.a(), data.size()); });
  const auto written = this->link.b().write_for(data, kPatience);
  reader.join();
  ASSERT_TRUE(written) << written.error().what();
  EXPECT_EQ(received, data);
}

TYPED_TEST(ByteStreamContract, ReadTimeoutReturnsZeroBytesAfterTheDeadline) {
  std::uint8_t buf[16];
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = this->link.a().read_for(buf, kShortTimeout);
  const auto elapsed = std::chrono::steady_clock::now() - t0;
  ASSERT_TRUE(r) << r.error().what();
  EXPECT_EQ(*r, 0u);
  EXPECT_GE(elapsed, kShortTimeout - 1ms);
  EXPECT_LT(elapsed, kShortTimeout + kTimeoutSlack);
}

TYPED_TEST(ByteStreamContract, PeerHangupIsReportedAsLinkLost) {
  this->link.hang_up_b();
  std::uint8_t buf[16];
  auto r = this->link.a().read_for(buf, kPatience);
  while (r && *r > 0) r = this->link.a().read_for(buf, kPatience);
  ASSERT_FALSE(r) << "read timed out instead of reporting the hangup";
  EXPECT_EQ(r.error().code, Errc::link_lost) << r.error().what();

  const auto w = this->link.a().write_for(bytes_of("x"), kPatience);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Errc::link_lost) << w.error().what();
}

TYPED_TEST(ByteStreamContract, CallsAfterCloseFailWithIoError) {
  this->link.a().close();
  this->link.a().close();  // idempotent
  std::uint8_t buf[4];
  const auto r = this->link.a().read_for(buf, kShortTimeout);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::io_error);
  const auto w = this->link.a().write_for(bytes_of("x"), kShortTimeout);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Errc::io_error);
}

TYPED_TEST(ByteStreamContract, CloseFromAnotherThreadWakesABlockedReader) {
  std::optional<gimbal::Result<std::size_t>> result;
  std::thread reader([&] {
    std::uint8_t buf[4];
    result = this->link.a().read_for(buf, 30s);
  });
  std::this_thread::sleep_for(kShortTimeout);
  const auto t0 = std::chrono::steady_clock::now();
  this->link.a().close();
  reader.join();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, kTimeoutSlack);
  ASSERT_TRUE(result.has_value());
  ASSERT_FALSE(*result);
  EXPECT_EQ(result->error().code, Errc::io_error);
}

}  // namespace
