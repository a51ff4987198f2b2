// The gateway's reference watchdog end to end: the messages byte for byte, the
// session's side (WatchdogConfig at connect, keep-alives while idle) against the
// scripted gateway, and the virtual gateway's side (trip, rate 0, hold, re-arm)
// on one fake time with the session and controller in front of it.
#include <gimbal/control.hpp>
#include <gimbal/frame_codec.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/session.hpp>
#include <gimbal/units.hpp>
#include <gimbal/virtual_gimbal.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

#include "cosim_rig.hpp"
#include "fake_gateway.hpp"

namespace gimbal {
namespace {

using testing::CoSimRig;
using testing::FakeGateway;
using testing::FakeGatewayScript;
using testing::SteppingClock;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kS = 1'000'000'000;
// "At rest" from the simulator's truth: the servo's rate loop at 0 leaves the
// shaft still against dry friction; 1 deg/s is far above what remains (< 0.05)
// and far below any commanded motion.
constexpr double kRestDegS = 1.0;

std::string hex(std::span<const std::uint8_t> b) {
  std::string s;
  char tmp[4];
  for (std::size_t i = 0; i < b.size(); ++i) {
    std::snprintf(tmp, sizeof tmp, i ? " %02X" : "%02X", b[i]);
    s += tmp;
  }
  return s;
}

std::string encoded(const Message& m, std::uint8_t seq) {
  FrameBuffer b{};
  const std::size_t n = encode_message(m, seq, b);
  return hex(std::span<const std::uint8_t>(b.data(), n));
}

TEST(WatchdogCodec, GoldenVectorsAsDocumented) {
  EXPECT_EQ(encoded(WatchdogConfig{250}, 0), "A5 5A 01 03 00 02 FA 00 08 37");
  EXPECT_EQ(encoded(KeepAlive{7}, 5), "A5 5A 01 04 05 01 07 8A D9");
  EXPECT_EQ(encoded(WatchdogStatus{1'000'000, 250, WatchdogState::tripped, 1, 260}, 0),
            "A5 5A 01 84 00 0B 40 42 0F 00 FA 00 03 01 00 04 01 97 BC");
}

TEST(WatchdogCodec, UnknownStateIsInvalidData) {
  FrameBuffer b{};
  const std::size_t n = encode_message(WatchdogStatus{1, 250, WatchdogState::armed, 0, 0}, 0, b);
  std::array<std::uint8_t, 11> payload{};
  std::copy_n(b.begin() + kFrameHeaderBytes, payload.size(), payload.begin());
  payload[6] = 4;  // the state byte
  auto m = decode_message(FrameView{static_cast<std::uint8_t>(MessageType::watchdog_status), 0, payload});
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().code, imucal::Errc::invalid_data);
  EXPECT_NE(m.error().message.find("unknown watchdog state"), std::string::npos);
  EXPECT_EQ(n, kFrameOverheadBytes + payload.size());
}

// ---- the host side, against the scripted gateway ----

struct FakeRig {
  explicit FakeRig(FakeGatewayScript script = {}) {
    MemoryPipeOptions o;
    o.clock = &clock;
    pipe = make_memory_pipe(o);
    gateway = std::make_unique<FakeGateway>(*pipe.device, clock, script);
  }
  SteppingClock clock;
  MemoryPipe pipe;
  std::unique_ptr<FakeGateway> gateway;
};

TEST(SessionWatchdog, ConnectSetsTheReferenceTimeout) {
  FakeRig rig;
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ(rig.gateway->watchdog_configs, 1);
  EXPECT_EQ(rig.gateway->reference_timeout_ms, std::optional<std::uint16_t>(250));
}

TEST(SessionWatchdog, WatchersOnlyAskAndDoNotNeedAWatchdog) {
  {
    FakeRig rig;
    SessionOptions o;
    o.reference_timeout_ms = std::nullopt;
    auto s = Session::connect(std::move(rig.pipe.host), o);
    ASSERT_TRUE(s) << s.error().what();
    EXPECT_EQ(rig.gateway->watchdog_configs, 1);  // the query
    EXPECT_FALSE(rig.gateway->reference_timeout_ms);
  }
  FakeRig rig(FakeGatewayScript{.watchdog_config_answer = AckStatus::unsupported});
  SessionOptions o;
  o.reference_timeout_ms = std::nullopt;
  auto s = Session::connect(std::move(rig.pipe.host), o);
  ASSERT_TRUE(s) << s.error().what();
}

TEST(SessionWatchdog, AGatewayWithoutTheWatchdogIsRefusedWithTheWayOut) {
  FakeRig rig(FakeGatewayScript{.watchdog_config_answer = AckStatus::unsupported});
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, imucal::Errc::unsupported);
  EXPECT_NE(s.error().message.find("no reference watchdog"), std::string::npos) << s.error().message;
}

TEST(SessionWatchdog, OptionsOutOfRangeAreContractViolations) {
  SessionOptions o;
  o.reference_timeout_ms = 5;
  EXPECT_TRUE(o.validate().has_value());
  o.reference_timeout_ms = 80;
  o.keep_alive_ms = 50;  // not below 80 / 2
  EXPECT_TRUE(o.validate().has_value());
  o.reference_timeout_ms = 0;
  EXPECT_FALSE(o.validate().has_value());
  o.reference_timeout_ms = 250;
  EXPECT_FALSE(o.validate().has_value());
}

TEST(SessionWatchdog, KeepAlivesCarryTheLastReferencesCounterOnlyWhileIdle) {
  FakeRig rig;
  auto s = Session::connect(std::move(rig.pipe.host));
  ASSERT_TRUE(s) << s.error().what();
  Session& session = **s;
  // No reference yet: nothing to keep alive.
  ASSERT_TRUE(session.pump(rig.clock.now_ns() + 300 * kMs));
  EXPECT_TRUE(rig.gateway->keep_alives.empty());

  const Reference ref{42, {ControlMode::rate, 10'000}, {ControlMode::none, 0}};
  ASSERT_TRUE(session.send(ref, rig.clock.now_ns() + 10 * kMs));
  const std::int64_t t_ref = rig.clock.now_ns();
  ASSERT_TRUE(session.pump(t_ref + 1000 * kMs));
  const auto& k = rig.gateway->keep_alives;
  const auto& kt = rig.gateway->keep_alive_times_ns;
  // One every 50 ms (the pump reads in 1 ms slices): 20 in the second, none late.
  ASSERT_GE(k.size(), 19u);
  ASSERT_LE(k.size(), 20u);
  for (const auto& a : k) EXPECT_EQ(a.config_counter, 42);
  std::int64_t prev = t_ref;
  for (std::int64_t t : kt) {
    EXPECT_LE(t - prev, 52 * kMs);
    prev = t;
  }
  // The last one may still be on its way to the scripted gateway.
  EXPECT_GE(session.health().keep_alives_sent, k.size());
  EXPECT_LE(session.health().keep_alives_sent, k.size() + 1);

  // A streaming controller owns the references: no keep-alives while it runs.
  session.set_streaming(true);
  const std::size_t before = k.size();
  ASSERT_TRUE(session.pump(rig.clock.now_ns() + 500 * kMs));
  EXPECT_LE(k.size(), before + 1);  // the one sent at the last deadline may arrive now
  session.set_streaming(false);
  ASSERT_TRUE(session.pump(rig.clock.now_ns() + 120 * kMs));
  EXPECT_GT(k.size(), before);
}

// ---- the virtual gateway's side ----

constexpr double kXDegS = 40.0, kYDegS = -140.0;  // the rates of the kill

// Streams +40 / -140 deg/s for `seconds` and leaves that command in force (no
// safe stop), as a controller does up to the instant it is killed. Returns the
// host time of the last reference.
std::int64_t drive_then_leave(Session& session, double seconds) {
  ControlOptions co;
  co.safe_stop_when_finished = false;
  Controller c(session, co);
  std::int64_t last_ns = 0;
  const auto ticks = static_cast<std::int64_t>(seconds * 250);
  c.run([&](const TickInfo& t) -> std::optional<GimbalCommand> {
    if (t.tick >= ticks) return std::nullopt;
    last_ns = session.clock().now_ns();
    return GimbalCommand{ServoCommand::rate(kXDegS * kDegToRad), ServoCommand::rate(kYDegS * kDegToRad)};
  });
  return last_ns;
}

// Seconds from `t0_s` until both servos' measured rates, averaged over 10 samples
// (40 ms: the 0.3 deg/s rms noise of one sample would cross kRestDegS now and
// then), fall below kRestDegS and stay there to the end of `s`; NaN when they never do.
double rest_after_s(const std::vector<TelemetrySample>& s, double t0_s) {
  constexpr std::size_t kWindow = 10;
  double rest = NAN;
  for (std::size_t i = kWindow; i <= s.size(); ++i) {
    const double t = s[i - 1].t_device_s;
    if (t < t0_s) continue;
    double x = 0, y = 0;
    for (std::size_t j = i - kWindow; j < i; ++j) {
      x += s[j].x.rate_meas_rad_s * kRadToDeg / kWindow;
      y += s[j].y.rate_meas_rad_s * kRadToDeg / kWindow;
    }
    const bool still = std::abs(x) < kRestDegS && std::abs(y) < kRestDegS;
    if (!still) rest = NAN;
    else if (std::isnan(rest)) rest = t - t0_s;
  }
  return rest;
}

double mean_rate_deg_s(const std::vector<TelemetrySample>& s, bool x_axis, std::size_t last_n) {
  double sum = 0;
  const std::size_t n = std::min(last_n, s.size());
  for (std::size_t i = s.size() - n; i < s.size(); ++i)
    sum += (x_axis ? s[i].x.rate_meas_rad_s : s[i].y.rate_meas_rad_s) * kRadToDeg;
  return n ? sum / static_cast<double>(n) : NAN;
}

TEST(VirtualGatewayWatchdog, SilentControllerStopsTheGimbalWithinHalfASecond) {
  CoSimRig rig;
  auto s = rig.connect();
  ASSERT_TRUE(s) << s.error().what();
  Session& session = **s;
  std::vector<TelemetrySample> got;
  const std::int64_t last_ref_ns = drive_then_leave(session, 1.0);
  // The controller is dead from here: nothing more is sent (no keep-alives either).
  session.set_streaming(true);
  session.take_samples(got);
  got.clear();
  ASSERT_TRUE(session.pump(last_ref_ns + 1500 * kMs));
  session.take_samples(got);
  ASSERT_GT(got.size(), 300u);
  // On the one fake time of the co-simulation the gateway clock is the host clock.
  const double t0 = static_cast<double>(last_ref_ns) * 1e-9;
  const double rest = rest_after_s(got, t0);
  // Trip after 250 ms without contact (+ one 4 ms tick), then braking from
  // 140 deg/s at 2000 deg/s² (70 ms) and the rate loop settling.
  EXPECT_GT(rest, 0.25) << "at rest before the watchdog could have tripped: something else stopped it";
  EXPECT_LT(rest, 0.5);
  // Then the hold: angle mode at the angle the encoder read.
  EXPECT_EQ(got.back().x.mode, ControlMode::angle);
  EXPECT_EQ(got.back().y.mode, ControlMode::angle);
  EXPECT_NEAR(mean_rate_deg_s(got, true, 100), 0.0, 0.1);
  EXPECT_NEAR(mean_rate_deg_s(got, false, 100), 0.0, 0.1);
  const auto h = session.health();
  ASSERT_TRUE(h.watchdog);
  EXPECT_EQ(h.watchdog->state, WatchdogState::tripped);
  EXPECT_EQ(h.watchdog->trips, 1);
  EXPECT_EQ(h.watchdog->reference_timeout_ms, 250);
  EXPECT_GE(h.watchdog->since_contact_ms, 250);
  EXPECT_LE(h.watchdog->since_contact_ms, 256);
  EXPECT_EQ(rig.gimbal->stats().watchdog_trips, 1u);
  std::printf("at rest %.3f s after the last reference (watchdog %u ms)\n", rest, static_cast<unsigned>(h.watchdog->reference_timeout_ms));
}

TEST(VirtualGatewayWatchdog, KeepAlivesOfALiveHostKeepTheLastCommandInForce) {
  CoSimRig rig;
  auto s = rig.connect();
  ASSERT_TRUE(s) << s.error().what();
  Session& session = **s;
  std::vector<TelemetrySample> got;
  const std::int64_t last_ref_ns = drive_then_leave(session, 1.0);
  session.take_samples(got);
  got.clear();
  ASSERT_TRUE(session.pump(last_ref_ns + 2000 * kMs));
  session.take_samples(got);
  EXPECT_NEAR(mean_rate_deg_s(got, true, 250), kXDegS, 0.5);
  EXPECT_NEAR(mean_rate_deg_s(got, false, 250), kYDegS, 0.5);
  const auto st = rig.gimbal->stats();
  EXPECT_EQ(st.watchdog_trips, 0u);
  EXPECT_GE(st.keep_alives_accepted, 38u);  // 2 s at one per 50 ms
  EXPECT_EQ(st.keep_alives_ignored, 0u);
}

TEST(VirtualGatewayWatchdog, KeepAlivesOfAnotherSessionDoNotExtendADeadControllersMotion) {
  CoSimRig rig;
  auto s = rig.connect();
  ASSERT_TRUE(s) << s.error().what();
  Session& session = **s;
  const std::int64_t last_ref_ns = drive_then_leave(session, 0.5);
  session.set_streaming(true);
  // Someone else's keep-alives (another config counter) every 40 ms.
  const std::uint8_t other = 0;  // a Controller's counters are 1…255
  for (int i = 1; i <= 20; ++i) {
    ASSERT_TRUE(session.send(KeepAlive{other}, session.clock().now_ns() + 10 * kMs));
    ASSERT_TRUE(session.pump(last_ref_ns + i * 40 * kMs));
  }
  const auto st = rig.gimbal->stats();
  EXPECT_EQ(st.watchdog_trips, 1u);
  EXPECT_EQ(st.keep_alives_ignored, 20u);
}

TEST(VirtualGatewayWatchdog, AReferenceAfterATripRestartsTheServos) {
  CoSimRig rig;
  auto s = rig.connect();
  ASSERT_TRUE(s) << s.error().what();
  Session& session = **s;
  const std::int64_t last_ref_ns = drive_then_leave(session, 0.5);
  session.set_streaming(true);
  ASSERT_TRUE(session.pump(last_ref_ns + 800 * kMs));
  ASSERT_EQ(rig.gimbal->stats().watchdog_trips, 1u);
  session.set_streaming(false);
  std::vector<TelemetrySample> got;
  drive_then_leave(session, 1.0);
  session.take_samples(got);
  EXPECT_NEAR(mean_rate_deg_s(got, true, 100), kXDegS, 0.5);
  ASSERT_TRUE(session.pump(session.clock().now_ns() + 20 * kMs));
  const auto h = session.health();
  ASSERT_TRUE(h.watchdog);
  EXPECT_EQ(h.watchdog->state, WatchdogState::armed);
  EXPECT_EQ(h.watchdog->trips, 1);
}

TEST(VirtualGatewayWatchdog, OffWhenTheHostSaysZeroAndANewHostsSettingTripsAtOnce) {
  CoSimRig rig;
  SessionOptions so;
  so.reference_timeout_ms = 0;
  auto s = rig.connect(so);
  ASSERT_TRUE(s) << s.error().what();
  Session& session = **s;
  const std::int64_t last_ref_ns = drive_then_leave(session, 0.5);
  session.set_streaming(true);
  ASSERT_TRUE(session.pump(last_ref_ns + 1000 * kMs));
  EXPECT_EQ(rig.gimbal->stats().watchdog_trips, 0u);
  ASSERT_TRUE(session.health().watchdog);
  EXPECT_EQ(session.health().watchdog->state, WatchdogState::off);
  // A later host turns it on: the timer counts from the last contact, 1 s ago.
  ASSERT_TRUE(session.request(WatchdogConfig{250}));
  ASSERT_TRUE(session.pump(session.clock().now_ns() + 10 * kMs));
  EXPECT_EQ(rig.gimbal->stats().watchdog_trips, 1u);
  // Out of range: refused.
  auto bad = session.request(WatchdogConfig{5});
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, imucal::Errc::device_nack);
  EXPECT_NE(bad.error().message.find("bad_value"), std::string::npos) << bad.error().message;
}

}  // namespace
}  // namespace gimbal
