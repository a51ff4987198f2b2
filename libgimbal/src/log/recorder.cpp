#include <algorithm>
#include <atomic>
#include <cmath>
#include <ctime>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>
#include <gimbal/recorder.hpp>
#include <gimbal/version.hpp>
#include <imucal/output_file.hpp>
#include <imucal/run_log.hpp>
#include <imucal/sensors.hpp>

namespace gimbal {

std::optional<std::string> RecorderOptions::validate() const {
  if (csv_path.empty()) return "csv_path is required";
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) return "rate_hz must be > 0";
  if (!(flush_interval_s > 0)) return "flush_interval_s must be > 0";
  if (!std::isfinite(zero.x_rad) || !std::isfinite(zero.y_rad)) return "zero offsets must be finite";
  if (imu_index_step < 1) return "imu_index_step must be >= 1";
  if (calibrated && !((calibrated->gyro_sensor == kImuSensorGyr1 || calibrated->gyro_sensor == kImuSensorGyr2) &&
                      (calibrated->accel_sensor == kImuSensorAcc1 || calibrated->accel_sensor == kImuSensorAcc2)))
    return "calibrated: the gyro must be gyr1 or gyr2, the accelerometer acc1 or acc2";
  for (const auto* s : {&device, &profile, &imu, &note, &created})
    if (s->find_first_of("\r\n") != std::string::npos) return "metadata values must not hold line breaks";
  return std::nullopt;
}

void RecorderOptions::set_telemetry(TelemetryMode mode) {
  // Reduced telemetry: one row per second servo sample (docs/protocol.md), the IMU
  // still sampled every tick.
  const bool reduced = mode == TelemetryMode::reduced;
  rate_hz = reduced ? 125.0 : 250.0;
  imu_index_step = reduced ? 2 : 1;
}

std::string RecorderSummary::brief() const {
  return fmt::format("recorded {} rows ({:.1f} s) to {}{}", rows, duration_s, csv_path.string(),
                     matlab_path ? " and " + matlab_path->string() : "");
}

std::vector<std::string> recorder_columns() {
  std::vector<std::string> out;
  for (auto c : imucal::standard_columns()) out.emplace_back(c);
  return out;
}

std::vector<std::string> calibrated_columns(const ImuOutputConfig& c) {
  const auto known = imucal::known_sensors();
  std::vector<std::string> out;
  for (std::uint8_t index : {c.gyro_sensor, c.accel_sensor})
    for (char axis : {'x', 'y', 'z'})
      out.push_back(fmt::format("{}_cal_{}", index < known.size() ? known[index].name : "unknown", axis));
  return out;
}

void append_calibrated(const TelemetrySample& s, const ImuOutputConfig& c, std::vector<double>& row) {
  const ImuSampleSi& m = s.imu;
  const bool gyro = m.valid && m.cal_gyro_sensor == c.gyro_sensor;
  const bool accel = m.valid && m.cal_accel_sensor == c.accel_sensor;
  for (float v : m.gyro_cal_rad_s) row.push_back(gyro ? static_cast<double>(v) : NAN);
  for (float v : m.accel_cal_m_s2) row.push_back(accel ? static_cast<double>(v) : NAN);
}

namespace {
double wrap_deg(double angle_rad) {
  if (!std::isfinite(angle_rad)) return NAN;
  double d = std::fmod(angle_rad * kRadToDeg, 360.0);
  if (d < 0) d += 360.0;
  // At the writer's resolution before the last check: a reading a rounding error below
  // its zero (359.99999999999994) is written 0, not 360, outside [0, 360).
  d = imucal::round_for_log("x_angle_meas", d);
  if (d >= 360.0) d -= 360.0;
  return d;
}
}  // namespace

std::vector<double> to_row(const TelemetrySample& s, double t0_device_s, const ZeroOffsets& zero) {
  std::vector<double> r;
  r.reserve(38);
  r.push_back(s.t_device_s - t0_device_s);
  auto servo = [&](const ServoSampleSi& v, double zero_rad) {
    if (!v.valid) {
      r.insert(r.end(), 7, NAN);
      return;
    }
    r.push_back(static_cast<double>(static_cast<int>(v.mode)));
    r.push_back(v.rate_ref_rad_s * kRadToDeg);
    r.push_back(wrap_deg(v.angle_ref_rad - zero_rad));
    r.push_back(v.rate_meas_rad_s * kRadToDeg);
    r.push_back(wrap_deg(v.angle_meas_rad - zero_rad));
    r.push_back(v.current_a);
    r.push_back(v.pwm_duty);
  };
  servo(s.x, zero.x_rad);
  servo(s.y, zero.y_rad);
  const ImuSampleSi& m = s.imu;
  for (const Vec3Lsb* v : {&m.acc1_lsb, &m.acc2_lsb, &m.gyr1_lsb, &m.gyr2_lsb, &m.comp_lsb})
    for (int i = 0; i < 3; ++i) r.push_back(m.valid ? static_cast<double>((*v)[static_cast<std::size_t>(i)]) : NAN);
  r.push_back(m.valid ? static_cast<double>(m.data_index) : NAN);
  r.push_back(m.temp_l3g4200d_c);
  r.push_back(m.temp_mpu6050_c);
  r.push_back(m.sent_data_set_num);
  r.push_back(m.abs_p_temp_c);
  r.push_back(m.diff_p_temp_c);
  r.push_back(m.abs_p_pa);
  r.push_back(m.diff_p_pa);
  return r;
}

std::string iso8601_utc(std::chrono::system_clock::time_point t) {
  const std::time_t tt = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::filesystem::path dated_log_path(const std::filesystem::path& dir, std::string_view extension,
                                     std::chrono::system_clock::time_point t) {
  const std::time_t tt = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  localtime_r(&tt, &tm);
  char buf[40];
  std::strftime(buf, sizeof buf, "gimbal_%Y%m%d_%H%M%S", &tm);
  return dir / (std::string(buf) + std::string(extension));
}

std::string recorder_writer() { return fmt::format("{} {}", imucal::kRecorderWriterPrefix, version()); }

const std::vector<std::string_view>& matlab_shadowed_names() {
  // Keywords of both languages, the functions a lab script around the export is
  // likely to call, and the arrays and helpers the script itself creates.
  static const std::vector<std::string_view> kNames = {
      // keywords
      "break", "case", "catch", "classdef", "continue", "do", "else", "elseif", "end", "end_try_catch",
      "end_unwind_protect", "endfor", "endfunction", "endif", "endparfor", "endswitch", "endwhile", "enumeration",
      "events", "for", "function", "global", "if", "methods", "otherwise", "parfor", "persistent", "properties",
      "return", "spmd", "switch", "try", "until", "unwind_protect", "unwind_protect_cleanup", "while",
      // functions and constants
      "abs", "ans", "axis", "cd", "ceil", "cell", "char", "clc", "clear", "clock", "close", "cos", "cumsum", "data",
      "date", "demo", "diff", "dir", "disp", "double", "e", "edit", "eps", "error", "exist", "exit", "exp", "eye",
      "false", "figure", "find", "fix", "floor", "format", "fprintf", "grid", "help", "hold", "i", "image", "Inf",
      "inf", "input", "j", "legend", "length", "line", "load", "log", "ls", "max", "mean", "median", "min", "mod",
      "mode", "NaN", "nan", "numel", "ones", "open", "path", "pause", "pi", "plot", "print", "printf", "prod",
      "pwd", "quit", "rand", "randn", "rem", "round", "run", "save", "sin", "single", "size", "sort", "sprintf",
      "sqrt", "sscanf", "std", "struct", "subplot", "sum", "tan", "test", "text", "tic", "title", "toc", "true",
      "type", "var", "version", "what", "which", "who", "whos", "xlabel", "ylabel", "zeros",
      // what the export script defines
      "t", "x_control_mode", "x_w_ref", "x_angle_ref", "x_w_meas", "x_angle_meas", "x_current", "x_pwm",
      "y_control_mode", "y_w_ref", "y_angle_ref", "y_w_meas", "y_angle_meas", "y_current", "y_pwm", "IMU_Acc1",
      "IMU_Acc2", "IMU_Comp", "IMU_Gyr1", "IMU_Gyr2", "IMU_data_index", "IMU_L3G4200D_temp", "IMU_MPU6050_temp",
      "IMU_SentDataSetNum", "IMU_abs_p_temp", "IMU_diff_p_temp", "IMU_abs_p", "IMU_diff_p", "gimbal_log_data_",
      "gimbal_log_rows_", "gimbal_log_text_"};
  return kNames;
}

namespace {
bool is_matlab_identifier(std::string_view s) {
  auto alpha = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'); };
  auto digit = [](char c) { return c >= '0' && c <= '9'; };
  if (s.empty() || s.size() > 63 || !alpha(s.front())) return false;
  return std::all_of(s.begin(), s.end(), [&](char c) { return alpha(c) || digit(c) || c == '_'; });
}

// A valid, unshadowed stem close to `stem`.
std::string matlab_suggestion(std::string_view stem) {
  std::string out;
  for (char c : stem) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    out.push_back(ok ? c : '_');
  }
  if (out.empty() || !((out[0] >= 'a' && out[0] <= 'z') || (out[0] >= 'A' && out[0] <= 'Z'))) out = "gimbal_" + out;
  const auto& names = matlab_shadowed_names();
  if (std::find(names.begin(), names.end(), std::string_view(out)) != names.end()) out += "_log";
  if (out.size() > 63) out.resize(63);
  return out;
}

}  // namespace

std::optional<std::string> matlab_name_problem(const std::filesystem::path& path) {
  const std::string stem = path.stem().string();
  const std::string dir = path.has_parent_path() ? (path.parent_path() / "").string() : std::string();
  if (path.extension() != ".m")
    return fmt::format("a Matlab/Octave script must end in .m, e.g. {}{}.m", dir, matlab_suggestion(stem));
  const std::string better = fmt::format("{}{}.m", dir, matlab_suggestion(stem));
  if (!is_matlab_identifier(stem))
    return fmt::format("\"{}\" is not a Matlab identifier (a letter, then letters, digits or '_', at most 63), so "
                       "run('{}') cannot work; use e.g. {}",
                       stem, path.filename().string(), better);
  const auto& names = matlab_shadowed_names();
  if (std::find(names.begin(), names.end(), std::string_view(stem)) != names.end())
    return fmt::format("\"{}\" shadows the Matlab/Octave {} of that name in its folder; use e.g. {}", stem,
                       stem == "t" || stem.starts_with("x_") || stem.starts_with("y_") || stem.starts_with("IMU_") ||
                               stem.starts_with("gimbal_log_")
                           ? "array the script creates"
                           : "keyword or function",
                       better);
  return std::nullopt;
}

Result<void> check_recording_paths(const RecorderOptions& o) {
  auto check_file = [&](const std::filesystem::path& p, bool may_create_folder) -> Result<void> {
    std::error_code ec;
    if (!o.overwrite && std::filesystem::exists(std::filesystem::symlink_status(p, ec)))
      return imucal::fail(Errc::invalid_data, "exists; a recording never replaces a file unless asked to (--force)",
                          p.string());
    const std::filesystem::path dir = p.parent_path();
    const bool folder_missing = !dir.empty() && !std::filesystem::is_directory(dir, ec);
    // The default logs/ folder is created (one level), so its parent is what must take it.
    if (may_create_folder && folder_missing && imucal::check_output_folder(dir)) return {};
    if (auto r = imucal::check_output_file(p); !r)
      return imucal::fail(Errc::invalid_data,
                          r.error().message + (folder_missing ? " (only the default logs/ folder is created)" : ""),
                          p.string());
    return {};
  };
  if (auto r = check_file(o.csv_path, o.create_directory); !r) return r;
  if (o.matlab_path) {
    if (auto problem = matlab_name_problem(*o.matlab_path))
      return imucal::fail(Errc::invalid_data, *problem, o.matlab_path->string());
    if (auto r = check_file(*o.matlab_path, false); !r) return r;
  }
  return {};
}

struct Recorder::Impl {
  RecorderOptions o;
  imucal::RunLogWriter writer;
  std::mutex m;
  std::optional<double> t0;
  double last_flush_t = 0;
  RecorderSummary sum;
  bool closed = false;
  std::thread th;
  std::atomic<bool> stop{false};
  std::optional<imucal::Error> thread_error;
  Clock* host = nullptr;
  std::int64_t last_flush_wall_ns = 0;
  std::int64_t last_row_wall_ns = 0;
  bool unflushed = false;
  bool last_is_stop = false;  // the last line written is `# stop:`
  std::optional<std::string> gap_reason;

  Result<void> flush() {
    last_flush_wall_ns = host->now_ns();
    unflushed = false;
    return writer.flush();
  }

  Result<void> add(const TelemetrySample& s) {
    if (!std::isfinite(s.t_device_s)) return {};
    if (!t0) t0 = s.t_device_s;
    const std::int64_t now_wall_ns = host->now_ns();
    if (gap_reason) {
      const double last_t = sum.rows > 0 ? sum.duration_s : 0.0;
      const double host_gap_s = static_cast<double>(now_wall_ns - last_row_wall_ns) * 1e-9;
      if (!(s.t_device_s - *t0 > last_t)) t0 = s.t_device_s - (last_t + host_gap_s);
      const double next_t = s.t_device_s - *t0;
      if (auto r = writer.write_comment("gap", fmt::format("t={:.6f}..{:.6f} s ({:.3f} s without data): {}", last_t,
                                                            next_t, next_t - last_t, *gap_reason));
          !r)
        return r;
      ++sum.gaps;
      gap_reason.reset();
    }
    last_row_wall_ns = now_wall_ns;
    auto row = to_row(s, *t0, o.zero);
    if (o.calibrated) append_calibrated(s, *o.calibrated, row);
    if (auto r = writer.write_row(row); !r) return r;
    last_is_stop = false;
    ++sum.rows;
    unflushed = true;
    sum.duration_s = row[0];
    if (s.imu.valid && s.imu.fresh) ++sum.imu_fresh_rows;
    if (!s.y.valid) ++sum.rows_without_y;
    if (sum.rows == 1 || row[0] - last_flush_t >= o.flush_interval_s) {
      last_flush_t = row[0];
      return flush();
    }
    return {};
  }

  // With `m` held: the wall-time rule, for a device clock slower than the wall.
  Result<void> flush_if_due() {
    if (!unflushed || closed) return {};
    if (static_cast<double>(host->now_ns() - last_flush_wall_ns) * 1e-9 < o.flush_interval_s) return {};
    return flush();
  }
};

Recorder::Recorder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Recorder::~Recorder() {
  (void)stop();
  (void)close();
}

Result<std::unique_ptr<Recorder>> Recorder::open(const RecorderOptions& options) {
  if (auto e = options.validate()) throw std::invalid_argument("RecorderOptions: " + *e);
  auto impl = std::make_unique<Impl>();
  impl->o = options;
  impl->host = options.clock ? options.clock : &steady_clock();
  impl->last_flush_wall_ns = impl->last_row_wall_ns = impl->host->now_ns();
  if (auto r = check_recording_paths(options); !r) return std::unexpected(r.error());
  std::vector<std::pair<std::string, std::string>> meta;
  meta.emplace_back("writer", recorder_writer());
  meta.emplace_back("rate_hz", fmt::format("{:g}", options.rate_hz));
  if (options.imu_index_step != 1) meta.emplace_back("imu_index_step", fmt::format("{}", options.imu_index_step));
  meta.emplace_back("created", options.created.empty() ? iso8601_utc(std::chrono::system_clock::now()) : options.created);
  if (!options.device.empty()) meta.emplace_back("device", options.device);
  if (!options.profile.empty()) meta.emplace_back("profile", options.profile);
  if (!options.imu.empty()) meta.emplace_back("imu", options.imu);
  std::string note = options.note;
  if (!options.zero.is_zero()) {
    if (!note.empty()) note += "; ";
    note += fmt::format("angles relative to the zero at encoder x {:.4f} deg, y {:.4f} deg",
                        options.zero.x_rad * kRadToDeg, options.zero.y_rad * kRadToDeg);
  }
  if (!note.empty()) meta.emplace_back("note", note);
  if (options.create_directory && options.csv_path.has_parent_path()) {
    std::error_code ec;
    std::filesystem::create_directory(options.csv_path.parent_path(), ec);
  }
  if (!options.overwrite) {
    // Claims the name: two recorders started at once cannot both take it.
    const int fd = ::open(options.csv_path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0)
      return imucal::fail(Errc::io_error,
                          errno == EEXIST ? std::string("exists; a recording never replaces a file unless asked to (--force)")
                                          : fmt::format("cannot create: {}", std::strerror(errno)),
                          options.csv_path.string());
    ::close(fd);
  }
  auto columns = recorder_columns();
  if (options.calibrated)
    for (auto& c : calibrated_columns(*options.calibrated)) columns.push_back(std::move(c));
  if (auto r = impl->writer.open(options.csv_path, meta, columns); !r) return std::unexpected(r.error());
  impl->sum.csv_path = options.csv_path;
  return std::unique_ptr<Recorder>(new Recorder(std::move(impl)));
}

Result<void> Recorder::add(const TelemetrySample& s) {
  std::lock_guard lock(impl_->m);
  if (impl_->closed) throw std::logic_error("Recorder::add after close()");
  return impl_->add(s);
}

Result<void> Recorder::add(const std::vector<TelemetrySample>& samples) {
  std::lock_guard lock(impl_->m);
  if (impl_->closed) throw std::logic_error("Recorder::add after close()");
  for (const auto& s : samples)
    if (auto r = impl_->add(s); !r) return r;
  return {};
}

void Recorder::begin_gap(std::string_view reason) {
  std::lock_guard lock(impl_->m);
  std::string r(reason);
  std::replace_if(r.begin(), r.end(), [](char c) { return c == '\r' || c == '\n'; }, ' ');
  impl_->gap_reason = std::move(r);
}

Result<void> Recorder::mark(std::string_view key, std::string_view value) {
  std::lock_guard lock(impl_->m);
  if (impl_->closed) throw std::logic_error("Recorder::mark after close()");
  auto r = impl_->writer.write_comment(key, value);
  if (r) impl_->last_is_stop = key == "stop";
  return r;
}

void Recorder::start(Session& session, LiveFeed* feed) {
  if (impl_->th.joinable()) throw std::logic_error("Recorder::start: already started");
  impl_->stop = false;
  impl_->th = std::thread([this, &session, feed] {
    std::vector<TelemetrySample> batch;
    bool last = false;
    while (!last) {
      last = impl_->stop.load();
      batch.clear();
      session.take_samples(batch);
      // The feed first: it never blocks, the file's fdatasync may.
      if (feed) {
        feed->publish(batch);
        feed->publish_health_if_due(session);
      }
      if (!batch.empty()) {
        auto r = add(batch);
        if (!r) {
          std::lock_guard lock(impl_->m);
          if (!impl_->thread_error) impl_->thread_error = r.error();
        }
      }
      {
        std::lock_guard lock(impl_->m);
        if (auto r = impl_->flush_if_due(); !r && !impl_->thread_error) impl_->thread_error = r.error();
      }
      if (!last) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
}

Result<void> Recorder::stop() {
  if (!impl_->th.joinable()) return {};
  impl_->stop = true;
  impl_->th.join();
  std::lock_guard lock(impl_->m);
  if (impl_->thread_error) return std::unexpected(*impl_->thread_error);
  return {};
}

Result<RecorderSummary> Recorder::close() {
  std::lock_guard lock(impl_->m);
  if (impl_->closed) return impl_->sum;
  impl_->closed = true;
  // The final stop line tells a reader the recording was not cut short.
  if (!impl_->last_is_stop)
    if (auto r = impl_->writer.write_comment("stop", "closed"); !r) return std::unexpected(r.error());
  if (auto r = impl_->writer.close(); !r) return std::unexpected(r.error());
  if (impl_->o.matlab_path) {
    imucal::ReadLogOptions ro;
    ro.unwrap_angles = false;
    auto log = imucal::read_run_log(impl_->o.csv_path, ro);
    if (!log) return std::unexpected(log.error());
    if (auto r = imucal::write_matlab(*impl_->o.matlab_path, *log); !r) return std::unexpected(r.error());
    impl_->sum.matlab_path = impl_->o.matlab_path;
  }
  return impl_->sum;
}

RecorderSummary Recorder::summary() const {
  std::lock_guard lock(impl_->m);
  return impl_->sum;
}

}  // namespace gimbal
