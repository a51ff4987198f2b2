#include <imucal/run_log.hpp>

#include <cmath>
#include <stdexcept>

#include <imucal/sensors.hpp>

#include "io/number_text.hpp"

namespace imucal {

namespace {
constexpr std::string_view kStandardColumns[] = {
    "t",
    "x_control_mode", "x_w_ref", "x_angle_ref", "x_w_meas", "x_angle_meas", "x_current", "x_pwm",
    "y_control_mode", "y_w_ref", "y_angle_ref", "y_w_meas", "y_angle_meas", "y_current", "y_pwm",
    "acc1_x", "acc1_y", "acc1_z",
    "acc2_x", "acc2_y", "acc2_z",
    "gyr1_x", "gyr1_y", "gyr1_z",
    "gyr2_x", "gyr2_y", "gyr2_z",
    "comp_x", "comp_y", "comp_z",
    "imu_data_index", "temp_l3g4200d", "temp_mpu6050", "imu_sent_data_set_num",
    "abs_p_temp", "diff_p_temp", "abs_p", "diff_p",
};

bool is_blank(char c) { return c == ' ' || c == '\t'; }

void check_column_name(std::string_view name) {
  if (name.empty()) throw std::invalid_argument("run log: empty column name");
  if (name.find_first_of(",\r\n") != std::string_view::npos)
    throw std::invalid_argument("run log: column name \"" + std::string(name) +
                                "\" holds ',', CR or LF");
  if (is_blank(name.front()) || is_blank(name.back()))
    throw std::invalid_argument("run log: column name \"" + std::string(name) +
                                "\" has leading or trailing blanks");
}
}  // namespace

std::span<const std::string_view> standard_columns() noexcept { return kStandardColumns; }

std::optional<int> log_column_decimals(std::string_view column) noexcept {
  struct Resolution {
    std::string_view column;
    int decimals;
  };
  // The units of the gateway protocol (libgimbal's units.hpp) and of the encoder.
  static constexpr Resolution kResolutions[] = {
      {"t", 6},                                          // µs
      {"x_angle_meas", 9}, {"y_angle_meas", 9},          // 360/4096 = 0.087890625°: 9 decimals
      {"x_angle_ref", 9},  {"y_angle_ref", 9},
      {"x_w_ref", 3},      {"y_w_ref", 3},               // mdeg/s
      {"x_w_meas", 3},     {"y_w_meas", 3},
      {"x_current", 3},    {"y_current", 3},             // mA
      {"x_pwm", 3},        {"y_pwm", 3},                 // permille
      {"temp_l3g4200d", 2}, {"temp_mpu6050", 2},         // 0.01 °C
      {"abs_p_temp", 2},   {"diff_p_temp", 2},
      {"abs_p", 2},        {"diff_p", 2},                // cPa
  };
  for (const auto& r : kResolutions)
    if (r.column == column) return r.decimals;
  return std::nullopt;
}

double round_for_log(std::string_view column, double value) noexcept {
  const auto d = log_column_decimals(column);
  double r = value;
  if (d) detail::round_to_decimals(value, *d, r);
  return r;
}

const RunLog::Column* RunLog::find(std::string_view name) const noexcept {
  for (std::size_t i = 0; i < names_.size(); ++i)
    if (names_[i] == name) return &data_[i];
  return nullptr;
}

const RunLog::Column& RunLog::at(std::string_view name) const {
  if (const Column* c = find(name)) return *c;
  throw std::out_of_range("run log has no column \"" + std::string(name) + "\"");
}

RunLog::Column& RunLog::set(std::string_view name, Column values) {
  check_column_name(name);
  std::size_t index = names_.size();
  for (std::size_t i = 0; i < names_.size(); ++i)
    if (names_[i] == name) index = i;
  const bool only_column = names_.empty() || (names_.size() == 1 && index == 0);
  if (!only_column && values.size() != rows_)
    throw std::invalid_argument("run log: column \"" + std::string(name) + "\" has " +
                                std::to_string(values.size()) + " values, the log " +
                                std::to_string(rows_) + " rows");
  rows_ = values.size();
  if (index == names_.size()) {
    names_.emplace_back(name);
    data_.push_back(std::move(values));
  } else {
    data_[index] = std::move(values);
  }
  return data_[index];
}

void RunLog::append_row(std::span<const double> values) {
  if (values.size() != names_.size())
    throw std::invalid_argument("run log: append_row got " + std::to_string(values.size()) +
                                " values for " + std::to_string(names_.size()) + " columns");
  for (std::size_t i = 0; i < values.size(); ++i) data_[i].push_back(values[i]);
  ++rows_;
}

void RunLog::reserve(std::size_t rows) {
  for (auto& c : data_) c.reserve(rows);
}

bool RunLog::has_sensor(std::string_view sensor) const noexcept {
  const SensorInfo* info = find_sensor(sensor);
  if (!info) return false;
  for (auto column : info->columns)
    if (!has(column)) return false;
  return true;
}

std::vector<std::string> RunLog::sensors() const {
  std::vector<std::string> out;
  for (const auto& s : known_sensors())
    if (has_sensor(s.name)) out.emplace_back(s.name);
  return out;
}

std::string RunLog::meta(std::string_view key) const {
  for (const auto& [k, v] : metadata)
    if (k == key) return v;
  return {};
}

void RunLog::set_meta(std::string_view key, std::string value) {
  for (auto& [k, v] : metadata)
    if (k == key) {
      v = std::move(value);
      return;
    }
  metadata.emplace_back(std::string(key), std::move(value));
}

void unwrap_deg(std::vector<double>& angle_deg) {
  double offset_deg = 0.0;
  double prev_raw = std::nan("");
  for (double& a : angle_deg) {
    if (std::isnan(a)) continue;
    if (!std::isnan(prev_raw)) {
      // Wrapped values never step a full turn, so a step of 360° or more is not a
      // wrap (already unwrapped data across a gap, or a glitch): leave it. This also
      // makes unwrapping its own output a no-op, so read→write→read is exact.
      const double step = a - prev_raw;
      if (step > 180.0 && step < 360.0)
        offset_deg -= 360.0;
      else if (step < -180.0 && step > -360.0)
        offset_deg += 360.0;
    }
    prev_raw = a;
    if (offset_deg != 0.0) a += offset_deg;
  }
}

}  // namespace imucal
