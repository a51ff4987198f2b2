#pragma once
// A scripted gateway for session/control tests: it sits on the device end of a
// MemoryPipe and runs inside the clock. SteppingClock advances time in small steps
// and calls the gateway at each, so the whole exchange is single-threaded and exact.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include <gimbal/byte_stream.hpp>
#include <gimbal/clock.hpp>
#include <gimbal/frame_codec.hpp>
#include <gimbal/protocol.hpp>
#include <gimbal/units.hpp>

namespace gimbal::testing {

class SteppingClock final : public Clock {
 public:
  static constexpr std::int64_t kStepNs = 500'000;
  std::function<void(std::int64_t)> on_step;

  std::int64_t now_ns() const override { return t_; }
  void sleep_until(std::int64_t t_ns) override {
    while (t_ < t_ns) {
      t_ = std::min(t_ns, (t_ / kStepNs + 1) * kStepNs);
      if (on_step && !in_step_) {
        in_step_ = true;
        on_step(t_);
        in_step_ = false;
      }
    }
  }
  bool advances_by_itself() const noexcept override { return false; }

 private:
  std::int64_t t_ = 0;
  bool in_step_ = false;
};

struct FakeGatewayScript {
  int ignore_hellos = 0;                                // the first N hellos get no answer
  std::optional<AckStatus> link_config_answer = AckStatus::ok;  // nullopt: never acked
  std::optional<AckStatus> watchdog_config_answer = AckStatus::ok;  // nullopt: never acked
  TelemetryMode telemetry = TelemetryMode::full;        // at power-up
  std::uint8_t protocol_version = kProtocolVersion;
  bool stream_before_hello = false;                     // telemetry only after the handshake
  std::int64_t telemetry_until_ns = -1;                 // stop sending telemetry then; -1 never
  int skip_every_nth_x = 0;                             // generate but do not send (seq gap)
  double imu_offset_s = 0.001;                          // IMU sample time after the servo X sample
};

class FakeGateway {
 public:
  static constexpr std::int64_t kTickNs = 4'000'000;

  FakeGateway(ByteStream& device, SteppingClock& clock, FakeGatewayScript script = {})
      : dev_(device), clock_(clock), s_(script), mode_(script.telemetry) {
    clock_.on_step = [this](std::int64_t t) { step(t); };
  }
  ~FakeGateway() { clock_.on_step = nullptr; }

  void step(std::int64_t now_ns) {
    std::array<std::uint8_t, 512> buf{};
    for (;;) {
      auto got = dev_.read(buf, now_ns);
      if (!got || *got == 0) break;
      decoder_.feed(std::span<const std::uint8_t>(buf.data(), *got), [&](const FrameView& f) { on_frame(f); });
    }
    // Servo model: rate mode integrates, angle mode snaps to the target.
    for (; next_tick_ns_ <= now_ns; next_tick_ns_ += kTickNs) {
      const double dt = kTickNs * 1e-9;
      for (int i = 0; i < 2; ++i) {
        const ServoReference& r = i == 0 ? last_ref_.x : last_ref_.y;
        if (r.mode == ControlMode::rate) {
          rate_mdeg_s_[i] = r.value;
          angle_mdeg_[i] += r.value * dt;
        } else if (r.mode == ControlMode::angle) {
          rate_mdeg_s_[i] = 0;
          angle_mdeg_[i] = r.value;
        }
        angle_mdeg_[i] = std::fmod(angle_mdeg_[i] + 360000.0, 360000.0);
      }
      if ((hello_seen_ || s_.stream_before_hello) &&
          (s_.telemetry_until_ns < 0 || next_tick_ns_ < s_.telemetry_until_ns))
        emit(next_tick_ns_);
      ++tick_;
    }
  }

  int hellos = 0, link_configs = 0, watchdog_configs = 0;
  std::vector<KeepAlive> keep_alives;
  std::vector<std::int64_t> keep_alive_times_ns;
  std::optional<std::uint16_t> reference_timeout_ms;
  std::vector<Reference> references;
  std::vector<std::int64_t> reference_times_ns;
  std::uint64_t x_frames_skipped = 0;
  TelemetryMode mode() const { return mode_; }
  double angle_deg(int axis) const { return angle_mdeg_[axis] / 1000.0; }

 private:
  void write(const Message& m, bool skip = false) {
    FrameBuffer b{};
    const std::size_t n = enc_.encode(m, b);
    if (!skip) (void)dev_.write(std::span<const std::uint8_t>(b.data(), n), clock_.now_ns());
  }

  void on_frame(const FrameView& f) {
    auto m = decode_message(f);
    if (!m) return;
    if (std::holds_alternative<Hello>(*m)) {
      if (hellos++ < s_.ignore_hellos) return;
      hello_seen_ = true;
      GatewayInfo gi;
      gi.protocol_version = s_.protocol_version;
      gi.firmware_major = 1;
      gi.baud_bps = 1000000;
      gi.telemetry = mode_;
      gi.rx_buffer_bytes = 256;
      gi.tx_buffer_bytes = 512;
      write(gi);
    } else if (const auto* lc = std::get_if<LinkConfig>(&*m)) {
      ++link_configs;
      if (!s_.link_config_answer) return;
      write(Ack{MessageType::link_config, f.seq, *s_.link_config_answer});
      if (*s_.link_config_answer == AckStatus::ok) mode_ = lc->telemetry;
    } else if (const auto* wc = std::get_if<WatchdogConfig>(&*m)) {
      ++watchdog_configs;
      if (!s_.watchdog_config_answer) return;
      write(Ack{MessageType::watchdog_config, f.seq, *s_.watchdog_config_answer});
      if (*s_.watchdog_config_answer == AckStatus::ok && wc->reference_timeout_ms != kWatchdogQuery)
        reference_timeout_ms = wc->reference_timeout_ms;
    } else if (const auto* k = std::get_if<KeepAlive>(&*m)) {
      keep_alives.push_back(*k);
      keep_alive_times_ns.push_back(clock_.now_ns());
    } else if (const auto* r = std::get_if<Reference>(&*m)) {
      references.push_back(*r);
      reference_times_ns.push_back(clock_.now_ns());
      last_ref_ = *r;
    }
  }

  ServoTelemetry servo(ServoId id, std::uint32_t t_us) const {
    const int i = id == ServoId::x ? 0 : 1;
    ServoTelemetry st;
    st.servo = id;
    st.t_gateway_us = t_us;
    st.state.sample_seq = static_cast<std::uint16_t>(tick_);
    st.state.position_ticks = static_cast<std::uint16_t>(std::lround(angle_mdeg_[i] / 360000.0 * 4096) % 4096);
    st.state.rate_mdeg_s = static_cast<std::int32_t>(rate_mdeg_s_[i]);
    st.state.current_ma = static_cast<std::int16_t>(100 + i);
    st.state.pwm_permille = static_cast<std::int16_t>(-20 * (i + 1));
    st.state.reference = id == ServoId::x ? last_ref_.x : last_ref_.y;
    return st;
  }

  ImuData imu(std::uint32_t t_us) const {
    ImuData d;
    d.t_gateway_us = t_us;
    d.sent_data_set_num = static_cast<std::uint16_t>(tick_ + 7);
    d.sample.data_index = static_cast<std::uint16_t>(tick_);
    d.sample.gyr1_lsb = {static_cast<std::int16_t>(tick_ % 1000), 2, 3};
    d.sample.gyr2_lsb = {4, 5, 6};
    d.sample.acc1_lsb = {7, 8, 16384};
    d.sample.acc2_lsb = {10, 11, 12};
    d.sample.comp_lsb = {13, 14, 15};
    d.sample.temp_mpu6050_lsb = 340;    // 37.53 °C
    d.sample.temp_l3g4200d_lsb = -3;    // 28 °C
    d.sample.abs_p_temp_cdeg_c = 2512;
    d.sample.abs_p_cpa = 10132500;
    return d;
  }

  void emit(std::int64_t t_ns) {
    // Gateway clock = test clock + 1 s, in µs (wraps are not exercised here).
    const auto t_us = static_cast<std::uint32_t>(t_ns / 1000 + 1'000'000);
    const auto imu_us = static_cast<std::uint32_t>(t_us + static_cast<std::int64_t>(s_.imu_offset_s * 1e6));
    if (mode_ == TelemetryMode::full) {
      const bool skip = s_.skip_every_nth_x > 0 && tick_ % s_.skip_every_nth_x == s_.skip_every_nth_x - 1;
      if (skip) ++x_frames_skipped;
      write(servo(ServoId::x, t_us), skip);
      write(servo(ServoId::y, t_us + 150));
      write(imu(imu_us));
    } else if (mode_ == TelemetryMode::reduced) {
      if (tick_ % 50 == 0) {
        write(servo(ServoId::x, t_us));
        write(servo(ServoId::y, t_us + 150));
        write(imu(imu_us));
      }
      if (tick_ % 2 == 0) write(make_reduced_sample(servo(ServoId::x, t_us), servo(ServoId::y, t_us + 150), imu(imu_us)));
    }
    if (tick_ % 250 == 0) {
      GatewayStatus gs;
      gs.t_gateway_us = t_us;
      gs.config_counter = last_ref_.config_counter;
      write(gs);
    }
  }

  ByteStream& dev_;
  SteppingClock& clock_;
  FakeGatewayScript s_;
  TelemetryMode mode_;
  FrameDecoder decoder_;
  FrameEncoder enc_;
  bool hello_seen_ = false;
  Reference last_ref_{};
  std::int64_t next_tick_ns_ = 0;
  std::int64_t tick_ = 0;
  std::array<double, 2> angle_mdeg_{10000.0, 20000.0};
  std::array<double, 2> rate_mdeg_s_{0, 0};
};

}  // namespace gimbal::testing
