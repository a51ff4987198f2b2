#include <gtest/gtest.h>

#include <atomic>
#include <cmath>

#include <gimbal/control.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/profile.hpp>

#include "fake_gateway.hpp"

namespace gimbal {
namespace {

using testing::FakeGateway;
using testing::FakeGatewayScript;
using testing::SteppingClock;

constexpr std::int64_t kMs = 1'000'000;

struct Rig {
  explicit Rig(FakeGatewayScript script = {}) {
    MemoryPipeOptions o;
    o.clock = &clock;
    o.chunk_bytes = 0;
    pipe = make_memory_pipe(o);
    gateway = std::make_unique<FakeGateway>(*pipe.device, clock, script);
    auto s = Session::connect(std::move(pipe.host));
    EXPECT_TRUE(s);
    session = std::move(*s);
  }
  // Lets the gateway read what was sent last (it reads at the clock's next step).
  void settle() { clock.sleep_until(clock.now_ns() + 2 * kMs); }
  SteppingClock clock;
  MemoryPipe pipe;
  std::unique_ptr<FakeGateway> gateway;
  std::unique_ptr<Session> session;
};

CommandSource constant(GimbalCommand c, std::int64_t ticks) {
  return [=](const TickInfo& t) -> std::optional<GimbalCommand> {
    if (t.tick >= ticks) return std::nullopt;
    return c;
  };
}

TEST(ServoCommand, ToWireWrapsAnglesAndAppliesTheZero) {
  const ZeroOffsets zero{0.0, 10 * kDegToRad};
  const Reference r = to_wire(GimbalCommand{ServoCommand::angle(-90 * kDegToRad), ServoCommand::angle(355 * kDegToRad)},
                              zero, 7);
  EXPECT_EQ(r.config_counter, 7);
  EXPECT_EQ(r.x.mode, ControlMode::angle);
  EXPECT_EQ(r.x.value, 270000);
  EXPECT_EQ(r.y.value, 5000);
  EXPECT_EQ(to_wire(ServoCommand::rate(-kDegToRad * 12.3456), 1.0).value, -12346);
  EXPECT_EQ(to_wire(ServoCommand::pwm(-0.25), 0).value, -250);
  EXPECT_EQ(to_wire(ServoCommand::none(), 1.0).value, 0);
}

TEST(ServoCommand, LimitsNameTheAxisAndTheLimit) {
  ControlLimits l;
  auto e = check_command(GimbalCommand{ServoCommand::none(), ServoCommand::rate(-361 * kDegToRad)}, l);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().message, "y: rate -361 deg/s exceeds the limit of 360 deg/s");
  EXPECT_FALSE(check_command(ServoCommand::rate(NAN), l, "x"));
  EXPECT_FALSE(check_command(ServoCommand::pwm(1.5), l, "x"));
  EXPECT_TRUE(check_command(ServoCommand::angle(1e4), l, "x"));  // endless axes
  l.slip_ring_max_rpm = 30;                                      // 180 deg/s binds
  EXPECT_NEAR(l.rate_limit_rad_s(), 180 * kDegToRad, 1e-12);
  EXPECT_FALSE(check_command(ServoCommand::rate(200 * kDegToRad), l, "x"));
}

TEST(JitterStats, PercentilesAndLateCount) {
  JitterStats j;
  for (int i = 1; i <= 100; ++i) j.add(i * 100'000, 5'000'000);  // 0.1 … 10 ms
  const TickStats s = j.summary();
  EXPECT_EQ(s.ticks, 100u);
  EXPECT_EQ(s.late_ticks, 50u);
  EXPECT_DOUBLE_EQ(s.p50_ms, 5.0);
  EXPECT_DOUBLE_EQ(s.p99_ms, 9.9);
  EXPECT_DOUBLE_EQ(s.max_ms, 10.0);
}

TEST(Controller, StreamsOneReferencePerTickOnAbsoluteDeadlines) {
  Rig rig;
  ControlOptions o;
  o.brake_s = 0.02;
  o.hold_s = 0.008;
  Controller c(*rig.session, o);
  const auto run = c.run(constant({ServoCommand::rate(0.5), ServoCommand::angle(0.25)}, 250));
  rig.settle();
  EXPECT_EQ(run.reason, StopReason::finished);
  EXPECT_EQ(run.timing.ticks, 250u);
  EXPECT_EQ(run.timing.late_ticks, 0u);
  EXPECT_LT(run.timing.max_ms, 0.001);
  EXPECT_TRUE(run.safe_stop_done);
  // 250 ticks + 5 brake + 2 hold.
  const auto& refs = rig.gateway->references;
  ASSERT_EQ(refs.size(), 257u);
  const std::int64_t t0 = rig.gateway->reference_times_ns[0];
  for (std::size_t k = 0; k < 250; ++k) {
    EXPECT_EQ(rig.gateway->reference_times_ns[k] - t0, static_cast<std::int64_t>(k) * 4 * kMs) << k;
    EXPECT_EQ(refs[k].x.value, units::rad_s_to_mdeg_s(0.5));
    EXPECT_EQ(refs[k].config_counter, c.config_counter());
  }
  EXPECT_EQ(refs[250].x, (ServoReference{ControlMode::rate, 0}));
  EXPECT_EQ(refs[250].y, (ServoReference{ControlMode::rate, 0}));
  // The hold is the measured angle of the stopped servo.
  EXPECT_EQ(refs.back().x.mode, ControlMode::angle);
  EXPECT_NEAR(refs.back().x.value / 1000.0, rig.gateway->angle_deg(0), 360.0 / 4096);
  EXPECT_EQ(refs.back().y.mode, ControlMode::angle);
}

TEST(Controller, CountsLateTicksWithoutDrifting) {
  Rig rig;
  ControlOptions o;
  o.brake_s = 0;
  o.hold_s = 0;
  Controller c(*rig.session, o);
  // Tick 10 takes 6 ms (tick 11 starts 2 ms late); tick 50 takes 10 ms (51: 6 ms, 52: 2 ms).
  auto slow = [&](const TickInfo& t, const GimbalCommand&) {
    if (t.tick == 10) rig.clock.sleep_until(t.deadline_ns + 6 * kMs);
    if (t.tick == 50) rig.clock.sleep_until(t.deadline_ns + 10 * kMs);
  };
  const auto run = c.run(constant({ServoCommand::rate(0.1), ServoCommand::none()}, 100), nullptr, slow);
  EXPECT_EQ(run.timing.ticks, 100u);
  EXPECT_EQ(run.timing.late_ticks, 3u);
  EXPECT_NEAR(run.timing.max_ms, 6.0, 1e-9);
  // Deadlines stay absolute: tick 60 goes out exactly 240 ms after tick 0.
  EXPECT_EQ(rig.gateway->reference_times_ns[60] - rig.gateway->reference_times_ns[0], 240 * kMs);
}

TEST(Controller, CancelFlagStopsAndBrakes) {
  Rig rig;
  ControlOptions o;
  o.brake_s = 0.04;
  o.hold_s = 0.004;
  Controller c(*rig.session, o);
  std::atomic<int> flag{0};
  auto cancel_at_50 = [&](const TickInfo& t, const GimbalCommand&) {
    if (t.tick == 50) flag = 2;
  };
  const auto run = c.run(constant({ServoCommand::rate(1.0), ServoCommand::rate(-1.0)}, 1000), &flag, cancel_at_50);
  EXPECT_EQ(run.reason, StopReason::cancelled);
  EXPECT_EQ(run.timing.ticks, 51u);
  EXPECT_EQ(run.message, "signal 2");
  rig.settle();
  const auto& refs = rig.gateway->references;
  ASSERT_EQ(refs.size(), 51u + 10u + 1u);
  EXPECT_EQ(refs[51].x, (ServoReference{ControlMode::rate, 0}));
  EXPECT_EQ(refs.back().y.mode, ControlMode::angle);
}

TEST(Controller, StopsWhenTelemetryStops) {
  Rig rig(FakeGatewayScript{.telemetry_until_ns = 400 * kMs});
  ControlOptions o;
  o.brake_s = 0.01;
  Controller c(*rig.session, o);
  const auto run = c.run(constant({ServoCommand::rate(0.2), ServoCommand::none()}, 1000));
  EXPECT_EQ(run.reason, StopReason::link_lost);
  EXPECT_NE(run.message.find("no telemetry for"), std::string::npos) << run.message;
  // The last frame arrived at ~396 ms; the first tick past 100 ms after it stops the run.
  EXPECT_GE(rig.clock.now_ns(), 496 * kMs);
  EXPECT_LE(run.elapsed_s, 0.51);
  EXPECT_FALSE(run.safe_stop_done) << "no hold without telemetry";
  EXPECT_EQ(rig.gateway->references.back().x, (ServoReference{ControlMode::rate, 0}));
}

TEST(Controller, RefusesACommandOverTheLimitWithoutSendingIt) {
  Rig rig;
  ControlOptions o;
  o.brake_s = 0;
  o.hold_s = 0;
  Controller c(*rig.session, o);
  auto source = [](const TickInfo& t) -> std::optional<GimbalCommand> {
    return GimbalCommand{ServoCommand::rate(t.tick < 5 ? 1.0 : 7.0), ServoCommand::none()};
  };
  const auto run = c.run(source);
  EXPECT_EQ(run.reason, StopReason::limit);
  EXPECT_NE(run.message.find("exceeds the limit of 360 deg/s"), std::string::npos);
  for (const auto& r : rig.gateway->references) EXPECT_LE(std::abs(r.x.value), 360000);
}

TEST(Controller, FollowsATrajectory) {
  Rig rig;
  auto p = parse_profile("PERIODIC\n1 rate 90 none - 0.2\n2 rate -90 none - 0.2\n", "p");
  ASSERT_TRUE(p);
  const Trajectory tr(*p);
  ControlOptions o;
  o.brake_s = 0;
  o.hold_s = 0;
  Controller c(*rig.session, o);
  const double start = rig.gateway->angle_deg(0);
  const auto run = c.run([&](const TickInfo& t) -> std::optional<GimbalCommand> {
    auto s = tr.at(t.tick);
    if (!s) return std::nullopt;
    return s->command;
  });
  EXPECT_EQ(run.timing.ticks, 100u);
  EXPECT_NEAR(rig.gateway->angle_deg(0), start, 0.5);  // +18 deg, then −18 deg
}

}  // namespace
}  // namespace gimbal
