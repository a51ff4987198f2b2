#include "imu_table.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>

namespace imucal_fit {

namespace {

// The field separator, by the run-log reader's rule (docs/foreign-logs.md): the most
// frequent of ',' ';' tab outside quotes, ',' on a tie; blanks when there is none.
char separator_of(const std::string& line) {
  std::size_t comma = 0, semi = 0, tab = 0;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') quoted = !quoted;
    if (quoted) continue;
    comma += c == ',';
    semi += c == ';';
    tab += c == '\t';
  }
  if (comma + semi + tab == 0) return ' ';
  if (semi > comma && semi >= tab) return ';';
  if (tab > comma && tab > semi) return '\t';
  return ',';
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (char c : line) {
    if (c == '"')
      quoted = !quoted;
    else if (c == sep && !quoted)
      out.emplace_back();
    else if (c != '\r')
      out.back().push_back(c);
  }
  for (auto& f : out) {
    while (!f.empty() && (f.front() == ' ' || f.front() == '\t')) f.erase(f.begin());
    while (!f.empty() && (f.back() == ' ' || f.back() == '\t')) f.pop_back();
  }
  if (sep == ' ') std::erase(out, std::string());  // a run of blanks is one separator
  return out;
}

// With ';' or tab between fields, "12,5" is 12.5 (a spreadsheet's decimal comma).
bool number(std::string s, double& v, bool decimal_comma = false) {
  if (decimal_comma && std::count(s.begin(), s.end(), ',') == 1 && s.find('.') == std::string::npos)
    std::replace(s.begin(), s.end(), ',', '.');
  const char* b = s.data();
  const char* e = b + s.size();
  if (b != e && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, v);
  return ec == std::errc() && p == e;
}

}  // namespace

bool is_named_imu_table(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::string line;
  if (!std::getline(f, line) || line.rfind("# format: gimbal-log/", 0) == 0) return false;
  while (f && (line.empty() || line[0] == '#')) std::getline(f, line);
  const auto h = split(line, separator_of(line));
  const auto has = [&](std::string_view n) { return std::find(h.begin(), h.end(), n) != h.end(); };
  return has("acc_x") && has("gyr_x");
}

imucal::Result<NamedImuTable> read_named_imu_table(const std::string& path, double rate_hz,
                                                   const std::vector<int>& columns) {
  using imucal::Errc;
  using imucal::fail;
  std::ifstream f(path, std::ios::binary);
  if (!f) return fail(Errc::io_error, "cannot open", path);
  std::string line;
  std::size_t line_no = 0;
  while (std::getline(f, line)) {
    ++line_no;
    if (!line.empty() && line != "\r" && line[0] != '#') break;
  }
  const char sep = separator_of(line);
  const bool decimal_comma = sep == ';' || sep == '\t';
  const auto header = split(line, sep);
  double unused = 0;
  // A table without a header: only with --columns, and its first line is data.
  const bool headerless = !header.empty() && number(header[0], unused, decimal_comma);
  if (headerless && columns.empty())
    return fail(Errc::invalid_data,
                "no header line (expected column names acc_x, acc_y, acc_z, gyr_x, gyr_y, gyr_z, or give --columns)",
                path, line_no);
  std::string first_line = headerless ? line : std::string();
  const auto find = [&](std::string_view name) {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  std::array<int, 3> acc{}, gyr{};
  int t = find("t"), index = 0;
  if (!columns.empty()) {
    if (columns.size() != 7) return fail(Errc::invalid_data, "--columns takes 7 indices: t,ax,ay,az,gx,gy,gz", path);
    t = columns[0];
    index = columns[0];
    for (int i = 0; i < 3; ++i) acc[static_cast<std::size_t>(i)] = columns[static_cast<std::size_t>(1 + i)];
    for (int i = 0; i < 3; ++i) gyr[static_cast<std::size_t>(i)] = columns[static_cast<std::size_t>(4 + i)];
    if (headerless || t < 0 || static_cast<std::size_t>(t) >= header.size() || header[static_cast<std::size_t>(t)] != "t")
      t = -1;
    for (int c : columns)
      if (c < 0 || (!headerless && static_cast<std::size_t>(c) >= header.size()))
        return fail(Errc::invalid_data, fmt::format("--columns: no column {} (the header has {})", c, header.size()),
                    path, line_no);
  } else {
    for (int i = 0; i < 3; ++i) {
      acc[static_cast<std::size_t>(i)] = find(fmt::format("acc_{}", "xyz"[i]));
      gyr[static_cast<std::size_t>(i)] = find(fmt::format("gyr_{}", "xyz"[i]));
      if (acc[static_cast<std::size_t>(i)] < 0 || gyr[static_cast<std::size_t>(i)] < 0)
        return fail(Errc::invalid_data,
                    fmt::format("the header has no {} column (expected acc_x, acc_y, acc_z, gyr_x, gyr_y, gyr_z, or "
                                "give --columns)",
                                acc[static_cast<std::size_t>(i)] < 0 ? fmt::format("acc_{}", "xyz"[i])
                                                                     : fmt::format("gyr_{}", "xyz"[i])),
                    path, line_no);
    }
    // The sample index: t, else a column named like one, else the first column unless
    // it holds a sensor value (a reordered table): then the row number (-1).
    index = t;
    for (const char* name : {"n_samples", "index", "sample", "n", "imu_data_index"})
      if (index < 0) index = find(name);
    const auto sensor_column = [&](int c) {
      return std::find(acc.begin(), acc.end(), c) != acc.end() || std::find(gyr.begin(), gyr.end(), c) != gyr.end();
    };
    if (index < 0 && !sensor_column(0) && find("part") != 0) index = 0;
  }
  const int part = headerless ? -1 : find("part");
  if (t < 0 && !(rate_hz > 0))
    return fail(Errc::invalid_data,
                fmt::format("no t column: give the sampling rate (--rate-hz) for the sample index '{}'",
                            headerless || index < 0 ? std::string("index") : header[static_cast<std::size_t>(index)]),
                path, line_no);
  NamedImuTable out;
  out.has_t = t >= 0;
  if (sep != ',')
    out.notes.push_back(fmt::format("fields separated by {}{}", sep == ';' ? "';'" : sep == '\t' ? "tabs" : "blanks",
                                    decimal_comma ? " (a ',' inside a number is its decimal point)" : ""));
  out.index_name = headerless || index < 0 ? std::string("index") : header[static_cast<std::size_t>(index)];
  int max_col = std::max({index, part});
  for (int i = 0; i < 3; ++i)
    max_col = std::max({max_col, acc[static_cast<std::size_t>(i)], gyr[static_cast<std::size_t>(i)]});
  double first_index = 0;
  while (!first_line.empty() || std::getline(f, line)) {
    if (!first_line.empty()) {
      line = std::move(first_line);
      first_line.clear();
    } else {
      ++line_no;
    }
    if (line.empty() || line == "\r" || line[0] == '#') continue;
    auto fields = split(line, sep);
    if (static_cast<int>(fields.size()) <= max_col)
      return fail(Errc::parse_error, fmt::format("{} fields, the header has {}", fields.size(), header.size()), path,
                  line_no);
    double idx = 0;
    Eigen::Vector3d a, g;
    const auto get = [&](int col, double& v) {
      if (!number(fields[static_cast<std::size_t>(col)], v, decimal_comma) || !std::isfinite(v))
        return false;
      return true;
    };
    bool ok = true;
    if (index >= 0)
      ok = get(index, idx);
    else
      idx = static_cast<double>(out.series.size());
    for (int i = 0; i < 3 && ok; ++i)
      ok = get(acc[static_cast<std::size_t>(i)], a[i]) && get(gyr[static_cast<std::size_t>(i)], g[i]);
    if (!ok) return fail(Errc::parse_error, "a field is not a finite number", path, line_no);
    if (out.series.size() == 0) first_index = idx;
    const double ts = out.has_t ? idx : (idx - first_index) / rate_hz;
    if (!out.series.t_s.empty() && !(ts > out.series.t_s.back()))
      return fail(Errc::invalid_data, fmt::format("'{}' does not increase", out.index_name), path, line_no);
    out.series.t_s.push_back(ts);
    out.series.accel_counts.push_back(a);
    out.series.gyro_counts.push_back(g);
    if (index < 0) {
      out.index_text.push_back(std::to_string(out.series.size() - 1));
    } else {
      auto& index_field = fields[static_cast<std::size_t>(index)];
      if (decimal_comma) std::replace(index_field.begin(), index_field.end(), ',', '.');
      out.index_text.push_back(std::move(index_field));
    }
    if (part >= 0) out.labels.push_back(fields[static_cast<std::size_t>(part)]);
  }
  if (out.series.size() < 2) return fail(Errc::invalid_data, "fewer than 2 samples", path);
  return out;
}

}  // namespace imucal_fit
