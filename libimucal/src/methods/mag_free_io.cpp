// Foreign magnetometer recordings: a numeric table with or without a header (mag_free.hpp).

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <imucal/mag_free.hpp>
#include <optional>

#include "../io/file_io.hpp"

namespace imucal {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Fields of a line: split on ',' or ';' when the line has one (empty fields kept),
// else on runs of blanks and tabs.
std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> f;
  const char sep = line.find(',') != std::string_view::npos   ? ','
                   : line.find(';') != std::string_view::npos ? ';'
                                                              : '\0';
  if (sep) {
    std::size_t i = 0;
    while (true) {
      const std::size_t j = line.find(sep, i);
      f.push_back(trim(line.substr(i, j == std::string_view::npos ? std::string_view::npos : j - i)));
      if (j == std::string_view::npos) break;
      i = j + 1;
    }
  } else {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      if (i >= line.size()) break;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
      f.push_back(line.substr(i, j - i));
      i = j;
    }
  }
  return f;
}

// A number, NaN for an empty field or nan/NaN; nullopt when not numeric.
std::optional<double> number(std::string_view s) {
  if (s.empty()) return std::nan("");
  std::string low(s);
  std::transform(low.begin(), low.end(), low.begin(), [](unsigned char c) { return std::tolower(c); });
  if (low == "nan" || low == "-nan" || low == "na" || low == "null") return std::nan("");
  const char* first = s.data();
  const char* last = s.data() + s.size();
  if (*first == '+') ++first;
  double v = 0;
  const auto r = std::from_chars(first, last, v);
  if (r.ec != std::errc{} || r.ptr != last) return std::nullopt;
  return v;
}

struct Name {
  std::string key;   // lowercase alphanumerics, unit dropped
  std::string unit;  // "uT", "G", "mG", "counts" or ""
};

Name normalise(std::string_view raw) {
  std::string s(raw);
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  Name n;
  // A unit in brackets, or as the last _-separated word.
  const auto drop_unit = [&](std::string_view u, const char* canon) {
    for (const std::string& pat : {"(" + std::string(u) + ")", "[" + std::string(u) + "]", "_" + std::string(u),
                                  " " + std::string(u), "." + std::string(u)})
      if (s.size() > pat.size() && s.ends_with(pat)) {
        s.resize(s.size() - pat.size());
        n.unit = canon;
        return true;
      }
    return false;
  };
  for (auto [u, c] : {std::pair{"ut", "uT"}, std::pair{"µt", "uT"}, std::pair{"microtesla", "uT"},
                      std::pair{"mg", "mG"}, std::pair{"milligauss", "mG"}, std::pair{"gauss", "G"},
                      std::pair{"ga", "G"}, std::pair{"g", "G"}, std::pair{"counts", "counts"},
                      std::pair{"lsb", "counts"}, std::pair{"raw", "counts"}, std::pair{"m/s^2", ""},
                      std::pair{"ms2", ""}, std::pair{"s", ""}, std::pair{"ms", ""}})
    if (drop_unit(u, c)) break;
  for (char ch : s)
    if (std::isalnum(static_cast<unsigned char>(ch))) n.key += ch;
  return n;
}

int find_axis(const std::vector<Name>& names, std::initializer_list<const char*> stems, char axis, std::string* unit) {
  for (const char* stem : stems)
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i].key == std::string(stem) + axis) {
        if (unit && !names[i].unit.empty()) *unit = names[i].unit;
        return static_cast<int>(i);
      }
  return -1;
}

}  // namespace

std::string MagTableColumns::validate() const {
  if (indices.empty()) return {};
  if (indices.size() != 4 && indices.size() != 7)
    return "give the columns as T,MX,MY,MZ or T,MX,MY,MZ,AX,AY,AZ (0-based; T = -1: no time)";
  for (std::size_t i = 1; i < indices.size(); ++i)
    if (indices[i] < 0) return "magnetometer and accelerometer column indices must be >= 0";
  if (indices[0] < -1) return "the time column index must be >= -1";
  return {};
}

Result<MagTable> parse_mag_table(std::string_view text, std::string_view name, const MagTableColumns& columns) {
  if (const auto err = columns.validate(); !err.empty()) throw std::invalid_argument("parse_mag_table: " + err);
  const std::string file(name);
  MagTable out;
  int tcol = -1, icol = -1;
  int mcol[3] = {-1, -1, -1}, acol[3] = {-1, -1, -1};
  bool layout_known = false;
  if (!columns.indices.empty()) {
    tcol = columns.indices[0];
    for (int k = 0; k < 3; ++k) mcol[k] = columns.indices[1 + static_cast<std::size_t>(k)];
    if (columns.indices.size() == 7)
      for (int k = 0; k < 3; ++k) acol[k] = columns.indices[4 + static_cast<std::size_t>(k)];
    layout_known = true;
  }
  std::size_t width = 0, line_no = 0;
  bool header_seen = false;
  Eigen::Vector3d prev_mag = Eigen::Vector3d::Constant(std::nan(""));
  double prev_index = std::nan("");
  std::vector<double> v;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t eol = text.find('\n', pos);
    const std::string_view line =
        trim(text.substr(pos, eol == std::string_view::npos ? std::string_view::npos : eol - pos));
    pos = eol == std::string_view::npos ? text.size() + 1 : eol + 1;
    ++line_no;
    if (line.empty() || line.front() == '#' || line.front() == '%') continue;
    const auto fields = split(line);
    v.clear();
    bool numeric = true;
    for (auto f : fields) {
      const auto x = number(f);
      if (!x) {
        numeric = false;
        break;
      }
      v.push_back(*x);
    }
    if (!numeric) {
      if (header_seen || out.rows > 0)
        return fail(Errc::parse_error, fmt::format("line {}: a field is not a number", line_no), file);
      header_seen = true;
      if (layout_known) continue;
      std::vector<Name> names;
      for (auto f : fields) names.push_back(normalise(f));
      for (int k = 0; k < 3; ++k) {
        const char ax = "xyz"[k];
        mcol[k] = find_axis(names, {"comp", "mag", "m", "magnetometer", "magneticfield", "field", "b", "mag1", "compass"},
                            ax, &out.unit_hint);
        acol[k] = find_axis(names, {"acc1", "acc", "accel", "a", "accelerometer", "acceleration", "acc2", "linacc"},
                            ax, nullptr);
      }
      for (std::size_t i = 0; i < names.size(); ++i) {
        const auto& key = names[i].key;
        if (tcol < 0 && (key == "t" || key == "time" || key == "timestamp" || key == "stamp" || key == "ts" ||
                         key == "timesec" || key == "times"))
          tcol = static_cast<int>(i);
        if (key == "imudataindex") icol = static_cast<int>(i);
      }
      if (std::count(mcol, mcol + 3, -1) > 0)
        return fail(Errc::invalid_data,
                    "no magnetometer columns in the header (expected e.g. comp_x,comp_y,comp_z or mx,my,mz; or give "
                    "--columns)",
                    file);
      if (std::count(acol, acol + 3, -1) > 0) acol[0] = acol[1] = acol[2] = -1;
      width = fields.size();
      layout_known = true;
      continue;
    }
    if (!layout_known) {
      switch (v.size()) {
        case 3: mcol[0] = 0, mcol[1] = 1, mcol[2] = 2; break;
        case 4: tcol = 0, mcol[0] = 1, mcol[1] = 2, mcol[2] = 3; break;
        case 6: mcol[0] = 0, mcol[1] = 1, mcol[2] = 2, acol[0] = 3, acol[1] = 4, acol[2] = 5; break;
        case 7: tcol = 0, mcol[0] = 1, mcol[1] = 2, mcol[2] = 3, acol[0] = 4, acol[1] = 5, acol[2] = 6; break;
        default:
          return fail(Errc::invalid_data,
                      fmt::format("line {}: {} columns and no header: give --columns T,MX,MY,MZ[,AX,AY,AZ]", line_no,
                                  v.size()),
                      file);
      }
      layout_known = true;
      out.notes.push_back(fmt::format("no header: {} columns read as {}", v.size(),
                                      v.size() == 3   ? "mag x,y,z"
                                      : v.size() == 4 ? "t, mag x,y,z"
                                      : v.size() == 6 ? "mag x,y,z, accel x,y,z"
                                                      : "t, mag x,y,z, accel x,y,z"));
    }
    if (width == 0) width = v.size();
    int need = std::max({tcol, icol, mcol[0], mcol[1], mcol[2], acol[0], acol[1], acol[2]});
    if (static_cast<int>(v.size()) <= need)
      return fail(Errc::parse_error,
                  fmt::format("line {}: {} fields, column {} is needed", line_no, v.size(), need + 1), file);
    ++out.rows;
    const Eigen::Vector3d m(v[static_cast<std::size_t>(mcol[0])], v[static_cast<std::size_t>(mcol[1])],
                            v[static_cast<std::size_t>(mcol[2])]);
    const bool has_acc = acol[0] >= 0;
    const Eigen::Vector3d a = has_acc ? Eigen::Vector3d(v[static_cast<std::size_t>(acol[0])],
                                                        v[static_cast<std::size_t>(acol[1])],
                                                        v[static_cast<std::size_t>(acol[2])])
                                      : Eigen::Vector3d::Zero();
    if (!m.allFinite() || !a.allFinite()) {
      ++out.missing;
      continue;
    }
    if (icol >= 0) {
      const double idx = v[static_cast<std::size_t>(icol)];
      if (idx == prev_index) {
        ++out.repeated;
        continue;
      }
      prev_index = idx;
    } else if (m == prev_mag) {
      ++out.repeated;
      continue;
    }
    prev_mag = m;
    if ((m.array() == -4096.0).any()) {
      ++out.overflow;
      continue;
    }
    if (tcol >= 0) out.t_s.push_back(v[static_cast<std::size_t>(tcol)]);
    out.mag.push_back(m);
    if (has_acc) out.accel.push_back(a);
  }
  if (out.rows == 0) return fail(Errc::invalid_data, "no data rows", file);
  if (out.missing) out.notes.push_back(fmt::format("{} rows with a missing or non-finite value dropped", out.missing));
  if (out.repeated)
    out.notes.push_back(fmt::format("{} rows repeating the previous sample dropped (a logger polling faster than the "
                                    "sensor)",
                                    out.repeated));
  if (out.overflow) out.notes.push_back(fmt::format("{} rows with the overflow value -4096 dropped", out.overflow));
  if (!out.t_s.empty()) {
    std::size_t back = 0;
    for (std::size_t i = 1; i < out.t_s.size(); ++i) back += out.t_s[i] < out.t_s[i - 1] ? 1 : 0;
    if (back)
      out.notes.push_back(fmt::format("time goes back {} times (receive-time stamps?): not used by the fit", back));
  }
  out.notes.push_back(fmt::format("{} samples{}{}", out.mag.size(), out.accel.empty() ? "" : " with accelerometer",
                                  out.unit_hint.empty() ? "" : ", magnetometer unit " + out.unit_hint));
  return out;
}

Result<MagTable> read_mag_table(const std::filesystem::path& path, const MagTableColumns& columns) {
  auto text = detail::read_whole_file(path);
  if (!text) return std::unexpected(text.error());
  return parse_mag_table(*text, path.string(), columns);
}

}  // namespace imucal
