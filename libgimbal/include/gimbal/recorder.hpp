#pragma once
// Recording: telemetry samples → run-log rows (docs/spec/log-format.md) through
// imucal::RunLogWriter, the one writer of the format, and the Matlab/Octave export
// at the end. Angles in degrees and rates in deg/s at this edge; IMU values in raw
// counts. `t` is the gateway's sample time (servo X) from the first row, not the
// PC's receive time: USB-serial latency (FTDI: 1–16 ms lumps) would smear it.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <gimbal/clock.hpp>
#include <gimbal/export.hpp>
#include <gimbal/live_feed.hpp>
#include <gimbal/servo_command.hpp>
#include <gimbal/session.hpp>
#include <gimbal/telemetry.hpp>
#include <imucal/run_log.hpp>

namespace gimbal {

struct RecorderOptions {
  std::filesystem::path csv_path;                   // required
  std::optional<std::filesystem::path> matlab_path;  // written by close()
  // Metadata (log-format.md keys): rate_hz, created are filled when empty.
  std::string device, profile, imu, note;
  double rate_hz = 250.0;
  std::string created;  // ISO 8601; empty: now (UTC)
  ZeroOffsets zero;     // subtracted from the recorded angles (and noted in the header)
  // Flushes to the OS (write + fdatasync) after the first row, then whenever this
  // much device time or wall time passed with rows buffered: a killed recorder
  // loses at most this much.
  double flush_interval_s = 1.0;
  // Host time for the wall-time flush and the length of a gap (not owned; nullptr:
  // steady_clock()). Give the session's clock in tests on fake time.
  Clock* clock = nullptr;
  // A recording is expensive: an existing CSV or Matlab file is refused unless this is set.
  bool overwrite = false;
  // Create the CSV's folder when it is missing (one level, for the default logs/
  // folder); other missing folders are refused, naming the folder.
  bool create_directory = false;
  // Step of imu_data_index from row to row when every IMU sample is in the log:
  // 1 in full telemetry, 2 in reduced (a row per second servo sample). Written as
  // `imu_index_step` when not 1, so a reader does not count the skipped samples as lost.
  int imu_index_step = 1;
  // The IMU's calibrated output was switched on with this selection: its values go
  // into calibrated_columns() after the standard ones (NaN where a row has none).
  std::optional<ImuOutputConfig> calibrated;

  // rate_hz and imu_index_step of the rows the gateway sends in this mode.
  GIMBAL_EXPORT void set_telemetry(TelemetryMode mode);

  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

struct RecorderSummary {
  std::uint64_t rows = 0;
  double duration_s = 0.0;          // t of the last row
  std::uint64_t imu_fresh_rows = 0;  // rows with a new IMU sample
  std::uint64_t rows_without_y = 0;
  std::uint64_t gaps = 0;           // `# gap:` lines written
  std::filesystem::path csv_path;
  std::optional<std::filesystem::path> matlab_path;
  GIMBAL_EXPORT std::string brief() const;  // "recorded N rows (S s) to FILE"
};

// The row layout: standard_columns() order.
GIMBAL_EXPORT std::vector<std::string> recorder_columns();
// The columns of the IMU's calibrated output (log-format.md allows unknown columns):
// `<gyro>_cal_{x,y,z}` in rad/s, then `<accel>_cal_{x,y,z}` in m/s², the sensors
// named as in the log ("gyr1_cal_x", …, "acc1_cal_z").
GIMBAL_EXPORT std::vector<std::string> calibrated_columns(const ImuOutputConfig& c);
// Appends a sample's calibrated values in calibrated_columns(c) order: NaN for a
// sensor the sample does not carry.
GIMBAL_EXPORT void append_calibrated(const TelemetrySample& s, const ImuOutputConfig& c, std::vector<double>& row);
// One sample → values in recorder_columns() order; t relative to t0_device_s.
GIMBAL_EXPORT std::vector<double> to_row(const TelemetrySample& s, double t0_device_s, const ZeroOffsets& zero);
// "2024-05-01T12:34:56Z" for a system-clock time.
GIMBAL_EXPORT std::string iso8601_utc(std::chrono::system_clock::time_point t);
// "logs/gimbal_20240501_123456.csv": local time, as the seed named its files.
GIMBAL_EXPORT std::filesystem::path dated_log_path(const std::filesystem::path& dir, std::string_view extension,
                                                  std::chrono::system_clock::time_point t);

// The `writer` metadata value of every log the Recorder writes ("libgimbal 0.1.0");
// it starts with imucal::kRecorderWriterPrefix, which promises the final stop line.
GIMBAL_EXPORT std::string recorder_writer();

// Why `path` must not be the name of a Matlab/Octave export, with a suggestion; nullopt
// when it may. The script is run as `run('NAME.m')`, which needs a `.m` file whose
// stem is a valid identifier (a letter, then letters, digits, '_'; at most 63) that is
// no keyword and shadows no function a lab script calls (run, load, plot, disp, sum,
// ...: matlab_shadowed_names()) nor an array the script creates (t, IMU_Acc1, ...).
GIMBAL_EXPORT std::optional<std::string> matlab_name_problem(const std::filesystem::path& path);
GIMBAL_EXPORT const std::vector<std::string_view>& matlab_shadowed_names();

// The checks open() makes before it creates anything, for a caller that wants them
// before it moves the gimbal: the files exist (without overwrite), the folder is
// missing (without create_directory), a bad Matlab name. Errc::invalid_data naming the path.
GIMBAL_EXPORT Result<void> check_recording_paths(const RecorderOptions& options);

// Not thread-safe, except that start()/stop() run add() on a thread of its own.
class GIMBAL_EXPORT Recorder {
 public:
  // Checks the paths (check_recording_paths()), creates the file (O_EXCL unless
  // overwrite) and writes the header (Errc::io_error naming the path).
  // Throws std::invalid_argument when options fail validate().
  static Result<std::unique_ptr<Recorder>> open(const RecorderOptions& options);
  ~Recorder();  // stop(), close(); never throws
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  Result<void> add(const TelemetrySample& s);
  Result<void> add(const std::vector<TelemetrySample>& samples);
  // A `# key: value` line between rows (e.g. "stop: link lost"). close() ends the
  // file with `# stop: closed` when the last line is not a stop line already.
  Result<void> mark(std::string_view key, std::string_view value);
  // The recording goes on after an interruption (a reconnect). The next row is
  // preceded by `# gap: t=A..B s (D s without data): REASON`, A the last row's t,
  // B the next one's. When the device clock went on, B is its time (the gap shows
  // in t); when it restarted (a gateway reset, a new session's clock), t goes on
  // from A by the host time that passed, so t stays monotonic.
  void begin_gap(std::string_view reason);

  // Drains session.take_samples() every 20 ms on a thread until stop(); with a
  // feed, that thread also publishes every batch and the link health on it.
  void start(Session& session, LiveFeed* feed = nullptr);
  // Joins the thread after a last drain; returns the thread's first error, if any.
  Result<void> stop();

  // Flushes, closes, writes the Matlab file when asked. Idempotent.
  Result<RecorderSummary> close();
  RecorderSummary summary() const;

 private:
  struct Impl;
  explicit Recorder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gimbal
