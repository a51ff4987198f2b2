// Scheduled faults: the plan's text form, what the wrapper does to the bytes, and
// — with the virtual gimbal and the PC side on one fake time (cosim_rig.hpp) —
// that Session and Controller detect, count and stop on each fault, and that the
// recorder's log stays valid with a marked gap.
#include <gimbal/control.hpp>
#include <gimbal/fault_injection.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/recorder.hpp>
#include <imucal/run_log.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <numeric>

#include "cosim_rig.hpp"

namespace {

using namespace gimbal;
using gimbal::testing::CoSimRig;
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kS = 1'000'000'000;

FaultPlan plan(std::string_view text) {
  auto p = FaultPlan::parse(text);
  EXPECT_TRUE(p) << p.error().what();
  return p ? *p : FaultPlan{};
}

TEST(FaultPlan, ParsesEveryKindAndRoundTripsThroughText) {
  const FaultPlan p = plan("seed=7, drop@1:40,flip@2.5:3,garbage@3:64,unplug@4:1.5,unplug@9,reset@6,silent@7:y");
  EXPECT_EQ(p.seed, 7u);
  ASSERT_EQ(p.events.size(), 7u);
  EXPECT_EQ(p.events[0].kind, FaultKind::drop);
  EXPECT_EQ(p.events[0].bytes, 40u);
  EXPECT_EQ(p.events[1].at_ns, 2'500 * kMs);
  EXPECT_EQ(p.events[3].outage_ns, 1'500 * kMs);
  EXPECT_EQ(p.events[6].kind, FaultKind::unplug);  // sorted by time
  EXPECT_EQ(p.events[6].outage_ns, -1);
  EXPECT_EQ(p.events[5].servo, ServoId::y);
  EXPECT_EQ(p.link_faults().events.size(), 5u);
  EXPECT_EQ(p.device_faults().events.size(), 2u);
  const FaultPlan back = plan(p.to_text());
  ASSERT_EQ(back.events.size(), p.events.size());
  EXPECT_EQ(back.to_text(), p.to_text());
}

TEST(FaultPlan, BadEventsAreNamed) {
  for (const auto* bad : {"boom@1", "drop", "drop@x", "drop@1:0", "silent@1:z", "reset@1:2", "unplug@1:-1", "seed=-1"}) {
    auto p = FaultPlan::parse(bad);
    ASSERT_FALSE(p) << bad;
    EXPECT_EQ(p.error().code, Errc::parse_error);
    EXPECT_NE(p.error().message.find("fault \""), std::string::npos) << p.error().message;
  }
}

// The wrapper on the device end of a pipe; the host end reads what arrives.
struct WrapRig {
  explicit WrapRig(std::string_view spec, ReplugFn replug = {}) {
    MemoryPipeOptions po;
    po.clock = &clock;
    po.chunk_bytes = 0;
    auto p = make_memory_pipe(po);
    host = std::move(p.host);
    stream = std::make_unique<FaultInjectingStream>(std::move(p.device), plan(spec), std::move(replug));
  }
  std::vector<std::uint8_t> read_all() {
    std::vector<std::uint8_t> out;
    std::array<std::uint8_t, 4096> buf{};
    for (;;) {
      auto r = host->read(buf, clock.now_ns());
      if (!r || *r == 0) return out;
      out.insert(out.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(*r));
    }
  }
  FakeClock clock;
  std::unique_ptr<ByteStream> host;
  std::unique_ptr<FaultInjectingStream> stream;
};

std::vector<std::uint8_t> ramp(std::size_t n) {
  std::vector<std::uint8_t> v(n);
  std::iota(v.begin(), v.end(), std::uint8_t{0});
  return v;
}

TEST(FaultInjectingStream, DropsTheScheduledBytesFromTheirTimeOn) {
  WrapRig rig("drop@1:10");
  ASSERT_TRUE(rig.stream->write(ramp(100), 0));  // before t = 1 s: intact
  rig.clock.set_ns(kS);
  ASSERT_TRUE(rig.stream->write(ramp(100), kS));
  const auto got = rig.read_all();
  ASSERT_EQ(got.size(), 190u);
  EXPECT_EQ(got[100], 10);  // bytes 0…9 of the second write are gone
  EXPECT_EQ(rig.stream->counters().bytes_dropped, 10u);
  EXPECT_EQ(rig.stream->stats().tx_bytes, 200u);  // the writer's view: all of it went
}

TEST(FaultInjectingStream, FlipsExactlyOneBitInEachScheduledByte) {
  WrapRig rig("flip@0:5");
  const auto sent = ramp(50);
  ASSERT_TRUE(rig.stream->write(sent, 0));
  const auto got = rig.read_all();
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < got.size(); ++i)
    EXPECT_EQ(std::popcount(static_cast<unsigned>(got[i] ^ sent[i])), i < 5 ? 1 : 0) << i;
  EXPECT_EQ(rig.stream->counters().bits_flipped, 5u);
}

TEST(FaultInjectingStream, GarbageBurstGoesOutBeforeTheNextWrite) {
  WrapRig rig("seed=3,garbage@0.5:64");
  rig.clock.set_ns(kS / 2);
  ASSERT_TRUE(rig.stream->write(ramp(10), rig.clock.now_ns()));
  const auto got = rig.read_all();
  ASSERT_EQ(got.size(), 74u);
  EXPECT_EQ(std::vector<std::uint8_t>(got.end() - 10, got.end()), ramp(10));
  EXPECT_EQ(rig.stream->counters().garbage_bytes, 64u);
}

TEST(FaultInjectingStream, UnplugHangsUpThePeerAndForGoodFailsTheWriter) {
  WrapRig rig("unplug@1");
  ASSERT_TRUE(rig.stream->write(ramp(10), 0));
  rig.clock.set_ns(kS);
  auto w = rig.stream->write(ramp(10), kS);
  ASSERT_FALSE(w);
  EXPECT_EQ(w.error().code, Errc::link_lost);
  EXPECT_EQ(rig.read_all().size(), 10u);  // what went before the pull still arrives …
  std::array<std::uint8_t, 16> buf{};
  auto r = rig.host->read(buf, rig.clock.now_ns());
  ASSERT_FALSE(r);  // … then the hangup
  EXPECT_EQ(r.error().code, Errc::link_lost);
}

TEST(FaultInjectingStream, ReplugAfterTheOutageBringsANewLink) {
  FakeClock* clock = nullptr;
  std::unique_ptr<ByteStream> new_host;
  WrapRig rig("unplug@1:0.5", [&]() -> std::unique_ptr<ByteStream> {
    MemoryPipeOptions po;
    po.clock = clock;
    po.chunk_bytes = 0;
    auto p = make_memory_pipe(po);
    new_host = std::move(p.host);
    return std::move(p.device);
  });
  clock = &rig.clock;
  rig.clock.set_ns(kS);
  EXPECT_TRUE(rig.stream->write(ramp(7), kS));  // the gateway's UART does not notice
  EXPECT_FALSE(rig.stream->plugged());
  EXPECT_EQ(rig.stream->counters().bytes_lost_unplugged, 7u);
  rig.clock.set_ns(1'500 * kMs);
  ASSERT_TRUE(rig.stream->write(ramp(9), rig.clock.now_ns()));
  EXPECT_TRUE(rig.stream->plugged());
  ASSERT_TRUE(new_host);
  std::array<std::uint8_t, 64> buf{};
  auto r = new_host->read(buf, rig.clock.now_ns());
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, 9u);
  EXPECT_EQ(rig.stream->counters().unplugs, 1u);
  EXPECT_EQ(rig.stream->counters().replugs, 1u);
}

// A motion run through Session + Controller against the virtual gimbal with `spec`.
struct FaultRun {
  RunSummary run;
  LinkHealth health;
  std::size_t samples = 0;
};

FaultRun run_with(std::string_view spec, double run_s = 3.0, std::int64_t link_lost_ms = 100) {
  CoSimRig rig({}, plan(spec));
  SessionOptions so;
  so.link_lost_ms = link_lost_ms;
  auto session = rig.connect(so);
  EXPECT_TRUE(session) << session.error().what();
  FaultRun out;
  if (!session) return out;
  ControlOptions co;
  Controller c(**session, co);
  std::vector<TelemetrySample> got;
  const auto ticks = static_cast<std::int64_t>(run_s * 250);
  out.run = c.run([&](const TickInfo& t) -> std::optional<GimbalCommand> {
    (*session)->take_samples(got);
    if (t.tick >= ticks) return std::nullopt;
    return GimbalCommand{ServoCommand::rate(0.5), ServoCommand::rate(-0.5)};
  });
  (*session)->take_samples(got);
  out.samples = got.size();
  out.health = (*session)->health();
  return out;
}

TEST(FaultDetection, CleanRunHasNoFaultsAndEveryTick) {
  const FaultRun r = run_with("");
  EXPECT_EQ(r.run.reason, StopReason::finished);
  EXPECT_EQ(r.health.decoder.corrupt, 0u);
  EXPECT_EQ(r.health.decoder.dropped, 0u);
  EXPECT_EQ(r.health.faults.hangups + r.health.faults.telemetry_timeouts + r.health.faults.gateway_resets +
                r.health.faults.servo_silences,
            0u);
  EXPECT_GE(r.samples, 750u + 100u - 10u);  // 3 s and the 0.4 s stop, minus the assembler's horizon
}

TEST(FaultDetection, GarbageBurstIsDiscardedAndTheRunGoesOn) {
  const FaultRun r = run_with("garbage@1:200");
  EXPECT_EQ(r.run.reason, StopReason::finished);
  EXPECT_GE(r.health.decoder.bytes_discarded, 200u);
  // A burst between frames costs no frame; one landing in a frame costs that frame.
  EXPECT_LE(r.health.decoder.dropped, 3u);
  EXPECT_GE(r.samples, 840u);
}

TEST(FaultDetection, BitFlipsAndDroppedBytesCostCountedFramesOnly) {
  const FaultRun r = run_with("flip@1:4,drop@2:30");
  EXPECT_EQ(r.run.reason, StopReason::finished);
  EXPECT_GE(r.health.decoder.corrupt + r.health.decoder.dropped, 2u);
  EXPECT_LE(r.health.decoder.dropped, 8u);  // 4 flipped bytes and 30 dropped ones span at most a few frames
  EXPECT_EQ(r.health.faults.servo_silences, 0u);
}

TEST(FaultDetection, UnplugIsALostLinkAndStopsTheRun) {
  const FaultRun r = run_with("unplug@1.2");
  EXPECT_EQ(r.run.reason, StopReason::link_lost);
  EXPECT_NEAR(r.run.elapsed_s, 1.2, 0.1);
  EXPECT_EQ(r.health.faults.hangups, 1u);
  EXPECT_FALSE(r.health.up);
}

TEST(FaultDetection, GatewayResetIsADeviceFaultWithinATick) {
  const FaultRun r = run_with("reset@1.5");
  EXPECT_EQ(r.run.reason, StopReason::device_fault);
  EXPECT_NE(r.run.message.find("gateway reset"), std::string::npos) << r.run.message;
  EXPECT_NEAR(r.run.elapsed_s, 1.5, 0.05);
  EXPECT_EQ(r.health.faults.gateway_resets, 1u);
  ASSERT_TRUE(r.health.device_fault);
  EXPECT_EQ(r.health.device_fault->kind, DeviceFaultKind::gateway_reset);
  EXPECT_EQ(r.health.decoder.dropped, 0u);  // the new gateway's restarted sequence numbers are not drops
  // Nothing of the new time base reached the queue: every sample is from before 1.5 s.
  EXPECT_LE(r.samples, 1.5 * 250 + 2);
}

TEST(FaultDetection, SilentServoIsADeviceFaultAfterTheLinkLostTime) {
  const FaultRun r = run_with("silent@1:y", 3.0, 100);
  EXPECT_EQ(r.run.reason, StopReason::device_fault);
  EXPECT_NE(r.run.message.find("servo y stopped answering"), std::string::npos) << r.run.message;
  EXPECT_NEAR(r.run.elapsed_s, 1.1, 0.05);  // 1 s + link_lost_ms (+ the pipe's 16 ms latency)
  EXPECT_EQ(r.health.faults.servo_silences, 1u);
  EXPECT_EQ(r.health.faults.hangups, 0u);
  EXPECT_TRUE(r.health.up);  // the link itself is fine
}

TEST(FaultDetection, SilentServoXStopsTheSamplesButNotTheLink) {
  const FaultRun r = run_with("silent@1:x");
  EXPECT_EQ(r.run.reason, StopReason::device_fault);
  EXPECT_LE(r.samples, 251u);  // servo X is the time base
}

// The recorder across a reconnect: rows up to the fault, the gap line, rows after,
// t monotonic; the reader takes it back.
TEST(FaultRecording, ReconnectAfterAResetResumesTheLogWithAMarkedGap) {
  const auto dir = std::filesystem::temp_directory_path() / ("gimbal_fault_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  RecorderOptions ro;
  ro.csv_path = dir / "gap.csv";
  ro.overwrite = true;  // a scratch file a crashed earlier run may have left
  CoSimRig rig({}, plan("reset@1"));
  ro.clock = &rig.clock;
  auto rec = Recorder::open(ro);
  ASSERT_TRUE(rec) << rec.error().what();
  std::vector<TelemetrySample> got;
  auto drive = [&](Session& s, double seconds) {
    Controller c(s);
    const auto ticks = static_cast<std::int64_t>(seconds * 250);
    return c.run([&](const TickInfo& t) -> std::optional<GimbalCommand> {
      got.clear();
      s.take_samples(got);
      EXPECT_TRUE((*rec)->add(got));
      if (t.tick >= ticks) return std::nullopt;
      return GimbalCommand{ServoCommand::rate(0.3), ServoCommand::none()};
    });
  };
  auto first = rig.connect();
  ASSERT_TRUE(first);
  EXPECT_EQ(drive(**first, 3).reason, StopReason::device_fault);
  // Reconnect: the same gimbal (reset already) on a new pipe, as gimbal-ctl --reconnect does.
  (*first)->close();
  MemoryPipeOptions po;
  po.clock = &rig.clock;
  auto pipe = make_memory_pipe(po);
  rig.device = std::move(pipe.device);
  rig.clock.device = rig.device.get();
  (*rec)->begin_gap("reconnected after device_fault");
  auto second = Session::connect(std::move(pipe.host));
  ASSERT_TRUE(second) << second.error().what();
  EXPECT_EQ(drive(**second, 1).reason, StopReason::finished);
  auto sum = (*rec)->close();
  ASSERT_TRUE(sum);
  EXPECT_EQ(sum->gaps, 1u);

  imucal::ReadLogReport report;
  auto log = imucal::read_run_log(ro.csv_path, {}, &report);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_TRUE(report.warnings.empty());
  // The gap, then the recorder's final stop line (a recording that ended normally).
  ASSERT_EQ(log->row_comments.size(), 2u);
  EXPECT_EQ(log->row_comments[1].key, "stop");
  EXPECT_EQ(log->recording_end, imucal::RecordingEnd::complete);
  const auto& gap = log->row_comments[0];
  EXPECT_EQ(gap.key, "gap");
  EXPECT_NE(gap.value.find("reconnected after device_fault"), std::string::npos);
  const auto& t = log->at("t");
  ASSERT_GT(gap.row, 200u);
  ASSERT_LT(gap.row, t.size());
  for (std::size_t i = 1; i < t.size(); ++i) ASSERT_GT(t[i], t[i - 1]) << "row " << i;
  EXPECT_NEAR(t[gap.row - 1], 1.0, 0.05);  // the last row before the reset
  // After it t goes on by the host time that passed (the stop and the handshake).
  EXPECT_GT(t[gap.row] - t[gap.row - 1], 0.3);
  EXPECT_LT(t[gap.row] - t[gap.row - 1], 1.0);
  std::filesystem::remove_all(dir);
}

}  // namespace
