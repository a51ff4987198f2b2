#include <gtest/gtest.h>

#include <cmath>

#include <gimbal/memory_pipe.hpp>
#include <gimbal/session.hpp>

#include "fake_gateway.hpp"

namespace gimbal {
namespace {

using testing::FakeGateway;
using testing::FakeGatewayScript;
using testing::SteppingClock;

struct Rig {
  explicit Rig(FakeGatewayScript script = {}, int chunk_bytes = 0) {
    MemoryPipeOptions o;
    o.clock = &clock;
    o.chunk_bytes = chunk_bytes;
    pipe = make_memory_pipe(o);
    gateway = std::make_unique<FakeGateway>(*pipe.device, clock, script);
  }
  SteppingClock clock;
  MemoryPipe pipe;
  std::unique_ptr<FakeGateway> gateway;
};

constexpr std::int64_t kMs = 1'000'000;

TEST(Session, HandshakeReadsGatewayInfoAndAsksForTelemetry) {
  Rig rig(FakeGatewayScript{.telemetry = TelemetryMode::reduced});
  SessionOptions o;
  o.telemetry = TelemetryMode::full;
  auto s = Session::connect(std::move(rig.pipe.host), o);
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ((*s)->gateway_info().baud_bps, 1000000u);
  EXPECT_EQ((*s)->gateway_info().tx_buffer_bytes, 512u);
  EXPECT_EQ((*s)->telemetry_mode(), TelemetryMode::full);
  EXPECT_EQ(rig.gateway->hellos, 1);
  EXPECT_EQ(rig.gateway->link_configs, 1);
  EXPECT_EQ(rig.gateway->mode(), TelemetryMode::full);
}

TEST(Session, KeepsTheGatewaysModeWhenItAlreadyMatches) {
  Rig rig;
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s);
  EXPECT_EQ(rig.gateway->link_configs, 0);
}

TEST(Session, RetriesHelloUntilAnswered) {
  Rig rig(FakeGatewayScript{.ignore_hellos = 2});
  SessionOptions o;
  o.retries = 2;
  o.request_timeout_ms = 50;
  auto s = Session::connect(std::move(rig.pipe.host), o);
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ(rig.gateway->hellos, 3);
  // Two full timeouts went by before the third hello (read in 1 ms slices).
  EXPECT_GE(rig.clock.now_ns(), 100 * kMs);
  EXPECT_LE(rig.clock.now_ns(), 103 * kMs);  // + the round trips of hello and the watchdog setting
}

TEST(Session, TimesOutAfterEveryAttempt) {
  Rig rig(FakeGatewayScript{.ignore_hellos = 3});
  SessionOptions o;
  o.retries = 2;
  o.request_timeout_ms = 50;
  auto s = Session::connect(std::move(rig.pipe.host), o);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, imucal::Errc::timeout);
  EXPECT_NE(s.error().message.find("3 attempts of 50 ms"), std::string::npos) << s.error().message;
  EXPECT_EQ(rig.clock.now_ns(), 150 * kMs);
}

TEST(Session, RefusedLinkConfigIsADeviceNack) {
  Rig rig(FakeGatewayScript{.link_config_answer = AckStatus::bad_value, .telemetry = TelemetryMode::reduced});
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, imucal::Errc::device_nack);
  EXPECT_NE(s.error().message.find("bad_value"), std::string::npos) << s.error().message;
}

TEST(Session, UnansweredRequestRetriesWithNewSequenceNumbers) {
  Rig rig(FakeGatewayScript{.link_config_answer = std::nullopt, .telemetry = TelemetryMode::reduced});
  SessionOptions o;
  o.retries = 1;
  auto s = Session::connect(std::move(rig.pipe.host), o);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, imucal::Errc::timeout);
  EXPECT_EQ(rig.gateway->link_configs, 2);
}

TEST(Session, RefusesAnotherProtocolVersion) {
  Rig rig(FakeGatewayScript{.protocol_version = 2});
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, imucal::Errc::unsupported);
}

TEST(Session, ConvertsFullTelemetryToPairedSamplesInSi) {
  Rig rig;
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s);
  Session& session = **s;
  const std::int64_t t0 = rig.clock.now_ns();
  ASSERT_TRUE(session.send(Reference{1, {ControlMode::rate, 90000}, {ControlMode::angle, 45000}}, t0 + kMs));
  session.wait_until(t0 + 1000 * kMs);
  std::vector<TelemetrySample> got;
  session.take_samples(got);
  // 250 ticks in a second, less the ones still waiting for their partners.
  ASSERT_GE(got.size(), 246u);
  ASSERT_LE(got.size(), 252u);
  const TelemetrySample& a = got[got.size() - 2];
  const TelemetrySample& b = got.back();
  EXPECT_NEAR(b.t_device_s - a.t_device_s, 0.004, 1e-9);
  ASSERT_TRUE(b.y.valid);
  EXPECT_NEAR(b.y.t_device_s - b.t_device_s, 150e-6, 1e-9);
  EXPECT_EQ(b.x.mode, ControlMode::rate);
  EXPECT_NEAR(b.x.rate_ref_rad_s, std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(b.x.rate_meas_rad_s, std::numbers::pi / 2, 1e-12);
  EXPECT_TRUE(std::isnan(b.x.angle_ref_rad));
  EXPECT_EQ(b.y.mode, ControlMode::angle);
  EXPECT_NEAR(b.y.angle_ref_rad, std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(b.y.angle_meas_rad, std::numbers::pi / 4, units::kRadPerTick);
  EXPECT_NEAR(b.x.current_a, 0.100, 1e-12);
  EXPECT_NEAR(b.y.pwm_duty, -0.040, 1e-12);
  // The x angle advances 90 deg/s: 0.36 deg per tick (within one encoder count).
  double step = b.x.angle_meas_rad - a.x.angle_meas_rad;
  EXPECT_NEAR(step, 0.36 * std::numbers::pi / 180, units::kRadPerTick * 1.01);
  ASSERT_TRUE(b.imu.valid);
  EXPECT_TRUE(b.imu.fresh);
  EXPECT_NEAR(b.imu.t_device_s - b.t_device_s, 0.001, 1e-9);
  EXPECT_EQ(b.imu.data_index, static_cast<std::uint16_t>(a.imu.data_index + 1));
  EXPECT_EQ(b.imu.acc1_lsb[2], 16384);
  EXPECT_NEAR(b.imu.temp_mpu6050_c, 37.53, 1e-12);
  EXPECT_NEAR(b.imu.temp_l3g4200d_c, 28.0, 1e-12);
  EXPECT_NEAR(b.imu.abs_p_pa, 101325.0, 1e-9);
  EXPECT_NEAR(b.imu.abs_p_temp_c, 25.12, 1e-12);

  const LinkHealth h = session.health();
  EXPECT_TRUE(h.up) << h.down_reason;
  EXPECT_NEAR(h.frames_per_s, 751, 15);  // 3 × 250 + status at 1 Hz
  EXPECT_NEAR(h.samples_per_s, 250, 5);
  EXPECT_NEAR(h.imu_samples_per_s, 250, 5);
  EXPECT_EQ(h.decoder.corrupt, 0u);
  EXPECT_EQ(h.decoder.dropped, 0u);
  EXPECT_EQ(h.assembler.unpaired_y, 0u);
  ASSERT_TRUE(h.gateway);
  EXPECT_EQ(h.gateway->config_counter, 1);
}

TEST(Session, RatesCountABacklogAtTheGatewaysSampleRate) {
  // gimbal-ctl status right after connecting read 359 servo ticks/s from a 250 Hz
  // gateway: telemetry that waited in the link was read at once, inside the last
  // second of arrival that the rates count.
  Rig rig;
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s);
  Session& session = **s;
  const std::int64_t t0 = rig.clock.now_ns();
  rig.clock.sleep_until(t0 + 1500 * kMs);  // the gateway streams, nobody reads: a backlog
  session.wait_until(t0 + 2550 * kMs);     // drained at once, then 1.05 s as it comes
  const LinkHealth h = session.health();
  ASSERT_TRUE(h.up) << h.down_reason;
  // Counted over the PC's last second this read 592/s (the backlog but its first
  // 4 KiB read, plus the live ticks). Over the gateway time the counted ticks span:
  // 250/s up to one tick at either end of a >= 1 s window, +-2/s.
  EXPECT_NEAR(h.samples_per_s, 250, 2);
  EXPECT_NEAR(h.imu_samples_per_s, 250, 2);
  EXPECT_NEAR(h.frames_per_s, 751, 15);  // 3 x 250 + status at 1 Hz, as above
}

TEST(Session, CountsDroppedFrames) {
  Rig rig(FakeGatewayScript{.skip_every_nth_x = 10});
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s);
  (*s)->wait_until(rig.clock.now_ns() + 1000 * kMs);
  const LinkHealth h = (*s)->health();
  // Gaps are seen once the next frame of the stream arrives.
  EXPECT_GE(h.decoder.dropped, rig.gateway->x_frames_skipped - 1);
  EXPECT_LE(h.decoder.dropped, rig.gateway->x_frames_skipped);
  EXPECT_EQ(h.assembler.servo_x_lost, h.decoder.dropped);
  EXPECT_GE(rig.gateway->x_frames_skipped, 24u);
}

TEST(Session, LinkIsLostAfter100msWithoutTelemetry) {
  Rig rig(FakeGatewayScript{.telemetry_until_ns = 500 * kMs});
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s);
  Session& session = **s;
  session.wait_until(496 * kMs + 1);  // the last tick, 496 ms, has been sent and read
  EXPECT_TRUE(session.check_link());
  session.wait_until(596 * kMs);
  EXPECT_TRUE(session.check_link()) << "100 ms after the last frame is still within the limit";
  session.wait_until(597 * kMs);
  auto down = session.check_link();
  ASSERT_FALSE(down);
  EXPECT_EQ(down.error().code, imucal::Errc::link_lost);
  EXPECT_NE(down.error().message.find("no telemetry for"), std::string::npos);
  EXPECT_FALSE(session.health().up);
}

TEST(Session, HangupIsLinkLost) {
  Rig rig;
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s);
  rig.gateway.reset();
  rig.pipe.device->close();
  auto r = (*s)->pump(rig.clock.now_ns() + 10 * kMs);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, imucal::Errc::link_lost);
  auto link = (*s)->check_link();
  ASSERT_FALSE(link);
  EXPECT_NE(link.error().message.find("hung up"), std::string::npos) << link.error().message;
}

TEST(Session, AssemblesReducedTelemetryAtHalfRate) {
  Rig rig(FakeGatewayScript{.telemetry = TelemetryMode::reduced}, 62);
  SessionOptions o;
  o.telemetry = std::nullopt;
  auto s = Session::connect(std::move(rig.pipe.host), o);
  ASSERT_TRUE(s);
  Session& session = **s;
  ASSERT_TRUE(session.send(Reference{3, {ControlMode::rate, -45000}, {ControlMode::none, 0}}, rig.clock.now_ns() + kMs));
  session.wait_until(rig.clock.now_ns() + 2000 * kMs);
  std::vector<TelemetrySample> got;
  session.take_samples(got);
  ASSERT_NEAR(static_cast<double>(got.size()), 250.0, 3.0);
  const auto& b = got.back();
  EXPECT_NEAR(b.t_device_s - got[got.size() - 2].t_device_s, 0.008, 1e-9);
  EXPECT_TRUE(b.y.valid);
  EXPECT_NEAR(b.x.rate_meas_rad_s, -std::numbers::pi / 4, 1e-12);  // 0.1 deg/s resolution: exact here
  EXPECT_EQ(b.x.mode, ControlMode::rate);                          // from the 5 Hz full frame
  EXPECT_LE(b.x.detail_age_s, 0.2 + 1e-9);
  EXPECT_NEAR(b.imu.temp_mpu6050_c, 37.53, 1e-12);
  EXPECT_TRUE(b.imu.fresh);
  EXPECT_TRUE(session.check_link());
  EXPECT_EQ(session.health().assembler.imu_lost, 0u);
}

}  // namespace
}  // namespace gimbal
