#include "sim/gateway.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <string_view>
#include <variant>

#include <gimbal/version.hpp>

namespace gimbal::sim {
namespace {

template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

constexpr std::uint64_t kStatusEveryTicks = 250;  // 1 Hz
constexpr std::uint64_t kSlowEveryTicks = 50;     // 5 Hz full frames in reduced mode
constexpr std::size_t kReplyReserveBytes = 32;    // an Ack (11 B) or GatewayInfo (21 B)
// After a watchdog trip: a rate ramp to 0 this long (600 deg/s at 1500 deg/s² takes
// 0.4 s, the 360 deg/s of the default limits 0.24 s), then an angle hold where the shaft is.
constexpr std::int64_t kWatchdogBrakeNs = 300'000'000;
constexpr double kWatchdogDecelMdegS2 = 1'500'000.0;  // 1500 deg/s², below the servos' current limit

bool valid_reference_timeout(std::uint16_t ms) {
  return ms == 0 || (ms >= kMinReferenceTimeoutMs && ms <= kMaxReferenceTimeoutMs);
}

std::array<std::uint8_t, 3> firmware_version() {
  std::array<std::uint8_t, 3> v{};
  std::string_view s = version();
  for (std::size_t i = 0; i < 3 && !s.empty(); ++i) {
    unsigned n = 0;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), n);
    if (ec != std::errc{}) break;
    v[i] = static_cast<std::uint8_t>(n);
    s.remove_prefix(static_cast<std::size_t>(p - s.data()));
    if (!s.empty() && s.front() == '.') s.remove_prefix(1);
  }
  return v;
}

bool is_link_baud(std::uint32_t b) { return b == 115200 || b == 500000 || b == 1000000; }

bool reference_in_range(const ServoReference& r) {
  switch (r.mode) {
    case ControlMode::none: return true;
    case ControlMode::angle: return r.value >= 0 && r.value < 360000;
    case ControlMode::rate: return true;  // the servo clamps to its max rate
    case ControlMode::pwm: return r.value >= -1000 && r.value <= 1000;
  }
  return false;
}

}  // namespace

Gateway::Gateway(const VirtualGimbalOptions& o)
    : o_(o),
      servos_{ServoModel(o.servo_x, o.seed * 2 + 101), ServoModel(o.servo_y, o.seed * 2 + 202)},
      imu_(o),
      lookahead_ns_(imu_.max_lead_ns()),
      watchdog_timeout_ms_(static_cast<std::uint16_t>(o.reference_timeout_ms)),
      baud_(o.baud_bps),
      telemetry_(o.telemetry) {}

void Gateway::receive(std::span<const std::uint8_t> bytes, std::int64_t t_ns) {
  now_ns_ = std::max(now_ns_, t_ns);
  stats_.bytes_received += bytes.size();
  decoder_.feed(bytes, [this](const FrameView& f) { handle(f); });
}

void Gateway::reply_ack(MessageType type, std::uint8_t seq, AckStatus status) {
  ++stats_.acks_sent;
  if (status != AckStatus::ok) ++stats_.rejected_commands;
  queue(Ack{type, seq, status});
}

void Gateway::handle(const FrameView& f) {
  ++stats_.commands_received;
  const auto raw_type = static_cast<MessageType>(f.type);
  const auto type = message_type_from_byte(f.type);
  if (!type || !is_downlink(*type)) return reply_ack(raw_type, f.seq, AckStatus::unsupported);
  auto decoded = decode_message(f);
  if (!decoded) {
    const auto want = payload_size(*type);
    const bool bad_len = *type == MessageType::imu_calibration_chunk
                             ? (f.payload.size() < 6 || f.payload.size() > *want)
                             : f.payload.size() != *want;
    return reply_ack(*type, f.seq, bad_len ? AckStatus::bad_length : AckStatus::bad_value);
  }
  std::visit(
      Overloaded{
          [&](const Hello&) {
            GatewayInfo info;
            const auto v = firmware_version();
            info.firmware_major = v[0];
            info.firmware_minor = v[1];
            info.firmware_patch = v[2];
            info.baud_bps = pending_link_ ? pending_link_->baud_bps : baud_;
            info.telemetry = pending_link_ ? pending_link_->telemetry : telemetry_;
            info.rx_buffer_bytes = o_.rx_buffer_bytes;
            info.tx_buffer_bytes = o_.tx_buffer_bytes;
            queue(info);
          },
          [&](const LinkConfig& m) {
            if (!is_link_baud(m.baud_bps)) return reply_ack(*type, f.seq, AckStatus::bad_value);
            reply_ack(*type, f.seq, AckStatus::ok);
            pending_link_ = m;  // switches once the ack (and everything before it) is out
          },
          [&](const Reference& m) { handle_reference(m, f.seq); },
          [&](const WatchdogConfig& m) {
            const bool query = m.reference_timeout_ms == kWatchdogQuery;
            if (!query && !valid_reference_timeout(m.reference_timeout_ms))
              return reply_ack(*type, f.seq, AckStatus::bad_value);
            // A new host's setting cannot extend a dead controller's motion: the
            // timer keeps counting from the last contact.
            if (!query) watchdog_timeout_ms_ = m.reference_timeout_ms;
            reply_ack(*type, f.seq, AckStatus::ok);
            queue(watchdog_status(now_ns_));
          },
          [&](const KeepAlive& m) {
            if (have_counter_ && !watchdog_hold_ && m.config_counter == config_counter_) {
              last_contact_ns_ = now_ns_;
              ++stats_.keep_alives_accepted;
            } else {
              ++stats_.keep_alives_ignored;
            }
          },
          [&](const ControllerParams& m) {
            if (m.output_limit_permille > 1000) return reply_ack(*type, f.seq, AckStatus::bad_value);
            params_[static_cast<std::size_t>(m.servo)][static_cast<std::size_t>(m.loop)] = m;
            reply_ack(*type, f.seq, AckStatus::ok);
          },
          [&](const ImuCalibrationChunk& m) {
            for (std::size_t off = 0; off < m.length; off += kCanCalDataBytes) {
              ImuCalibrationData d;
              d.offset = static_cast<std::uint16_t>(m.offset + off);
              d.length = static_cast<std::uint8_t>(std::min<std::size_t>(kCanCalDataBytes, m.length - off));
              std::copy_n(m.data.begin() + static_cast<std::ptrdiff_t>(off), d.length, d.data.begin());
              can_to_imu(encode_imu_calibration_data(d, can_layout_), f.seq);
            }
          },
          [&](const ImuCalibrationCommit& m) {
            can_to_imu(encode_imu_calibration_commit(m, can_layout_), f.seq);
            queue(imu_output_status());  // the blob in use may have changed
          },
          [&](const ImuOutputConfig& m) {
            // The IMU node's setting (the CAN frame for it is not modelled).
            imu_output_ = m;
            reply_ack(*type, f.seq, AckStatus::ok);
            queue(imu_output_status());
          },
          [&](const ImuCalibrationRead& m) {
            ImuCalibrationReadback r;
            r.transfer_id = m.transfer_id;
            r.offset = m.offset;
            pending_read_ = r;
            can_to_imu(encode_imu_calibration_read({m.offset, m.length}, can_layout_), f.seq);
            queue(*pending_read_);
            pending_read_.reset();
          },
          [&](const SquareWaveTest& m) {
            const bool ok = (m.servo_mask & 3u) != 0 && (m.servo_mask & ~3u) == 0 && m.mode != ControlMode::none &&
                            m.period_end_ms > 0 && m.period_start_ms >= m.period_end_ms && m.total_ms > 0 &&
                            m.repeats > 0 && reference_in_range({m.mode, m.min_value}) &&
                            reference_in_range({m.mode, m.max_value});
            if (!ok) return reply_ack(*type, f.seq, AckStatus::bad_value);
            for (ServoId s : {ServoId::x, ServoId::y}) {
              const auto i = static_cast<std::size_t>(s);
              if (!(m.servo_mask & (1u << i)) || servos_[i].started()) continue;
              for (const auto& p : params_[i])
                if (p)
                  for (const CanFrame& c : encode_controller_params(*p)) can_to_servo(s, c);
              can_to_servo(s, encode_servo_command(s, ServoCommand::start));
            }
            square_wave_ = SquareWave{m, now_ns_};
            reply_ack(*type, f.seq, AckStatus::ok);
          },
          [&](const auto&) { reply_ack(*type, f.seq, AckStatus::unsupported); },
      },
      *decoded);
}

void Gateway::handle_reference(const Reference& r, std::uint8_t seq) {
  ++stats_.references_received;
  if (!reference_in_range(r.x) || !reference_in_range(r.y)) {
    reply_ack(MessageType::reference, seq, AckStatus::bad_value);
    return;
  }
  last_contact_ns_ = now_ns_;
  ever_contact_ = true;
  const bool rearm = watchdog_hold_;
  if (!have_counter_ || r.config_counter != config_counter_ || watchdog_hold_) {
    // The config pulse: write the stored controller parameters, then start.
    have_counter_ = true;
    config_counter_ = r.config_counter;
    watchdog_hold_ = false;
    ++restarts_;
    ++stats_.config_pulses_seen;
    square_wave_.reset();
    for (ServoId s : {ServoId::x, ServoId::y}) {
      for (const auto& p : params_[static_cast<std::size_t>(s)])
        if (p)
          for (const CanFrame& c : encode_controller_params(*p)) can_to_servo(s, c);
      can_to_servo(s, encode_servo_command(s, ServoCommand::start));
    }
  }
  references_ = {r.x, r.y};
  if (rearm) queue(watchdog_status(now_ns_));
}

WatchdogStatus Gateway::watchdog_status(std::int64_t t_ns) const {
  WatchdogStatus w;
  w.t_gateway_us = t_us(t_ns);
  w.reference_timeout_ms = watchdog_timeout_ms_;
  w.trips = watchdog_trips_;
  if (ever_contact_)
    w.since_contact_ms =
        static_cast<std::uint16_t>(std::clamp<std::int64_t>((t_ns - last_contact_ns_) / 1'000'000, 0, 0xFFFE));
  if (watchdog_timeout_ms_ == 0) w.state = WatchdogState::off;
  else if (watchdog_hold_) w.state = WatchdogState::tripped;
  else if (have_counter_) w.state = WatchdogState::armed;
  else w.state = WatchdogState::idle;
  return w;
}

void Gateway::watch_references(std::int64_t t) {
  if (watchdog_hold_) {
    const std::int64_t since = t - watchdog_trip_ns_;
    for (std::size_t i = 0; i < 2; ++i) {
      if (references_[i].mode == ControlMode::none) continue;
      if (since < kWatchdogBrakeNs) {
        // A ramp to 0 at kWatchdogDecel, not a step: a step makes the rate loop overshoot.
        const double r0 = watchdog_rate0_mdeg_s_[i];
        const double left = std::max(0.0, std::abs(r0) - kWatchdogDecelMdegS2 * static_cast<double>(since) * 1e-9);
        references_[i] = ServoReference{ControlMode::rate, static_cast<std::int32_t>(std::lround(std::copysign(left, r0)))};
      } else {
        // Then hold the angle the encoder reads (the host's safe stop, done here).
        references_[i] = ServoReference{
            ControlMode::angle,
            static_cast<std::int32_t>(std::lround(last_position_ticks_[i] * (360000.0 / 4096.0))) % 360000};
      }
    }
    return;
  }
  if (watchdog_timeout_ms_ == 0 || !have_counter_ || square_wave_) return;
  if (t - last_contact_ns_ <= std::int64_t{watchdog_timeout_ms_} * 1'000'000) return;
  watchdog_hold_ = true;
  watchdog_trip_ns_ = t;
  ++watchdog_trips_;
  ++stats_.watchdog_trips;
  for (std::size_t i = 0; i < 2; ++i) watchdog_rate0_mdeg_s_[i] = last_rate_mdeg_s_[i];
  watch_references(t);
  queue(watchdog_status(t), t);
}

void Gateway::can_to_servo(ServoId s, const CanFrame& f) {
  ServoModel& servo = servos_[static_cast<std::size_t>(s)];
  const auto addr = classify(f, can_layout_);
  if (!addr || addr->servo != s) return;
  switch (addr->kind) {
    case CanMessageKind::servo_reference:
      if (auto r = decode_servo_reference(f)) servo.set_reference(*r);
      break;
    case CanMessageKind::servo_param:
      if (auto p = decode_servo_param(f)) servo.write_param(*p);
      break;
    case CanMessageKind::servo_command:
      if (auto c = decode_servo_command(f)) servo.command(*c);
      break;
    default: break;
  }
}

void Gateway::can_to_imu(const CanFrame& f, std::uint8_t uart_seq) {
  const auto addr = classify(f, can_layout_);
  if (!addr) return;
  if (addr->kind == CanMessageKind::imu_calibration_data) {
    if (auto d = decode_imu_calibration_data(f))
      for (std::size_t i = 0; i < d->length && d->offset + i < imu_rx_blob_.size(); ++i)
        imu_rx_blob_[d->offset + i] = d->data[i];
    return;
  }
  if (addr->kind == CanMessageKind::imu_calibration_read) {
    // The IMU node answers a read with its info, then the bytes asked for.
    auto q = decode_imu_calibration_read(f);
    if (!q) return;
    ImuCalibrationInfo info;
    info.stored_bytes = static_cast<std::uint16_t>(imu_stored_blob_.size());
    info.capacity_bytes = o_.imu_calibration_capacity_bytes;
    info.stored_crc16 = crc16_ccitt_false(imu_stored_blob_);
    imu_to_gateway(encode_imu_calibration_info(info, can_layout_), uart_seq);
    const std::size_t end = std::min<std::size_t>(imu_stored_blob_.size(), std::size_t{q->offset} + q->length);
    for (std::size_t off = q->offset; off < end; off += kCanCalDataBytes) {
      ImuCalibrationData d;
      d.offset = static_cast<std::uint16_t>(off);
      d.length = static_cast<std::uint8_t>(std::min(kCanCalDataBytes, end - off));
      std::copy_n(imu_stored_blob_.begin() + static_cast<std::ptrdiff_t>(off), d.length, d.data.begin());
      imu_to_gateway(encode_imu_calibration_read_data(d, can_layout_), uart_seq);
    }
    return;
  }
  if (addr->kind != CanMessageKind::imu_calibration_commit) return;
  auto c = decode_imu_calibration_commit(f);
  if (!c) return;
  // The IMU node checks size and CRC of what it holds, stores it, and answers on CAN;
  // a refused commit leaves the stored calibration as it was.
  ImuCalibrationAck ack{c->transfer_id, AckStatus::bad_value};
  if (c->total_bytes > 0 && c->total_bytes <= o_.imu_calibration_capacity_bytes) {
    const std::span<const std::uint8_t> blob(imu_rx_blob_.data(), c->total_bytes);
    if (crc16_ccitt_false(blob) == c->blob_crc16) {
      imu_stored_blob_.assign(blob.begin(), blob.end());
      // The gateway does not look into the blob; the IMU applies it only when it
      // passes its own check.
      auto decoded = decode_calibration_blob(imu_stored_blob_);
      imu_blob_ = decoded ? std::optional<CalibrationBlob>(std::move(*decoded)) : std::nullopt;
      ack.status = AckStatus::ok;
    }
  }
  std::fill(imu_rx_blob_.begin(), imu_rx_blob_.end(), 0);
  imu_to_gateway(encode_imu_calibration_ack(ack, can_layout_), uart_seq);
}

void Gateway::imu_to_gateway(const CanFrame& f, std::uint8_t uart_seq) {
  const auto addr = classify(f, can_layout_);
  if (!addr) return;
  switch (addr->kind) {
    case CanMessageKind::imu_calibration_ack:
      if (auto back = decode_imu_calibration_ack(f)) reply_ack(MessageType::imu_calibration_commit, uart_seq, back->status);
      break;
    case CanMessageKind::imu_calibration_info:
      if (auto info = decode_imu_calibration_info(f); info && pending_read_) {
        pending_read_->stored_bytes = info->stored_bytes;
        pending_read_->capacity_bytes = info->capacity_bytes;
        pending_read_->stored_crc16 = info->stored_crc16;
      }
      break;
    case CanMessageKind::imu_calibration_read_data:
      if (auto d = decode_imu_calibration_data(f); d && pending_read_) {
        ImuCalibrationReadback& r = *pending_read_;
        if (d->offset < r.offset) break;
        const std::size_t at = d->offset - r.offset;
        for (std::size_t i = 0; i < d->length && at + i < kMaxCalibrationChunkBytes; ++i) r.data[at + i] = d->data[i];
        r.length = static_cast<std::uint8_t>(std::min(kMaxCalibrationChunkBytes, std::max<std::size_t>(r.length, at + d->length)));
      }
      break;
    default: break;
  }
}

ImuOutputStatus Gateway::imu_output_status() const {
  ImuOutputStatus st;
  st.calibrated = imu_output_.calibrated;
  st.blob_crc16 = imu_stored_blob_.empty() ? 0 : crc16_ccitt_false(imu_stored_blob_);
  if (!imu_output_.calibrated)
    st.state = ImuOutputState::off;
  else if (imu_stored_blob_.empty())
    st.state = ImuOutputState::no_calibration;
  else if (!imu_blob_)
    st.state = ImuOutputState::invalid_calibration;
  else if ((pending_link_ ? pending_link_->telemetry : telemetry_) != TelemetryMode::full)
    st.state = ImuOutputState::not_full_telemetry;
  else
    st.state = ImuOutputState::streaming;
  if (imu_output_.calibrated && imu_blob_) {
    // A sample's answer tells which of the selected sensors the blob has.
    const ImuCalibrated c = imu_calibrated(ImuSample{});
    st.gyro_sensor = c.gyro_sensor;
    st.accel_sensor = c.accel_sensor;
  }
  return st;
}

ImuCalibrated Gateway::imu_calibrated(const ImuSample& s) const {
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  ImuCalibrated c;
  c.data_index = s.data_index;
  c.gyro_rad_s = {kNan, kNan, kNan};
  c.accel_m_s2 = {kNan, kNan, kNan};
  if (!imu_blob_) return c;
  const auto raw = [&](std::uint8_t index) {
    const Vec3Lsb& v = index == kImuSensorAcc1   ? s.acc1_lsb
                       : index == kImuSensorAcc2 ? s.acc2_lsb
                       : index == kImuSensorGyr1 ? s.gyr1_lsb
                                                 : s.gyr2_lsb;
    return std::array<float, 3>{float(v[0]), float(v[1]), float(v[2])};  // int16 counts: exact in float32
  };
  const BlobSensor* acc = imu_blob_->find(imu_output_.accel_sensor);
  const BlobSensor* gyr = imu_blob_->find(imu_output_.gyro_sensor);
  std::array<float, 3> f{};
  if (acc) {
    f = CalibrationBlob::apply(*acc, raw(acc->index));
    c.accel_sensor = acc->index;
    c.accel_m_s2 = f;
  }
  // A g-sensitivity takes the selected accelerometer's calibrated value: without
  // it in the blob the gyro cannot be calibrated either.
  if (gyr && (!gyr->has_g_sensitivity || acc)) {
    c.gyro_sensor = gyr->index;
    c.gyro_rad_s = CalibrationBlob::apply(*gyr, raw(gyr->index), f);
  }
  return c;
}

std::optional<ServoReference> Gateway::square_wave_value(ServoId s, std::int64_t t_ns) {
  if (!square_wave_) return std::nullopt;
  const SquareWaveTest& w = square_wave_->test;
  if (!(w.servo_mask & (1u << static_cast<unsigned>(s)))) return std::nullopt;
  constexpr double kSettleMs = 2000.0;
  const double repeat_ms = static_cast<double>(w.total_ms) + kSettleMs;
  const double elapsed_ms = static_cast<double>(t_ns - square_wave_->start_ns) * 1e-6;
  if (elapsed_ms >= repeat_ms * w.repeats) {
    square_wave_.reset();
    return std::nullopt;
  }
  const double local_ms = std::fmod(elapsed_ms, repeat_ms);
  bool high = false;
  if (local_ms >= kSettleMs) {
    // Periods shrink linearly with the time they start at; the low half comes first.
    const double tau = local_ms - kSettleMs;
    double start = 0.0;
    for (;;) {
      const double p = w.period_start_ms + (double(w.period_end_ms) - w.period_start_ms) * (start / w.total_ms);
      if (tau < start + p) {
        high = tau - start >= 0.5 * p;
        break;
      }
      start += p;
    }
  }
  return ServoReference{w.mode, high ? w.max_value : w.min_value};
}

void Gateway::schedule_faults(const FaultPlan& plan) {
  faults_ = plan.device_faults().events;
  std::stable_sort(faults_.begin(), faults_.end(),
                   [](const FaultEvent& a, const FaultEvent& b) { return a.at_ns < b.at_ns; });
}

void Gateway::play_faults(std::int64_t t_ns) {
  while (!faults_.empty() && faults_.front().at_ns <= t_ns) {
    const FaultEvent e = faults_.front();
    faults_.erase(faults_.begin());
    if (e.kind == FaultKind::reset) {
      reset(t_ns);
    } else if (e.kind == FaultKind::silent) {
      const auto i = static_cast<std::size_t>(e.servo);
      if (!silent_[i]) ++stats_.servos_silenced;
      silent_[i] = true;
      servos_[i].set_reference({ControlMode::none, 0});  // a dead node drives nothing: the shaft coasts
    }
  }
}

// A watchdog or brown-out reset: everything the gateway held in RAM starts over;
// the servo and IMU nodes keep running, and the servos are told to hold.
void Gateway::reset(std::int64_t t_ns) {
  ++stats_.gateway_resets;
  epoch_ns_ = t_ns;
  have_counter_ = false;
  config_counter_ = 0;
  restarts_ = 0;
  watchdog_hold_ = false;
  watchdog_timeout_ms_ = static_cast<std::uint16_t>(o_.reference_timeout_ms);
  ever_contact_ = false;
  watchdog_trips_ = 0;
  references_ = {};
  params_ = {};
  square_wave_.reset();
  pending_commit_seq_.reset();
  std::fill(imu_rx_blob_.begin(), imu_rx_blob_.end(), 0);
  decoder_ = FrameDecoder{};
  encoder_ = FrameEncoder{};
  corrupt_seen_ = 0;
  servo_asm_ = {ServoStateAssembler{ServoId::x}, ServoStateAssembler{ServoId::y}};
  imu_asm_ = ImuSampleAssembler{};
  sent_data_set_num_ = 0;
  tick_index_ = 0;
  baud_ = o_.baud_bps;
  telemetry_ = o_.telemetry;
  pending_link_.reset();
  tx_.clear();
  uart_base_ns_ = t_ns;
  uart_bytes_ = 0;
  for (ServoId s : {ServoId::x, ServoId::y}) can_to_servo(s, encode_servo_command(s, ServoCommand::hold));
}

void Gateway::tick() {
  // A tick run late (a loaded host) still happens at its own time: the UART has
  // been drained up to t by the caller, so late ticks cost no extra drops.
  const std::int64_t t = next_tick_ns_;
  play_faults(t);

  watch_references(t);
  for (ServoId s : {ServoId::x, ServoId::y}) {
    const auto i = static_cast<std::size_t>(s);
    const ServoReference r = square_wave_value(s, t).value_or(references_[i]);
    if (!silent_[i]) can_to_servo(s, encode_servo_reference(s, r));
  }
  for (auto& servo : servos_) servo.advance_to(t + lookahead_ns_);

  std::array<ServoTelemetry, 2> servo_tm{};
  for (ServoId s : {ServoId::x, ServoId::y}) {
    const auto i = static_cast<std::size_t>(s);
    auto frames = encode_servo_state(s, servos_[i].take_sample(t));
    if (silent_[i]) continue;  // the node's frames never reach the gateway
    for (auto& c : frames) {
      c.t_ns = t;
      if (auto a = servo_asm_[i].push(c)) {
        servo_tm[i] = ServoTelemetry{s, t_us(a->t_first_ns), a->record};
        last_position_ticks_[i] = a->record.position_ticks;
        last_rate_mdeg_s_[i] = a->record.rate_mdeg_s;
      }
    }
  }
  const auto state_at = [this](std::int64_t ts) {
    const AxisState x = servos_[0].state_at(ts), y = servos_[1].state_at(ts);
    imucal::GimbalState<double> g;
    g.outer_rad = x.angle_rad;
    g.outer_rate_rad_s = x.rate_rad_s;
    g.outer_accel_rad_s2 = x.accel_rad_s2;
    g.inner_rad = y.angle_rad;
    g.inner_rate_rad_s = y.rate_rad_s;
    g.inner_accel_rad_s2 = y.accel_rad_s2;
    return g;
  };
  ImuData imu_tm{};
  const ImuSample imu_raw = imu_.sample(t, state_at);
  bool imu_complete = false;
  for (auto& c : encode_imu_sample(imu_raw, can_layout_)) {
    c.t_ns = t;
    if (auto a = imu_asm_.push(c)) {
      imu_tm = ImuData{t_us(a->t_first_ns), ++sent_data_set_num_, a->record};
      imu_complete = true;
    }
  }
  ++stats_.imu_samples;

  if (!pending_link_) {
    switch (telemetry_) {
      case TelemetryMode::full:
        if (!silent_[0]) queue(servo_tm[0], t);
        if (!silent_[1]) queue(servo_tm[1], t);
        queue(imu_tm, t);
        // The IMU's calibrated values of the same sample, computed from its own raw counts.
        if (imu_complete && imu_output_.calibrated && imu_blob_) queue(imu_calibrated(imu_raw), t);
        break;
      case TelemetryMode::reduced:
        // A reduced sample needs both servos: none while either is silent.
        if (!silent_[0] && !silent_[1] && servo_tm[0].state.sample_seq % 2 == 0)
          queue(make_reduced_sample(servo_tm[0], servo_tm[1], imu_tm), t);
        if (tick_index_ % kSlowEveryTicks == 0) {
          if (!silent_[0]) queue(servo_tm[0], t);
          if (!silent_[1]) queue(servo_tm[1], t);
          queue(imu_tm, t);
        }
        break;
      case TelemetryMode::off: break;
    }
    if (tick_index_ % kStatusEveryTicks == 0) {
      GatewayStatus st;
      st.t_gateway_us = t_us(t);
      st.config_counter = config_counter_;
      st.restarts_seen = restarts_;
      st.uart_rx_corrupt = static_cast<std::uint16_t>(decoder_.stats().corrupt);
      st.uart_tx_dropped = static_cast<std::uint16_t>(stats_.frames_dropped_tx_buffer);
      st.can_lost_x = static_cast<std::uint16_t>(servo_asm_[0].stats().incomplete);
      st.can_lost_y = static_cast<std::uint16_t>(servo_asm_[1].stats().incomplete);
      st.can_lost_imu = static_cast<std::uint16_t>(imu_asm_.stats().incomplete);
      queue(st, t);
    }
  }
  ++stats_.ticks;
  ++tick_index_;
  next_tick_ns_ += kTickNs;
}

std::int64_t Gateway::uart_next_start_ns() const {
  return uart_base_ns_ +
         static_cast<std::int64_t>(std::ceil(static_cast<double>(uart_bytes_) * 1e10 / static_cast<double>(baud_)));
}

bool Gateway::queue(const Message& m, std::int64_t t_ns) {
  FrameBuffer buf;
  const std::size_t n = encoder_.encode(m, buf);  // seq assigned before the buffer check
  // Telemetry leaves room for one reply, so Ack and GatewayInfo get through even
  // when telemetry overloads the link (the PC can still connect and fix the baud).
  const bool reply = std::holds_alternative<Ack>(m) || std::holds_alternative<GatewayInfo>(m);
  const std::size_t room = reply ? o_.tx_buffer_bytes : o_.tx_buffer_bytes - kReplyReserveBytes;
  if (tx_.size() + n > room) {
    ++stats_.frames_dropped_tx_buffer;
    stats_.bytes_dropped_tx_buffer += n;
    return false;
  }
  if (tx_.empty() && uart_next_start_ns() < t_ns) {  // the line was idle
    uart_base_ns_ = t_ns;
    uart_bytes_ = 0;
  }
  tx_.insert(tx_.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  ++stats_.frames_sent;
  return true;
}

void Gateway::take_tx(std::int64_t t_ns, std::vector<std::uint8_t>& out) {
  while (!tx_.empty() && uart_next_start_ns() <= t_ns) {
    out.push_back(tx_.front());
    tx_.pop_front();
    ++uart_bytes_;
    ++stats_.bytes_sent;
  }
  if (pending_link_ && tx_.empty() && uart_next_start_ns() <= t_ns) {
    baud_ = pending_link_->baud_bps;
    const bool changed = telemetry_ != pending_link_->telemetry;
    telemetry_ = pending_link_->telemetry;
    pending_link_.reset();
    uart_base_ns_ = t_ns;
    uart_bytes_ = 0;
    if (changed && imu_output_.calibrated) queue(imu_output_status(), t_ns);
  }
}

VirtualGimbalMotion Gateway::motion() const {
  VirtualGimbalMotion m;
  const std::int64_t t = std::max<std::int64_t>(0, next_tick_ns_ - kTickNs);
  m.t_s = static_cast<double>(t) * 1e-9;
  const AxisState x = servos_[0].state_at(t), y = servos_[1].state_at(t);
  m.x_angle_rad = x.angle_rad;
  m.x_rate_rad_s = x.rate_rad_s;
  m.y_angle_rad = y.angle_rad;
  m.y_rate_rad_s = y.rate_rad_s;
  m.references_received = stats_.references_received;
  if (ever_contact_) m.last_contact_s = static_cast<double>(last_contact_ns_) * 1e-9;
  m.watchdog = watchdog_status(t).state;
  m.watchdog_trips = stats_.watchdog_trips;
  return m;
}

VirtualGimbalStats Gateway::stats() const {
  VirtualGimbalStats s = stats_;
  s.corrupt_frames_received = decoder_.stats().corrupt;
  s.sim_time_s = static_cast<double>(next_tick_ns_) * 1e-9;
  s.baud_bps = baud_;
  s.telemetry = telemetry_;
  return s;
}

}  // namespace gimbal::sim
