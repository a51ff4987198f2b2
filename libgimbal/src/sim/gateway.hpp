#pragma once
// The gateway emulator: UART frames in, CAN to the servo and IMU nodes, telemetry
// frames out through a finite TX buffer that drains at baud/10 bytes per second.
// No I/O and no clock of its own: the caller feeds received bytes, runs ticks and
// takes the bytes the UART has started to send, all on the gateway clock (ns since
// power-up). Not thread-safe.

#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <span>
#include <vector>

#include <gimbal/can_codec.hpp>
#include <gimbal/fault_injection.hpp>
#include <gimbal/frame_codec.hpp>
#include <gimbal/imu_calibration_blob.hpp>
#include <gimbal/protocol.hpp>
#include <gimbal/virtual_gimbal.hpp>

#include "sim/imu_model.hpp"
#include "sim/servo_model.hpp"

namespace gimbal::sim {

inline constexpr std::int64_t kTickNs = 4'000'000;  // 250 Hz

class Gateway {
 public:
  explicit Gateway(const VirtualGimbalOptions& options);

  // Bytes that arrived on the UART at t_ns (≥ every earlier call's time).
  void receive(std::span<const std::uint8_t> bytes, std::int64_t t_ns);
  // Runs the device tick at `tick_ns()` and schedules the next one.
  void tick();
  std::int64_t tick_ns() const noexcept { return next_tick_ns_; }

  // Moves the bytes the UART has started sending by t_ns to `out` (appends).
  void take_tx(std::int64_t t_ns, std::vector<std::uint8_t>& out);
  bool tx_pending() const noexcept { return !tx_.empty(); }

  VirtualGimbalStats stats() const;
  VirtualGimbalMotion motion() const;
  std::vector<std::uint8_t> imu_blob() const { return imu_stored_blob_; }
  // Link write failures the caller saw (bytes the host never got).
  void count_link_loss(std::uint64_t bytes) noexcept { stats_.bytes_lost_link_full += bytes; }
  void count_late_tick() noexcept { ++stats_.late_ticks; }
  // Device faults (reset, silent) to play at their gateway times; replaces earlier ones.
  void schedule_faults(const FaultPlan& plan);

 private:
  struct SquareWave {
    SquareWaveTest test;
    std::int64_t start_ns = 0;
  };
  void handle(const FrameView& f);
  void handle_reference(const Reference& r, std::uint8_t seq);
  // The reference watchdog (docs/protocol.md): checked every tick.
  void watch_references(std::int64_t t_ns);
  WatchdogStatus watchdog_status(std::int64_t t_ns) const;
  void reply_ack(MessageType type, std::uint8_t seq, AckStatus status);
  // Queues an uplink frame; false (counted) when the TX buffer cannot take it whole.
  bool queue(const Message& m) { return queue(m, now_ns_); }
  bool queue(const Message& m, std::int64_t t_ns);
  std::int64_t uart_next_start_ns() const;
  // CAN: the gateway's frames to the nodes, and the IMU's answers back.
  void can_to_servo(ServoId s, const CanFrame& f);
  void can_to_imu(const CanFrame& f, std::uint8_t uart_seq);
  // The IMU node's answers on CAN (ack, read info and data), back to the UART.
  void imu_to_gateway(const CanFrame& f, std::uint8_t uart_seq);
  // The IMU node's calibrated output: what it reports, and its values for one sample.
  ImuOutputStatus imu_output_status() const;
  ImuCalibrated imu_calibrated(const ImuSample& s) const;
  std::optional<ServoReference> square_wave_value(ServoId s, std::int64_t t_ns);
  std::uint32_t t_us(std::int64_t t_ns) const { return static_cast<std::uint32_t>((t_ns - epoch_ns_) / 1000); }
  void play_faults(std::int64_t t_ns);
  void reset(std::int64_t t_ns);

  const VirtualGimbalOptions& o_;
  std::array<ServoModel, 2> servos_;
  ImuModel imu_;
  std::int64_t lookahead_ns_ = 0;  // the plant runs ahead of the tick when τ > 0

  FrameDecoder decoder_;
  FrameEncoder encoder_;
  std::uint64_t corrupt_seen_ = 0;
  std::int64_t now_ns_ = 0;
  std::int64_t next_tick_ns_ = 0;
  std::uint64_t tick_index_ = 0;

  // Session state.
  bool have_counter_ = false;
  std::uint8_t config_counter_ = 0;
  std::uint16_t restarts_ = 0;
  // Watchdog: the last Reference or accepted KeepAlive; after a trip the servos
  // get rate 0 for kWatchdogBrakeNs, then hold the angle they were at.
  std::uint16_t watchdog_timeout_ms_ = 0;
  std::int64_t last_contact_ns_ = 0;
  bool ever_contact_ = false;
  bool watchdog_hold_ = false;
  std::int64_t watchdog_trip_ns_ = 0;
  std::uint16_t watchdog_trips_ = 0;
  std::array<std::uint16_t, 2> last_position_ticks_{};
  std::array<std::int32_t, 2> last_rate_mdeg_s_{};
  std::array<double, 2> watchdog_rate0_mdeg_s_{};
  std::array<ServoReference, 2> references_{};
  std::array<std::array<std::optional<ControllerParams>, 2>, 2> params_{};  // [servo][loop]
  std::optional<SquareWave> square_wave_;

  // Assembly on the gateway's CAN side.
  std::array<ServoStateAssembler, 2> servo_asm_{ServoStateAssembler{ServoId::x}, ServoStateAssembler{ServoId::y}};
  ImuSampleAssembler imu_asm_;
  CanLayout can_layout_;
  std::uint16_t sent_data_set_num_ = 0;

  // IMU calibration store (the IMU node's side).
  std::vector<std::uint8_t> imu_rx_blob_ = std::vector<std::uint8_t>(kMaxCalibrationBlobBytes, 0);
  std::vector<std::uint8_t> imu_stored_blob_;
  std::optional<std::uint8_t> pending_commit_seq_;
  // The stored blob as the IMU applies it (nullopt: none stored, or it fails its
  // check), and the calibrated output asked for. The IMU keeps both through a
  // gateway reset.
  std::optional<CalibrationBlob> imu_blob_;
  ImuOutputConfig imu_output_{};
  // A read being answered: the UART request's transfer id and the answer so far.
  std::optional<ImuCalibrationReadback> pending_read_;

  // UART TX.
  std::uint32_t baud_;
  TelemetryMode telemetry_;
  std::optional<LinkConfig> pending_link_;
  std::deque<std::uint8_t> tx_;
  std::int64_t uart_base_ns_ = 0;
  std::int64_t uart_bytes_ = 0;  // bytes started since uart_base_ns_

  // Device faults: the gateway clock restarts at a reset; a silent servo node.
  std::int64_t epoch_ns_ = 0;
  std::vector<FaultEvent> faults_;  // by time, not yet played
  std::array<bool, 2> silent_{false, false};

  VirtualGimbalStats stats_{};
};

}  // namespace gimbal::sim
