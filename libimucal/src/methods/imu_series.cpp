#include <algorithm>
#include <charconv>
#include <cmath>
#include <imucal/imu_series.hpp>
#include <imucal/sensors.hpp>
#include <imucal/time_base.hpp>

#include "../io/file_io.hpp"

namespace imucal {

double ImuSeries::rate_hz() const {
  if (t_s.size() < 2) return 0.0;
  std::vector<double> dt(t_s.size() - 1);
  for (std::size_t i = 0; i + 1 < t_s.size(); ++i) dt[i] = t_s[i + 1] - t_s[i];
  auto mid = dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2);
  std::nth_element(dt.begin(), mid, dt.end());
  return *mid > 0 ? 1.0 / *mid : 0.0;
}

std::string TableColumns::validate() const {
  if (time < 0) return "the time column index must be >= 0";
  for (int c : accel)
    if (c < 0) return "accelerometer column indices must be >= 0";
  const bool no_gyro = std::all_of(gyro.begin(), gyro.end(), [](int c) { return c < 0; });
  const bool all_gyro = std::all_of(gyro.begin(), gyro.end(), [](int c) { return c >= 0; });
  if (!no_gyro && !all_gyro) return "give all three gyroscope columns or none";
  if (!(time_scale_s > 0) || !std::isfinite(time_scale_s)) return "time_scale_s must be > 0";
  return {};
}

namespace {

bool is_separator(char c) { return c == ' ' || c == '\t' || c == ',' || c == ';' || c == '\r'; }

// Splits one line into numbers; false (with the bad field's index) when a field is not a number.
bool parse_fields(std::string_view line, std::vector<double>& out, std::size_t& bad_field) {
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_separator(line[i])) ++i;
    if (i >= line.size()) break;
    std::size_t j = i;
    while (j < line.size() && !is_separator(line[j])) ++j;
    const char* first = line.data() + i;
    const char* last = line.data() + j;
    if (*first == '+') ++first;  // from_chars rejects a leading '+'
    double v = 0;
    const auto r = std::from_chars(first, last, v);
    if (r.ec != std::errc{} || r.ptr != last || !std::isfinite(v)) {
      bad_field = out.size();
      return false;
    }
    out.push_back(v);
    i = j;
  }
  return true;
}

struct Table {
  std::size_t width = 0;
  std::vector<double> values;  // row-major
  std::vector<std::size_t> line;
  std::size_t rows() const { return width ? values.size() / width : 0; }
};

Result<Table> parse_table(std::string_view text, std::string_view name) {
  Table t;
  std::vector<double> fields;
  std::size_t pos = 0, line_no = 0;
  bool first_content = true;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const auto start = line.find_first_not_of(" \t\r");
    if (start == std::string_view::npos || line[start] == '#' || line[start] == '%') continue;
    std::size_t bad = 0;
    if (!parse_fields(line, fields, bad)) {
      if (first_content) {  // a header line
        first_content = false;
        continue;
      }
      return fail(Errc::parse_error, "field " + std::to_string(bad + 1) + ": expected a number", std::string(name),
                  line_no);
    }
    first_content = false;
    if (fields.empty()) continue;
    if (t.width == 0) t.width = fields.size();
    if (fields.size() != t.width)
      return fail(Errc::parse_error,
                  "expected " + std::to_string(t.width) + " fields, got " + std::to_string(fields.size()),
                  std::string(name), line_no);
    t.values.insert(t.values.end(), fields.begin(), fields.end());
    t.line.push_back(line_no);
  }
  if (t.rows() == 0) return fail(Errc::invalid_data, "no data rows", std::string(name));
  return t;
}

Result<ImuSeries> series_from_table(const Table& tab, const TableColumns& c, std::string_view name) {
  if (const auto err = c.validate(); !err.empty()) return fail(Errc::invalid_data, err, std::string(name));
  const bool gyro = c.gyro[0] >= 0;
  int max_col = c.time;
  for (int v : c.accel) max_col = std::max(max_col, v);
  for (int v : c.gyro) max_col = std::max(max_col, v);
  if (static_cast<std::size_t>(max_col) >= tab.width)
    return fail(Errc::invalid_data,
                "the table has " + std::to_string(tab.width) + " columns; column " + std::to_string(max_col + 1) +
                    " was asked for",
                std::string(name));
  ImuSeries s;
  const std::size_t n = tab.rows();
  s.t_s.resize(n);
  s.accel_counts.resize(n);
  if (gyro) s.gyro_counts.resize(n);
  for (std::size_t r = 0; r < n; ++r) {
    const double* row = &tab.values[r * tab.width];
    s.t_s[r] = row[c.time] * c.time_scale_s;
    if (r > 0 && !(s.t_s[r] > s.t_s[r - 1]))
      return fail(Errc::invalid_data, "time does not increase", std::string(name), tab.line[r]);
    s.accel_counts[r] = Eigen::Vector3d(row[c.accel[0]], row[c.accel[1]], row[c.accel[2]]);
    if (gyro) s.gyro_counts[r] = Eigen::Vector3d(row[c.gyro[0]], row[c.gyro[1]], row[c.gyro[2]]);
  }
  return s;
}

}  // namespace

Result<ImuSeries> parse_imu_table(std::string_view text, std::string_view name, const TableColumns& columns) {
  auto tab = parse_table(text, name);
  if (!tab) return std::unexpected(tab.error());
  return series_from_table(*tab, columns, name);
}

Result<ImuSeries> read_imu_table(const std::filesystem::path& path, const TableColumns& columns) {
  auto text = detail::read_whole_file(path);
  if (!text) return std::unexpected(text.error());
  return parse_imu_table(*text, path.string(), columns);
}

Result<ImuSeries> read_imu_tables(const std::filesystem::path& accel_path, const std::filesystem::path& gyro_path) {
  TableColumns acc_cols;
  acc_cols.gyro = {-1, -1, -1};
  auto acc = read_imu_table(accel_path, acc_cols);
  if (!acc) return std::unexpected(acc.error());
  auto gyr = read_imu_table(gyro_path, acc_cols);
  if (!gyr) return std::unexpected(gyr.error());
  if (gyr->size() != acc->size())
    return fail(Errc::invalid_data,
                "the accelerometer and gyroscope files have different lengths (" + std::to_string(acc->size()) +
                    " and " + std::to_string(gyr->size()) + " rows)",
                gyro_path.string());
  const double tol_s = 0.25 / std::max(acc->rate_hz(), 1e-9);
  for (std::size_t i = 0; i < acc->size(); ++i)
    if (std::abs(acc->t_s[i] - gyr->t_s[i]) > tol_s)
      return fail(Errc::invalid_data, "time stamps differ from the accelerometer file's", gyro_path.string(), i + 1);
  acc->gyro_counts = std::move(gyr->accel_counts);
  return acc;
}

Result<ImuSeries> imu_series_from_log(const RunLog& log, std::string_view accel, std::string_view gyro) {
  const auto columns_of = [&](std::string_view sensor) -> Result<std::array<const RunLog::Column*, 3>> {
    const SensorInfo* info = find_sensor(sensor);
    if (!info) return fail(Errc::invalid_data, "unknown sensor '" + std::string(sensor) + "'");
    if (!log.has_sensor(sensor)) return fail(Errc::invalid_data, "the log has no sensor '" + std::string(sensor) + "'");
    return std::array<const RunLog::Column*, 3>{&log.at(info->columns[0]), &log.at(info->columns[1]),
                                                &log.at(info->columns[2])};
  };
  if (!log.has("t")) return fail(Errc::invalid_data, "the log has no column 't'");
  auto acc = columns_of(accel);
  if (!acc) return std::unexpected(acc.error());
  const std::array<const RunLog::Column*, 3> a = *acc;
  std::array<const RunLog::Column*, 3> g{};
  if (!gyro.empty()) {
    auto gg = columns_of(gyro);
    if (!gg) return std::unexpected(gg.error());
    g = *gg;
  }
  auto tb = time_base(log);
  if (!tb) return std::unexpected(tb.error());
  const auto& t = tb->instant_s;  // NaN for duplicated rows
  const RunLog::Column* index = log.find("imu_data_index");
  ImuSeries s;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (index && i > 0 && (*index)[i] == (*index)[i - 1]) continue;  // no new IMU sample
    const Eigen::Vector3d va((*a[0])[i], (*a[1])[i], (*a[2])[i]);
    Eigen::Vector3d vg = Eigen::Vector3d::Zero();
    if (g[0]) vg = Eigen::Vector3d((*g[0])[i], (*g[1])[i], (*g[2])[i]);
    if (!std::isfinite(t[i]) || !va.allFinite() || !vg.allFinite()) continue;
    s.t_s.push_back(t[i]);
    s.accel_counts.push_back(va);
    if (g[0]) s.gyro_counts.push_back(vg);
  }
  if (s.size() == 0) return fail(Errc::invalid_data, "no complete rows for '" + std::string(accel) + "'");
  return s;
}

}  // namespace imucal
