// Column maps for run logs of other loggers (run_log.hpp: ColumnMap).

#include "column_map.hpp"
#include "run_log_text.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>

namespace imucal {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool number_of(std::string_view s, double& v) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(v);
}

bool writable_name(std::string_view s) {
  return !s.empty() && s.find_first_of(",;\t\r\n\"=*/") == std::string_view::npos && s.front() != '#' &&
         s == trim(s) && !detail::parses_as_number(s);
}

// A name is a source or target; the operators may not appear in it.
std::size_t find_op(std::string_view s, std::string_view ops) {
  // The last operator that is not the sign of an exponent ("1e-3").
  for (std::size_t i = s.size(); i-- > 1;)
    if (ops.find(s[i]) != std::string_view::npos && !(std::tolower(static_cast<unsigned char>(s[i - 1])) == 'e' &&
                                                      i >= 2 && std::isdigit(static_cast<unsigned char>(s[i - 2])) &&
                                                      (s[i] == '+' || s[i] == '-')))
      return i;
  return std::string_view::npos;
}

}  // namespace

Result<std::vector<ColumnMap>> parse_column_map(std::string_view text) {
  std::vector<ColumnMap> out;
  const auto bad = [](std::string_view entry, const std::string& why) {
    return fail(Errc::invalid_data, "--map entry \"" + std::string(entry) + "\": " + why +
                                        " (expected NEW=OLD, NEW=OLD*K, NEW=OLD/K, NEW=-OLD, optionally +C or -C)");
  };
  while (!text.empty()) {
    const auto comma = text.find(',');
    const std::string_view entry = trim(text.substr(0, comma));
    text = comma == std::string_view::npos ? std::string_view{} : text.substr(comma + 1);
    if (entry.empty()) {
      if (comma == std::string_view::npos && !out.empty()) break;
      return fail(Errc::invalid_data, "--map: empty entry (expected NEW=OLD[*K|/K],…)");
    }
    const auto eq = entry.find('=');
    if (eq == std::string_view::npos) return bad(entry, "no '='");
    ColumnMap m;
    m.name = std::string(trim(entry.substr(0, eq)));
    std::string_view rhs = trim(entry.substr(eq + 1));
    if (!writable_name(m.name)) return bad(entry, "'" + m.name + "' cannot be a column name");
    // Offset: a trailing +C / -C whose C is a number.
    if (const auto op = find_op(rhs, "+-"); op != std::string_view::npos && op > 0) {
      double c = 0;
      if (number_of(rhs.substr(op + 1), c)) {
        m.offset = rhs[op] == '-' ? -c : c;
        rhs = trim(rhs.substr(0, op));
      }
    }
    if (const auto op = find_op(rhs, "*/"); op != std::string_view::npos) {
      double k = 0;
      if (!number_of(rhs.substr(op + 1), k) || k == 0)
        return bad(entry, "the factor after '" + std::string(1, rhs[op]) + "' must be a finite non-zero number");
      m.scale = rhs[op] == '/' ? 1.0 / k : k;
      rhs = trim(rhs.substr(0, op));
    }
    if (!rhs.empty() && rhs.front() == '-') {
      m.scale = -m.scale;  // -OLD*K+C: the sign is OLD's, C stays
      rhs = trim(rhs.substr(1));
    }
    m.source = std::string(rhs);
    if (!writable_name(m.source)) return bad(entry, "'" + m.source + "' cannot be a column name");
    if (m.name == "t" && !(m.scale > 0)) return bad(entry, "t must keep its direction (a positive factor)");
    if (std::any_of(out.begin(), out.end(), [&](const ColumnMap& o) { return o.name == m.name; }))
      return bad(entry, "'" + m.name + "' is made twice");
    out.push_back(std::move(m));
  }
  if (out.empty()) return fail(Errc::invalid_data, "--map: no entries (expected NEW=OLD[*K|/K],…)");
  return out;
}

namespace detail {

std::string name_list(const std::vector<std::string>& names, std::string_view what) {
  std::string have;
  for (std::size_t i = 0; i < names.size() && i < 8; ++i) {
    std::string q;
    for (char c : std::string_view(names[i]).substr(0, 40)) q.push_back(static_cast<unsigned char>(c) < 0x20 ? '?' : c);
    if (names[i].size() > 40) q += "...";
    have += (i ? ", " : "") + q;
  }
  if (names.size() > 8) have += ", ... (" + std::to_string(names.size()) + " " + std::string(what) + ")";
  return have;
}

std::string_view map_source(const std::vector<ColumnMap>& map, std::string_view name) {
  for (const auto& m : map)
    if (m.name == name) return m.source;
  return {};
}

bool provides(const std::vector<std::string>& names, const std::vector<ColumnMap>& map, std::string_view name) {
  const auto has = [&](std::string_view n) { return std::find(names.begin(), names.end(), n) != names.end(); };
  if (has(name)) return true;
  const std::string_view source = map_source(map, name);
  return !source.empty() && has(source);
}

Result<void> apply_column_map(std::vector<std::string>& names, std::vector<RunLog::Column>& data,
                              const std::vector<ColumnMap>& map, std::string_view file, std::size_t line) {
  const auto index = [&](std::string_view n) {
    return static_cast<std::size_t>(std::find(names.begin(), names.end(), n) - names.begin());
  };
  for (const auto& m : map) {
    const std::size_t s = index(m.source);
    if (s == names.size())
      return fail(Errc::parse_error,
                  "--map " + m.name + "=" + m.source + ": no column '" + m.source + "' (the file has: " +
                      name_list(names) + ")",
                  std::string(file), line);
    std::size_t d = index(m.name);
    if (d != names.size() && d != s)
      return fail(Errc::parse_error,
                  "--map " + m.name + "=" + m.source + ": the file already has a column '" + m.name +
                      "' (map it to another name, or leave it out of --map)",
                  std::string(file), line);
    RunLog::Column values = data[s];
    for (double& v : values) v = m.scale * v + m.offset;
    if (d == names.size()) {
      names.push_back(m.name);
      data.push_back(std::move(values));
    } else {
      data[d] = std::move(values);
    }
  }
  return {};
}

}  // namespace detail

}  // namespace imucal
