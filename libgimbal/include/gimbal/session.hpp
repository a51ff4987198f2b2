#pragma once
// A connection to a gateway over a ByteStream: the handshake (Hello → GatewayInfo,
// LinkConfig → Ack), request/response with deadlines and retries, the uplink
// decoded and converted to SI (<gimbal/telemetry.hpp>), link health, and link-lost
// detection (no telemetry for link_lost_ms, or Errc::link_lost from the stream).
//
// Two ways to receive:
//  - pump(deadline): the caller's thread reads and decodes until the deadline. With
//    a FakeClock and a MemoryPipe every test is exact.
//  - start_receiver(): a thread pumps; the caller reads results (samples, health)
//    from any thread. Requests then wait on the receiver.
// Writes (send, request) come from one thread at a time.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gimbal/byte_stream.hpp>
#include <gimbal/clock.hpp>
#include <gimbal/export.hpp>
#include <gimbal/frame_codec.hpp>
#include <gimbal/protocol.hpp>
#include <gimbal/telemetry.hpp>

namespace gimbal {

struct SessionOptions {
  // Telemetry asked for in connect() by a LinkConfig at the gateway's current baud;
  // nullopt keeps what the gateway reports. Full needs ≥ 500 kbaud on a real UART.
  std::optional<TelemetryMode> telemetry = TelemetryMode::full;
  // With `telemetry` unset and this > 0: full when the gateway reports at least this
  // baud, else reduced (the gateway knows its baud; a bare tty path does not).
  std::uint32_t full_telemetry_min_baud = 0;
  std::int64_t request_timeout_ms = 100;  // per attempt
  int retries = 2;                        // further attempts after the first
  std::int64_t link_lost_ms = 100;        // no telemetry for this long: link lost
  // The gateway's reference watchdog, set by a WatchdogConfig in connect():
  // the servos stop (rate 0, then hold) when no Reference or KeepAlive of this
  // session's controller came for this long. 0 turns it off; nullopt leaves the
  // gateway's setting alone and only asks for its state (what status and monitor
  // do: they command nothing; a gateway without a watchdog is no error then).
  std::optional<std::uint16_t> reference_timeout_ms = kDefaultReferenceTimeoutMs;
  // Once this session sent a Reference and while no Controller::run() streams,
  // a KeepAlive goes out when nothing was sent for this long, so the last command
  // stays in force while the host lives. Must be below reference_timeout_ms / 2.
  std::int64_t keep_alive_ms = 50;
  std::size_t max_queued_samples = 1 << 16;  // older samples are dropped (counted) past this
  TelemetryAssemblerOptions assembler;

  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

// Faults the session detected, counted once per episode.
struct SessionFaults {
  std::uint64_t hangups = 0;             // the stream hung up or failed
  std::uint64_t telemetry_timeouts = 0;  // no telemetry for link_lost_ms
  std::uint64_t gateway_resets = 0;      // the gateway clock jumped back (state lost)
  std::uint64_t servo_silences = 0;      // a servo's frames stopped while the rest flowed
  std::uint64_t watchdog_trips = 0;      // the gateway reported a trip after this session drove the servos
};

enum class DeviceFaultKind { gateway_reset, servo_silent };
GIMBAL_EXPORT std::string_view to_string(DeviceFaultKind k) noexcept;

// Motion can no longer be trusted although the link may be alive.
struct DeviceFault {
  DeviceFaultKind kind = DeviceFaultKind::gateway_reset;
  std::string message;
};

struct LinkHealth {
  bool up = false;                   // telemetry within link_lost_ms and the stream alive
  std::string down_reason;           // why not, when !up
  // Counted over the last second of arrival and divided by the gateway-clock time
  // those samples span (the host's time only while no samples arrive), so a backlog
  // read at once after connecting does not inflate them.
  double frames_per_s = 0.0;         // good frames
  double samples_per_s = 0.0;        // assembled servo ticks
  double imu_samples_per_s = 0.0;    // distinct IMU samples
  double since_telemetry_s = 0.0;    // host time since the last telemetry frame
  DecoderStats decoder;              // good, corrupt, dropped (seq gaps), …
  AssemblerStats assembler;
  std::uint64_t samples_discarded = 0;  // queue overflow (nobody took them)
  std::uint64_t unknown_frames = 0;     // CRC-valid frames that did not decode
  std::optional<GatewayStatus> gateway;  // the last 1 Hz status
  std::optional<WatchdogStatus> watchdog;  // the last watchdog report (connect, trips)
  std::optional<ImuOutputStatus> imu_output;  // the last report of the IMU's calibrated output
  std::uint64_t keep_alives_sent = 0;
  SessionFaults faults;
  std::optional<DeviceFault> device_fault;  // the first one, while it lasts
};

class GIMBAL_EXPORT Session {
 public:
  // Takes the stream, sends Hello (retrying), waits for GatewayInfo, then asks for
  // the telemetry mode. Errors: Errc::timeout (no answer after all retries; the
  // message says how many), Errc::device_nack (the gateway refused LinkConfig),
  // Errc::unsupported (another protocol version), the stream's own errors.
  // Throws std::invalid_argument when options fail validate().
  static Result<std::unique_ptr<Session>> connect(std::unique_ptr<ByteStream> stream,
                                                  const SessionOptions& options = {});
  ~Session();  // stops the receiver, closes the stream; never throws
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const GatewayInfo& gateway_info() const noexcept;
  TelemetryMode telemetry_mode() const noexcept;
  Clock& clock() const noexcept;
  ByteStream& stream() noexcept;

  // Fire and forget (references, every tick). Errc::link_lost / timeout from the stream.
  Result<void> send(const Message& m, std::int64_t deadline_ns);
  // The reference timeout this session set at connect (0: none set, or off).
  std::uint16_t reference_timeout_ms() const noexcept;

  // While true (Controller::run sets it), no KeepAlive is sent: a controller that
  // stalls must let the gateway's watchdog trip. Any thread.
  void set_streaming(bool on) noexcept;

  // Sends and waits for the Ack of this frame, retrying on timeout. Errc::device_nack
  // (with the status) when the gateway refuses, Errc::timeout after all attempts.
  Result<void> request(const Message& m);
  // Reads [offset, offset + length) of the IMU's stored calibration blob (length 0:
  // only its size, capacity and CRC), retrying on timeout like request().
  Result<ImuCalibrationReadback> read_imu_calibration(std::uint16_t offset, std::uint8_t length);

  // Switches the IMU's calibrated output (imu_calibrated frames, full telemetry only)
  // and returns the status the gateway reports after its Ack; its state says whether
  // values stream (no calibration stored, one failing its check, not full telemetry).
  // Errors as request(); Errc::device_nack "unsupported" from a gateway without it.
  Result<ImuOutputStatus> set_imu_output(const ImuOutputConfig& config);

  // Reads and decodes until deadline_ns (returns early when `until_sample` and a
  // sample was completed). Not to be mixed with start_receiver().
  Result<void> pump(std::int64_t deadline_ns, bool until_sample = false);
  void start_receiver();
  void stop_receiver() noexcept;
  bool receiver_running() const noexcept;

  // Waits (pumping, or for the receiver) until now ≥ t_ns; link errors are recorded,
  // not returned (see health()).
  void wait_until(std::int64_t t_ns);

  // Moves queued samples to `out` (appending); returns how many.
  std::size_t take_samples(std::vector<TelemetrySample>& out);
  std::optional<TelemetrySample> latest() const;
  LinkHealth health() const;
  // Errc::link_lost with the reason when the link is down.
  Result<void> check_link() const;
  // A gateway reset (its clock went back; telemetry after it is not queued: the
  // samples would start a new time base) stays until the session ends; a silent
  // servo (no frame of it for link_lost_ms while others arrive) lasts while it is silent.
  std::optional<DeviceFault> device_fault() const;

  void close() noexcept;

 private:
  struct Impl;
  explicit Session(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gimbal
