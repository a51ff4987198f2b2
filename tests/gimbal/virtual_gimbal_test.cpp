// The virtual gimbal through its bytes only: the tests speak the protocol from
// the host end of a MemoryPipe (FakeClock: exact and fast) or a real PTY.
#include <gimbal/clock.hpp>
#include <gimbal/frame_codec.hpp>
#include <gimbal/link_budget.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/pty.hpp>
#include <gimbal/serial_port.hpp>
#include <gimbal/units.hpp>
#include <gimbal/virtual_gimbal.hpp>
#include <imucal/calibration.hpp>
#include <imucal/kinematics.hpp>

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>
#include <vector>

namespace {

using namespace gimbal;
constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kS = 1'000'000'000;

// The PC side in miniature: encodes commands, decodes everything that comes back.
struct Host {
  FrameEncoder enc;
  FrameDecoder dec;
  std::vector<Message> msgs;
  std::vector<std::uint8_t> seqs;

  void send(ByteStream& s, const Message& m) {
    FrameBuffer b;
    const std::size_t n = enc.encode(m, b);
    auto w = s.write(std::span<const std::uint8_t>(b.data(), n), s.clock().now_ns() + kS);
    ASSERT_TRUE(w) << w.error().what();
  }
  // Reads what has arrived by now.
  void pump(ByteStream& s) {
    std::array<std::uint8_t, 4096> buf{};
    for (;;) {
      auto r = s.read(buf, s.clock().now_ns());
      ASSERT_TRUE(r) << r.error().what();
      if (*r == 0) return;
      dec.feed(std::span<const std::uint8_t>(buf.data(), *r), [&](const FrameView& f) {
        auto m = decode_message(f);
        ASSERT_TRUE(m) << m.error().what();
        msgs.push_back(*m);
        seqs.push_back(f.seq);
      });
    }
  }
  template <class T>
  std::vector<T> all() const {
    std::vector<T> out;
    for (const auto& m : msgs)
      if (const T* p = std::get_if<T>(&m)) out.push_back(*p);
    return out;
  }
  std::vector<ServoTelemetry> servo(ServoId id) const {
    std::vector<ServoTelemetry> out;
    for (const auto& t : all<ServoTelemetry>())
      if (t.servo == id) out.push_back(t);
    return out;
  }
  void clear() { msgs.clear(); }
};

struct Rig {
  explicit Rig(VirtualGimbalOptions o = {}, MemoryPipeOptions p = {}) {
    o.clock = &clock;
    // These tests drive the plant with single References: the reference watchdog
    // (watchdog_test.cpp) would stop it after 250 ms.
    o.reference_timeout_ms = 0;
    p.clock = &clock;
    pipe = make_memory_pipe(p);
    gimbal = std::make_unique<VirtualGimbal>(std::move(o));
  }
  void run(std::int64_t ns) {
    auto r = gimbal->serve_for(*pipe.device, ns);
    ASSERT_TRUE(r) << r.error().what();
    host.pump(*pipe.host);
  }
  FakeClock clock;
  MemoryPipe pipe;
  std::unique_ptr<VirtualGimbal> gimbal;
  Host host;
};

Reference rate_ref(std::uint8_t counter, double x_deg_s, double y_deg_s) {
  return Reference{counter,
                   {ControlMode::rate, static_cast<std::int32_t>(std::lround(x_deg_s * 1000))},
                   {ControlMode::rate, static_cast<std::int32_t>(std::lround(y_deg_s * 1000))}};
}

// Unwrapped encoder travel between two samples, counts.
std::int64_t ticks_between(const std::vector<ServoTelemetry>& s, std::size_t a, std::size_t b) {
  std::int64_t sum = 0;
  for (std::size_t i = a + 1; i <= b; ++i) {
    int d = int(s[i].state.position_ticks) - int(s[i - 1].state.position_ticks);
    if (d > 2048) d -= 4096;
    if (d < -2048) d += 4096;
    sum += d;
  }
  return sum;
}

TEST(VirtualGimbal, AnswersHelloWithItsLinkSettings) {
  Rig rig;
  rig.host.send(*rig.pipe.host, Hello{});
  rig.run(40 * kMs);
  const auto info = rig.host.all<GatewayInfo>();
  ASSERT_EQ(info.size(), 1u);
  EXPECT_EQ(info[0].protocol_version, kProtocolVersion);
  EXPECT_EQ(info[0].baud_bps, 1'000'000u);
  EXPECT_EQ(info[0].telemetry, TelemetryMode::full);
  EXPECT_EQ(info[0].tx_buffer_bytes, 512);
}

TEST(VirtualGimbal, StreamsEveryServoAndImuSampleAt250HzWithoutGaps) {
  Rig rig;
  rig.run(2 * kS);
  const auto x = rig.host.servo(ServoId::x), y = rig.host.servo(ServoId::y);
  const auto imu = rig.host.all<ImuData>();
  // 500 ticks in 2 s; the FTDI latency timer may still hold the last packet.
  for (std::size_t n : {x.size(), y.size(), imu.size()}) {
    EXPECT_GE(n, 495u);
    EXPECT_LE(n, 500u);
  }
  EXPECT_EQ(rig.host.dec.stats().dropped, 0u);
  EXPECT_EQ(rig.host.dec.stats().corrupt, 0u);
  for (std::size_t i = 1; i < x.size(); ++i) {
    EXPECT_EQ(x[i].t_gateway_us - x[i - 1].t_gateway_us, 4000u);
    EXPECT_EQ(static_cast<std::uint16_t>(x[i].state.sample_seq - x[i - 1].state.sample_seq), 1);
  }
  for (std::size_t i = 1; i < imu.size(); ++i) {
    EXPECT_EQ(static_cast<std::uint16_t>(imu[i].sample.data_index - imu[i - 1].sample.data_index), 1);
    EXPECT_EQ(imu[i].t_gateway_us, x[i].t_gateway_us);  // one IMU sample per servo tick
  }
  EXPECT_EQ(rig.host.all<GatewayStatus>().size(), 2u);  // 1 Hz
  const auto st = rig.gimbal->stats();
  EXPECT_EQ(st.ticks, 500u);
  EXPECT_EQ(st.frames_dropped_tx_buffer, 0u);
}

TEST(VirtualGimbal, RateReferenceIsReachedWithinTheServoTimeConstantAndTheGyroSeesIt) {
  Rig rig;
  rig.host.send(*rig.pipe.host, rate_ref(1, 90.0, 0.0));
  rig.run(2 * kS);
  const auto x = rig.host.servo(ServoId::x);
  ASSERT_GT(x.size(), 450u);
  // Acceleration limit (2000 °/s²) → 45 ms, plus a few rate-loop time constants (≈ 11 ms).
  std::size_t reached = x.size();
  for (std::size_t i = 0; i < x.size(); ++i)
    if (x[i].state.rate_mdeg_s > 0.95 * 90000) {
      reached = i;
      break;
    }
  EXPECT_LT(reached * 4, 120u) << "ms to 95 %";
  EXPECT_EQ(x.back().state.reference, (ServoReference{ControlMode::rate, 90000}));

  // Steady state over the last second: mean measured rate, and encoder travel.
  const std::size_t a = x.size() - 251, b = x.size() - 1;
  double mean = 0;
  for (std::size_t i = a + 1; i <= b; ++i) mean += x[i].state.rate_mdeg_s / 1000.0;
  mean /= double(b - a);
  EXPECT_NEAR(mean, 90.0, 0.5);
  // 90 °/s for 1 s = 1024 counts; ±2 counts for the 0.15° once-per-rev error and noise.
  EXPECT_NEAR(double(ticks_between(x, a, b)), 1024.0, 3.0);

  // IMU: the MPU-6050 gyro through its true map gives ω_S = (90 °/s, 0, 0) with θ_in ≈ 0.
  const imucal::Calibration truth = rig.gimbal->truth();
  const auto& gyr = truth.sensors.at("gyr2").map;
  const auto imu = rig.host.all<ImuData>();
  Eigen::Vector3d w = Eigen::Vector3d::Zero();
  const std::size_t n0 = imu.size() - 250;
  for (std::size_t i = n0; i < imu.size(); ++i) {
    const auto& g = imu[i].sample.gyr2_lsb;
    w += gyr.apply(Eigen::Vector3d(g[0], g[1], g[2]));
  }
  w /= double(imu.size() - n0);
  const Eigen::Vector3d w_deg = w * imucal::kRadToDeg;
  // Noise averages to < 0.01 °/s; the speed ripple and θ_in hold error stay < 0.5 °/s.
  EXPECT_NEAR(w_deg.x(), 90.0, 0.5);
  EXPECT_NEAR(w_deg.y(), 0.0, 0.5);
  EXPECT_NEAR(w_deg.z(), 0.0, 0.5);
}

TEST(VirtualGimbal, AngleReferenceArrivesWithoutOvershoot) {
  Rig rig;
  rig.host.send(*rig.pipe.host, Reference{3, {ControlMode::angle, 90000}, {ControlMode::angle, 300000}});
  rig.run(3 * kS);
  const auto x = rig.host.servo(ServoId::x), y = rig.host.servo(ServoId::y);
  ASSERT_GT(x.size(), 700u);
  double x_max = 0;
  for (const auto& s : x) {
    const double deg = s.state.position_ticks * 360.0 / 4096;
    x_max = std::max(x_max, deg > 180 ? deg - 360 : deg);
  }
  EXPECT_LT(x_max, 90.0 + 0.5);
  // Final angles: the once-per-rev error (0.15°) plus a count of quantisation and noise.
  EXPECT_NEAR(x.back().state.position_ticks * 360.0 / 4096, 90.0, 0.3);
  EXPECT_NEAR(y.back().state.position_ticks * 360.0 / 4096, 300.0, 0.3);  // the short way, −60°
}

TEST(VirtualGimbal, OverloadedLinkDropsFramesAsTheLinkBudgetPredicts) {
  VirtualGimbalOptions o;
  o.baud_bps = 115200;
  MemoryPipeOptions p;
  p.baud = 115200;
  Rig rig(o, p);
  rig.run(5 * kS);
  rig.host.send(*rig.pipe.host, Hello{});  // replies get through the overload
  rig.run(5 * kS);
  EXPECT_EQ(rig.host.all<GatewayInfo>().size(), 1u);
  const auto st = rig.gimbal->stats();
  const double produced = double(st.bytes_sent + st.bytes_dropped_tx_buffer);
  const double drop_share = double(st.bytes_dropped_tx_buffer) / produced;
  const double predicted = 1.0 - 1.0 / link_utilisation(115200, TelemetryMode::full);  // 62.9 %
  EXPECT_NEAR(drop_share / predicted, 1.0, 0.10);
  // The drops reach the PC as sequence gaps, one for one (accepted frames all arrive).
  EXPECT_GT(st.frames_dropped_tx_buffer, 0u);
  EXPECT_EQ(rig.host.dec.stats().corrupt, 0u);
  const double in_flight = double(st.frames_sent - rig.host.dec.stats().good);
  EXPECT_LE(in_flight, 25.0);  // what is still in the TX buffer (512 B) and the FTDI packet
  // Every frame generated is either sent or dropped: 3 streams per tick + status at 1 Hz.
  EXPECT_EQ(st.frames_sent + st.frames_dropped_tx_buffer, 3 * st.ticks + 10 + 1);
  // The 8-bit seq sees at most every drop (runs of ≥ 256 on one stream hide: the ring
  // is first-fit, so servo X, queued first each tick, wins and Y and IMU starve).
  EXPECT_LE(rig.host.dec.stats().dropped, st.frames_dropped_tx_buffer);
  const auto x = rig.host.servo(ServoId::x), y = rig.host.servo(ServoId::y);
  EXPECT_GT(x.size(), y.size());
  // And the wire ran at its capacity: 11 520 B/s.
  EXPECT_NEAR(double(st.bytes_sent) / 10.0, uart_capacity_bytes_per_s(115200), 0.01 * 11520);
}

TEST(VirtualGimbal, ReducedTelemetryFitsIn115200WithoutDrops) {
  VirtualGimbalOptions o;
  o.baud_bps = 115200;
  o.telemetry = TelemetryMode::reduced;
  MemoryPipeOptions p;
  p.baud = 115200;
  Rig rig(o, p);
  rig.run(4 * kS);
  EXPECT_EQ(rig.gimbal->stats().frames_dropped_tx_buffer, 0u);
  EXPECT_EQ(rig.host.dec.stats().dropped, 0u);
  const auto r = rig.host.all<ReducedSample>();
  EXPECT_NEAR(double(r.size()), 500.0, 3.0);  // 125 Hz
  for (std::size_t i = 1; i < r.size(); ++i) {
    EXPECT_EQ(static_cast<std::uint16_t>(r[i].x_sample_seq - r[i - 1].x_sample_seq), 2);
    EXPECT_EQ(r[i].x_sample_seq % 2, 0);
  }
  EXPECT_NEAR(double(rig.host.servo(ServoId::x).size()), 20.0, 1.0);  // 5 Hz
  EXPECT_NEAR(double(rig.host.all<ImuData>().size()), 20.0, 1.0);
}

TEST(VirtualGimbal, LinkConfigIsAckedAtTheOldSettingsThenApplied) {
  Rig rig;
  rig.host.send(*rig.pipe.host, LinkConfig{9600, TelemetryMode::full});
  rig.host.send(*rig.pipe.host, LinkConfig{115200, TelemetryMode::reduced});
  rig.run(500 * kMs);
  const auto acks = rig.host.all<Ack>();
  ASSERT_EQ(acks.size(), 2u);
  EXPECT_EQ(acks[0].status, AckStatus::bad_value);
  EXPECT_EQ(acks[1].status, AckStatus::ok);
  EXPECT_EQ(acks[1].acked_type, MessageType::link_config);
  EXPECT_EQ(acks[1].acked_seq, 1);
  EXPECT_EQ(rig.gimbal->stats().baud_bps, 115200u);
  EXPECT_EQ(rig.gimbal->stats().telemetry, TelemetryMode::reduced);
  EXPECT_GT(rig.host.all<ReducedSample>().size(), 50u);
}

TEST(VirtualGimbal, ControllerParamsTakeEffectAtTheNextConfigPulse) {
  Rig rig;
  ControllerParams off{ServoId::x, ControllerLoop::rate, 0, 0, 0, 1000};
  rig.host.send(*rig.pipe.host, off);
  rig.host.send(*rig.pipe.host, rate_ref(7, 90.0, 0.0));
  rig.run(1 * kS);
  ASSERT_EQ(rig.host.all<Ack>().size(), 1u);
  EXPECT_EQ(rig.host.all<Ack>()[0].status, AckStatus::ok);
  auto x = rig.host.servo(ServoId::x);
  EXPECT_LT(std::abs(x.back().state.rate_mdeg_s), 2000);  // zero gains: the servo does not move
  EXPECT_EQ(rig.gimbal->stats().config_pulses_seen, 1u);

  // The same counter is no restart; a new one writes the new gains (kp 5, ki 100).
  rig.host.send(*rig.pipe.host, ControllerParams{ServoId::x, ControllerLoop::rate, 5 << 16, 100 << 16, 0, 1000});
  rig.host.send(*rig.pipe.host, rate_ref(7, 90.0, 0.0));
  rig.run(500 * kMs);
  EXPECT_LT(std::abs(rig.host.servo(ServoId::x).back().state.rate_mdeg_s), 2000);
  rig.host.send(*rig.pipe.host, rate_ref(8, 90.0, 0.0));
  rig.run(500 * kMs);
  EXPECT_NEAR(rig.host.servo(ServoId::x).back().state.rate_mdeg_s, 90000, 3000);
  EXPECT_EQ(rig.gimbal->stats().config_pulses_seen, 2u);
}

TEST(VirtualGimbal, ImuCalibrationUploadIsCheckedAndStored) {
  Rig rig;
  std::vector<std::uint8_t> blob(150);
  for (std::size_t i = 0; i < blob.size(); ++i) blob[i] = static_cast<std::uint8_t>(i * 7 + 3);
  for (std::size_t off = 0; off < blob.size(); off += 64) {
    ImuCalibrationChunk c;
    c.transfer_id = 4;
    c.total_bytes = 150;
    c.offset = static_cast<std::uint16_t>(off);
    c.length = static_cast<std::uint8_t>(std::min<std::size_t>(64, blob.size() - off));
    std::copy_n(blob.begin() + static_cast<std::ptrdiff_t>(off), c.length, c.data.begin());
    rig.host.send(*rig.pipe.host, c);
  }
  rig.host.send(*rig.pipe.host, ImuCalibrationCommit{4, 150, static_cast<std::uint16_t>(crc16_ccitt_false(blob) ^ 1)});
  rig.run(40 * kMs);
  ASSERT_EQ(rig.host.all<Ack>().size(), 1u);
  EXPECT_EQ(rig.host.all<Ack>()[0].status, AckStatus::bad_value);
  EXPECT_TRUE(rig.gimbal->imu_calibration_blob().empty());

  for (std::size_t off = 0; off < blob.size(); off += 64) {
    ImuCalibrationChunk c;
    c.transfer_id = 5;
    c.total_bytes = 150;
    c.offset = static_cast<std::uint16_t>(off);
    c.length = static_cast<std::uint8_t>(std::min<std::size_t>(64, blob.size() - off));
    std::copy_n(blob.begin() + static_cast<std::ptrdiff_t>(off), c.length, c.data.begin());
    rig.host.send(*rig.pipe.host, c);
  }
  rig.host.send(*rig.pipe.host, ImuCalibrationCommit{5, 150, crc16_ccitt_false(blob)});
  rig.run(40 * kMs);
  const auto acks = rig.host.all<Ack>();
  ASSERT_EQ(acks.size(), 2u);
  EXPECT_EQ(acks[1].acked_type, MessageType::imu_calibration_commit);
  EXPECT_EQ(acks[1].acked_seq, 1);
  EXPECT_EQ(acks[1].status, AckStatus::ok);
  EXPECT_EQ(rig.gimbal->imu_calibration_blob(), blob);
}

TEST(VirtualGimbal, SquareWaveTestDrivesTheEchoedReference) {
  Rig rig;
  SquareWaveTest w;
  w.servo_mask = 1;
  w.mode = ControlMode::rate;
  w.min_value = -30000;
  w.max_value = 30000;
  w.period_start_ms = 1000;
  w.period_end_ms = 500;
  w.total_ms = 2000;
  w.repeats = 1;
  rig.host.send(*rig.pipe.host, w);
  rig.run(5 * kS);
  ASSERT_EQ(rig.host.all<Ack>().size(), 1u);
  EXPECT_EQ(rig.host.all<Ack>()[0].status, AckStatus::ok);
  const auto x = rig.host.servo(ServoId::x);
  const auto echo_at_ms = [&](std::uint32_t ms) {
    for (const auto& s : x)
      if (s.t_gateway_us >= ms * 1000) return s.state.reference;
    return ServoReference{};
  };
  // 2 s settle + 0.5 s low, then high; the second period (≈ 750 ms) low from ≈ 3.0 s.
  EXPECT_EQ(echo_at_ms(100).value, -30000);
  EXPECT_EQ(echo_at_ms(2400).value, -30000);
  EXPECT_EQ(echo_at_ms(2700).value, 30000);
  EXPECT_EQ(echo_at_ms(3200).value, -30000);
  EXPECT_EQ(echo_at_ms(4300).mode, ControlMode::none);  // ended: back to the PC's reference (none yet)
  EXPECT_EQ(echo_at_ms(4300).value, 0);
  EXPECT_EQ(rig.host.servo(ServoId::y).back().state.reference.value, 0);
}

TEST(VirtualGimbal, CorruptCommandsAreCountedAndTheGimbalKeepsServing) {
  MemoryPipeOptions p;
  p.host_to_device.flip_prob = 0.003;
  p.host_to_device.seed = 11;
  Rig rig({}, p);
  const int n = 1000;
  for (int i = 0; i < n; ++i) {
    rig.host.send(*rig.pipe.host, rate_ref(1, 45.0, -30.0));
    rig.run(4 * kMs);
  }
  const auto st = rig.gimbal->stats();
  const auto flipped = rig.pipe.device->stats().faults_flipped;
  ASSERT_GT(flipped, 20u);
  EXPECT_GT(st.corrupt_frames_received, 0u);
  EXPECT_LE(st.corrupt_frames_received, flipped);
  EXPECT_GE(st.references_received, std::uint64_t(n) - flipped);
  EXPECT_EQ(st.references_received, st.commands_received);  // no damaged frame got through
  EXPECT_EQ(st.config_pulses_seen, 1u);
  // The uplink is clean: every tick's telemetry arrived, and the servos follow.
  EXPECT_EQ(rig.host.dec.stats().dropped, 0u);
  EXPECT_GE(rig.host.servo(ServoId::x).size(), 990u);
  EXPECT_NEAR(rig.host.servo(ServoId::y).back().state.rate_mdeg_s, -30000, 1500);
}

TEST(VirtualGimbal, ImuSamplesTheMotionTauAfterItsStamp) {
  VirtualGimbalOptions o;
  o.imu_time_offset_s = 0.008;  // two ticks
  Rig rig(o);
  rig.host.send(*rig.pipe.host, rate_ref(1, 300.0, 0.0));
  rig.run(400 * kMs);
  const auto x = rig.host.servo(ServoId::x);
  const auto imu = rig.host.all<ImuData>();
  const imucal::Calibration truth = rig.gimbal->truth();
  const auto& M = truth.sensors.at("gyr2").map;
  ASSERT_EQ(rig.gimbal->truth().sensors.at("gyr2").time_offset_s, 0.008);
  // During the acceleration ramp (≈ 2000 °/s², 16 °/s per 8 ms) the gyro matches the
  // servo's rate two ticks later, not at its own stamp.
  double err_same = 0, err_tau = 0;
  int n = 0;
  for (std::size_t k = 0; k + 2 < std::min(x.size(), imu.size()); ++k) {
    const double r = x[k].state.rate_mdeg_s / 1000.0;
    if (r < 40 || r > 250) continue;
    const auto& g = imu[k].sample.gyr2_lsb;
    const double gyro = M.apply(Eigen::Vector3d(g[0], g[1], g[2])).x() * imucal::kRadToDeg;
    err_same += std::abs(gyro - r);
    err_tau += std::abs(gyro - x[k + 2].state.rate_mdeg_s / 1000.0);
    ++n;
  }
  ASSERT_GT(n, 10);
  EXPECT_LT(err_tau / n, 2.0);
  EXPECT_GT(err_same / n, 10.0);
}

TEST(VirtualGimbal, TruthRoundTripsThroughTheCalibrationFile) {
  VirtualGimbalOptions o = VirtualGimbalOptions::defaults(9);
  o.imu_time_offset_s = -0.003;
  o.base_tilt_rad = Eigen::Vector2d(0.002, -0.001);
  VirtualGimbal g(o);
  const auto path = std::filesystem::temp_directory_path() / ("vg_truth_" + std::to_string(::getpid()) + ".json");
  ASSERT_TRUE(imucal::write_calibration(path, g.truth()));
  auto back = imucal::read_calibration(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(back->sensors.size(), 5u);
  EXPECT_NEAR(back->base_tilt_rad.x(), 0.002, 1e-15);
  for (const auto& [name, s] : o.sensors) {
    const auto& b = back->sensors.at(name);
    EXPECT_NEAR((b.map.M - s.map.M).cwiseAbs().maxCoeff(), 0.0, 1e-15 * s.map.M.cwiseAbs().maxCoeff()) << name;
    EXPECT_NEAR((b.map.b - s.map.b).cwiseAbs().maxCoeff(), 0.0, 1e-12) << name;
    EXPECT_DOUBLE_EQ(b.time_offset_s, -0.003) << name;
    EXPECT_EQ(b.lever_arm_m.has_value(), s.kind == imucal::SensorKind::accel) << name;
  }
}

TEST(VirtualGimbalOptions, JsonRoundTripsEveryKnob) {
  VirtualGimbalOptions o = VirtualGimbalOptions::defaults(3);
  o.servo_y.max_accel_deg_s2 = 1234.5;
  o.telemetry = TelemetryMode::reduced;
  o.sensors.erase("comp");
  auto back = VirtualGimbalOptions::from_json(o.to_json(), "config");
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(back->to_json(), o.to_json());
  EXPECT_EQ(back->servo_y.max_accel_deg_s2, 1234.5);
  EXPECT_EQ(back->sensors.size(), 4u);  // a missing sensor is written as null and stays missing
}

TEST(VirtualGimbalOptions, PartialConfigLayersOverTheSeedsDefaults) {
  auto o = VirtualGimbalOptions::from_json(
      R"({"seed": 4, "baud_bps": 115200, "servo_x": {"encoder": {"harmonics": [{"order": 1, "amplitude_deg": 2.0, "phase_rad": 0}]}},
          "sensors": {"comp": null, "gyr1": {"noise_sigma": 0}}})",
      "partial");
  ASSERT_TRUE(o) << o.error().what();
  const auto d = VirtualGimbalOptions::defaults(4);
  EXPECT_EQ(o->baud_bps, 115200u);
  EXPECT_NEAR(o->servo_x.encoder.max_error_bound_rad(), 2.0 * imucal::kDegToRad, 1e-12);
  EXPECT_EQ(o->sensors.count("comp"), 0u);
  EXPECT_EQ(o->sensors.at("gyr1").noise_sigma, 0.0);
  EXPECT_EQ(o->sensors.at("gyr1").map.M, d.sensors.at("gyr1").map.M);
  EXPECT_EQ(o->sensors.at("acc1").map.b, d.sensors.at("acc1").map.b);
}

// The optional terms in the calibration JSON's form: read into the truth, written back.
TEST(VirtualGimbalOptions, SensorTermsAreReadInTheCalibrationForm) {
  auto o = VirtualGimbalOptions::from_json(
      R"({"sensors": {"gyr1": {"g_sensitivity": [[1e-3, 0, 0], [0, -2e-3, 0], [0, 0, 5e-4]]},
                      "acc1": {"size_effect_m": [[0, 0, 0], [1.5e-3, 0, 0], [0, 0, 2e-3]],
                               "temperature": {"reference_c": 25, "offset": [[0.005, -0.004, 0.003]],
                                               "matrix": [[[1e-7, 0, 0], [0, 2e-7, 0], [0, 0, -1e-7]]]}}}})",
      "terms.json");
  ASSERT_TRUE(o) << o.error().what();
  const auto& g = o->sensors.at("gyr1");
  EXPECT_EQ(g.g_sensitivity(1, 1), -2e-3);
  const auto& a = o->sensors.at("acc1");
  EXPECT_EQ(a.size_effect_m(2, 2), 2e-3);
  ASSERT_EQ(a.temperature.degree(), 1);
  EXPECT_EQ(a.temperature.offset[0][1], -0.004);
  EXPECT_EQ(a.temperature.matrix[0](1, 1), 2e-7);
  auto back = VirtualGimbalOptions::from_json(o->to_json(), "again");
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(back->to_json(), o->to_json());
  EXPECT_EQ(back->sensors.at("acc1").size_effect_m, a.size_effect_m);

  auto wrong = VirtualGimbalOptions::from_json(R"({"sensors": {"acc1": {"g_sensitivity": [[0,0,0],[0,0,0],[0,0,0]]}}})",
                                               "bad.json");
  ASSERT_FALSE(wrong);
  EXPECT_NE(wrong.error().message.find("sensors.acc1.g_sensitivity: only gyroscopes"), std::string::npos)
      << wrong.error().message;
  auto short_row = VirtualGimbalOptions::from_json(R"({"sensors": {"gyr2": {"g_sensitivity": [[0,0],[0,0,0],[0,0,0]]}}})",
                                                   "bad.json");
  ASSERT_FALSE(short_row);
  EXPECT_NE(short_row.error().message.find("sensors.gyr2.g_sensitivity[0]"), std::string::npos)
      << short_row.error().message;
}

TEST(VirtualGimbalOptions, UnknownKeysAndBadValuesAreNamed) {
  auto a = VirtualGimbalOptions::from_json(R"({"servo_x": {"max_rate_dps": 10}})", "typo.json");
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().code, imucal::Errc::parse_error);
  EXPECT_NE(a.error().message.find("servo_x.max_rate_dps"), std::string::npos) << a.error().message;
  auto b = VirtualGimbalOptions::from_json(R"({"servo_y": {"max_rate_deg_s": -1}})", "bad.json");
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().code, imucal::Errc::invalid_data);
  EXPECT_NE(b.error().message.find("servo_y"), std::string::npos);
  auto c = VirtualGimbalOptions::from_json(R"({"telemetry": "fast"})", "bad.json");
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, imucal::Errc::parse_error);
  EXPECT_THROW(VirtualGimbal([] {
                 VirtualGimbalOptions o;
                 o.tx_buffer_bytes = 10;
                 return o;
               }()),
               std::invalid_argument);
}

// The real thing: a PTY, SerialPort on the slave, the sim on the master, real time.
TEST(VirtualGimbalPty, StreamsTenSecondsAt250HzWithZeroLostFrames) {
  auto pty = Pty::open();
  ASSERT_TRUE(pty) << pty.error().what();
  VirtualGimbalOptions vo;
  vo.reference_timeout_ms = 0;  // one Reference for ten seconds
  VirtualGimbal gimbal(vo);
  SerialOptions so;
  so.baud = 1'000'000;
  auto port = SerialPort::open((*pty)->slave_path(), so);
  ASSERT_TRUE(port) << port.error().what();
  imucal::Result<void> served{};
  std::thread server([&] { served = gimbal.serve((*pty)->master()); });

  Host host;
  host.send(**port, Hello{});
  host.send(**port, rate_ref(1, 60.0, -20.0));
  std::array<std::uint8_t, 4096> buf{};
  std::vector<ServoTelemetry> x;
  std::size_t imu = 0, infos = 0;
  // 10 s of gateway time, read in real time; 12 s is the wall-clock bound (a loaded machine).
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::seconds(12);
  const auto span_us = [&] { return x.size() < 2 ? 0u : x.back().t_gateway_us - x.front().t_gateway_us; };
  while (std::chrono::steady_clock::now() < t_end && span_us() < 10'000'000) {
    auto r = (*port)->read_for(buf, std::chrono::milliseconds(20));
    ASSERT_TRUE(r) << r.error().what();
    host.dec.feed(std::span<const std::uint8_t>(buf.data(), *r), [&](const FrameView& f) {
      auto m = decode_message(f);
      if (!m) return;
      if (auto* s = std::get_if<ServoTelemetry>(&*m); s && s->servo == ServoId::x) x.push_back(*s);
      if (std::holds_alternative<ImuData>(*m)) ++imu;
      if (std::holds_alternative<GatewayInfo>(*m)) ++infos;
    });
  }
  gimbal.stop();
  server.join();
  ASSERT_TRUE(served) << served.error().what();

  ASSERT_GT(x.size(), 2u);
  const double span_s = (x.back().t_gateway_us - x.front().t_gateway_us) * 1e-6;
  EXPECT_GE(span_s, 10.0);
  EXPECT_EQ(x.size(), std::size_t(std::lround(span_s * 250)) + 1);  // every 4 ms sample, none lost
  EXPECT_EQ(host.dec.stats().dropped, 0u);
  EXPECT_EQ(host.dec.stats().corrupt, 0u);
  EXPECT_NEAR(double(imu), double(x.size()), 2.0);
  EXPECT_EQ(infos, 1u);
  EXPECT_EQ(x.back().state.reference, (ServoReference{ControlMode::rate, 60000}));
  EXPECT_NEAR(x.back().state.rate_mdeg_s, 60000, 2000);
  EXPECT_EQ(gimbal.stats().frames_dropped_tx_buffer, 0u);
  EXPECT_EQ(gimbal.stats().bytes_lost_link_full, 0u);
}

TEST(VirtualGimbal, StartsAndStopsOnABackgroundThread) {
  FakeClock clock;
  VirtualGimbalOptions o;
  o.clock = &clock;
  MemoryPipeOptions p;
  p.clock = &clock;
  auto pipe = make_memory_pipe(p);
  VirtualGimbal g(o);
  g.start(std::move(pipe.device));
  auto other = make_memory_pipe(p);
  EXPECT_THROW(g.start(std::move(other.device)), std::logic_error);
  while (g.stats().ticks < 100) std::this_thread::yield();
  g.stop();
  EXPECT_FALSE(g.running());
  EXPECT_TRUE(g.last_result());
  // The host end sees the hangup after the last bytes.
  std::array<std::uint8_t, 4096> buf{};
  for (;;) {
    auto r = pipe.host->read(buf, clock.now_ns());
    if (!r) {
      EXPECT_EQ(r.error().code, Errc::link_lost);
      break;
    }
    if (*r == 0) clock.advance_ns(20 * kMs);
  }
}

}  // namespace

namespace {

using namespace gimbal;

std::vector<ServoTelemetry> run_rate_x(VirtualGimbalOptions o, double rate_deg_s, std::int64_t ns) {
  FakeClock clock;
  o.clock = &clock;
  o.reference_timeout_ms = 0;  // one Reference for the whole run
  MemoryPipeOptions p;
  p.clock = &clock;
  auto pipe = make_memory_pipe(p);
  VirtualGimbal g(std::move(o));
  FrameEncoder enc;
  FrameBuffer b;
  const std::size_t n = enc.encode(
      Reference{1, {ControlMode::rate, static_cast<std::int32_t>(rate_deg_s * 1000)}, {ControlMode::rate, 0}}, b);
  EXPECT_TRUE(pipe.host->write(std::span<const std::uint8_t>(b.data(), n), 0));
  EXPECT_TRUE(g.serve_for(*pipe.device, ns));
  std::vector<ServoTelemetry> x;
  FrameDecoder dec;
  std::array<std::uint8_t, 4096> buf{};
  for (;;) {
    auto r = pipe.host->read(buf, clock.now_ns());
    if (!r || *r == 0) break;
    dec.feed(std::span<const std::uint8_t>(buf.data(), *r), [&](const FrameView& f) {
      auto m = decode_message(f);
      if (auto* s = m ? std::get_if<ServoTelemetry>(&*m) : nullptr; s && s->servo == ServoId::x) x.push_back(*s);
    });
  }
  return x;
}

// Residual of the unwrapped encoder angle from its best-fit line over the samples from `from`, deg (peak).
double angle_line_residual_peak_deg(const std::vector<ServoTelemetry>& x, std::size_t from) {
  std::vector<double> t, a;
  double acc = 0;
  for (std::size_t i = from; i < x.size(); ++i) {
    if (i > from) {
      int d = int(x[i].state.position_ticks) - int(x[i - 1].state.position_ticks);
      if (d > 2048) d -= 4096;
      if (d < -2048) d += 4096;
      acc += d * 360.0 / 4096;
    }
    t.push_back(x[i].t_gateway_us * 1e-6);
    a.push_back(acc);
  }
  const double n = double(t.size());
  double st = 0, sa = 0, stt = 0, sta = 0;
  for (std::size_t i = 0; i < t.size(); ++i) st += t[i], sa += a[i], stt += t[i] * t[i], sta += t[i] * a[i];
  const double k = (n * sta - st * sa) / (n * stt - st * st), c = (sa - k * st) / n;
  double peak = 0;
  for (std::size_t i = 0; i < t.size(); ++i) peak = std::max(peak, std::abs(a[i] - (k * t[i] + c)));
  return peak;
}

TEST(VirtualGimbalServo, SpeedRippleIsAboutOnePercentAt90DegPerSecond) {
  VirtualGimbalOptions o;
  o.servo_x.rate_noise_deg_s = 0;     // see the ripple alone: no estimator noise …
  o.servo_x.encoder.harmonics.clear();  // … and no encoder slope in the measured rate
  const auto x = run_rate_x(o, 90.0, 6 * kS);
  ASSERT_GT(x.size(), 1400u);
  double mean = 0, sq = 0;
  const std::size_t from = 250;  // after the start-up
  for (std::size_t i = from; i < x.size(); ++i) mean += x[i].state.rate_mdeg_s / 1000.0;
  mean /= double(x.size() - from);
  for (std::size_t i = from; i < x.size(); ++i) sq += std::pow(x[i].state.rate_mdeg_s / 1000.0 - mean, 2);
  const double rms_rel = std::sqrt(sq / double(x.size() - from)) / mean;
  const double peak_rel = rms_rel * std::sqrt(2.0);  // a sinusoid's peak
  EXPECT_NEAR(mean, 90.0, 0.1);
  EXPECT_GT(peak_rel, 0.005);
  EXPECT_LT(peak_rel, 0.02);
}

TEST(VirtualGimbalServo, FirmwareLutRemovesTheEncoderErrorFromTheReportedAngle) {
  VirtualGimbalOptions o;
  o.servo_x.encoder = imucal::realistic_encoder(2.0, 0.3);  // a misaligned magnet (seed: ≈ 2°)
  o.servo_x.cogging_accel_deg_s2 = 0;                        // a clean constant rate
  const double raw_peak = angle_line_residual_peak_deg(run_rate_x(o, 90.0, 9 * kS), 250);
  EXPECT_GT(raw_peak, 1.7);

  // The table the firmware would hold, e(c) = reading − true angle, from the model:
  // the reading c belongs to the true angle θ with θ + e(θ) = c (fixed point).
  std::vector<double> table(4096);
  for (int c = 0; c < 4096; ++c) {
    const double reading = c * 2 * imucal::kPi / 4096;
    double theta = reading;
    for (int it = 0; it < 20; ++it) theta = reading - o.servo_x.encoder.error_rad(theta);
    table[static_cast<std::size_t>(c)] = (reading - theta) * 4096 / (2 * imucal::kPi);
  }
  o.servo_x.firmware_lut = imucal::EncoderLut(table);
  const double corrected_peak = angle_line_residual_peak_deg(run_rate_x(o, 90.0, 9 * kS), 250);
  // Left: quantisation (±0.5 count, 0.044°), the table's rounding, 0.06° noise (±3σ).
  EXPECT_LT(corrected_peak, 0.35);
}

}  // namespace
