// Tolerant run-log reader (log-format.md). One pass over the text held in memory,
// std::from_chars per field, values stored straight into per-column vectors.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>

#include <imucal/run_log.hpp>
#include <imucal/time_base.hpp>

#include "file_io.hpp"
#include "run_log_text.hpp"

namespace imucal {

namespace {

bool is_blank(char c) { return c == ' ' || c == '\t'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && (is_blank(s.front()) || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (is_blank(s.back()) || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

bool all_space(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n';
  });
}

// `# key: value` → (key, value); plain comments → nullopt.
std::optional<std::pair<std::string, std::string>> parse_meta(std::string_view line) {
  line = trim(line.substr(1));
  // A CR inside the line cannot be written back; treat such a line as a plain comment.
  if (line.find('\r') != std::string_view::npos) return std::nullopt;
  const auto colon = line.find(':');
  if (colon == std::string_view::npos) return std::nullopt;
  const std::string_view key = trim(line.substr(0, colon));
  if (key.empty() || std::any_of(key.begin(), key.end(), is_blank)) return std::nullopt;
  return std::pair{std::string(key), std::string(trim(line.substr(colon + 1)))};
}

// The field as shown in a message: quoted, at most 40 bytes, control bytes as '?'.
std::string quote(std::string_view s) {
  std::string out = "\"";
  for (char c : s.substr(0, 40)) out.push_back(static_cast<unsigned char>(c) < 0x20 ? '?' : c);
  if (s.size() > 40) out += "...";
  out += '"';
  return out;
}

struct Line {
  std::string_view text;  // without the line end
  std::size_t number = 0;
  bool has_eol = false;
  std::size_t next = 0;  // offset of the following line
};

class Reader {
 public:
  Reader(std::string_view text, std::string_view name, const ReadLogOptions& options,
         ReadLogReport* report)
      : text_(text), name_(name), options_(options), report_(report) {}

  Result<RunLog> run();

 private:
  bool next_line(Line& line);
  std::unexpected<Error> error(std::size_t line, std::string message) const {
    return fail(Errc::parse_error, std::move(message), std::string(name_), line);
  }
  void warn(std::size_t line, const std::string& message) {
    if (report_) report_->warnings.push_back(name_ + ":" + std::to_string(line) + ": " + message);
  }
  Result<void> parse_header(const Line& line);
  Result<void> check_required(std::size_t header_line) const;
  enum class RowStatus { ok, bad_number, too_few_fields, too_many_fields };
  // Parses one data line into row_; on failure sets message_ (without position).
  RowStatus parse_row(std::string_view line);
  std::string field_error(std::size_t c, std::string_view field) const;

  std::string_view text_;
  std::string name_;
  ReadLogOptions options_;
  ReadLogReport* report_;
  std::size_t pos_ = 0;
  std::size_t line_number_ = 0;

  std::vector<std::string> names_;
  std::vector<RunLog::Column> data_;
  std::vector<double> row_;
  std::size_t fields_seen_ = 0;
  std::string message_;
};

bool Reader::next_line(Line& line) {
  if (pos_ >= text_.size()) return false;
  const char* begin = text_.data() + pos_;
  const auto* nl = static_cast<const char*>(std::memchr(begin, '\n', text_.size() - pos_));
  const std::size_t end = nl ? static_cast<std::size_t>(nl - text_.data()) : text_.size();
  std::string_view t = text_.substr(pos_, end - pos_);
  if (!t.empty() && t.back() == '\r') t.remove_suffix(1);
  line.text = t;
  line.number = ++line_number_;
  line.has_eol = nl != nullptr;
  line.next = nl ? end + 1 : end;
  pos_ = line.next;
  return true;
}

std::string number_text(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

Result<void> Reader::check_required(std::size_t header_line) const {
  for (const auto& want : options_.required_columns) {
    if (std::find(names_.begin(), names_.end(), want) != names_.end()) continue;
    std::string have;
    for (std::size_t i = 0; i < names_.size() && i < 8; ++i) {
      const std::string q = quote(names_[i]);  // binary garbage: control bytes shown as '?'
      have += (i ? ", " : "") + q.substr(1, q.size() - 2);
    }
    if (names_.size() > 8) have += ", ... (" + std::to_string(names_.size()) + " columns)";
    std::string needed;
    for (const auto& r : options_.required_columns) needed += (needed.empty() ? "" : ", ") + r;
    return error(header_line, "no column '" + want + "' in the header (needed: " + needed + "; the header has: " +
                                  have + ")");
  }
  return {};
}

Result<void> Reader::parse_header(const Line& line) {
  std::string_view rest = line.text;
  std::unordered_map<std::string_view, std::size_t> seen;
  for (std::size_t c = 1;; ++c) {
    const auto comma = rest.find(',');
    const std::string_view name = trim(rest.substr(0, comma));
    const std::string where = "column " + std::to_string(c);
    if (name.empty()) return error(line.number, where + ": empty column name in the header");
    if (name.find('\r') != std::string_view::npos)
      return error(line.number, where + ": column name holds a carriage return");
    if (c == 1 && detail::parses_as_number(name))
      return error(line.number, "expected a header line of column names, got " + quote(name) +
                                    " (a data line?)");
    if (auto [it, fresh] = seen.emplace(name, c); !fresh)
      return error(line.number, where + " (" + std::string(name) +
                                    "): duplicate column name (also column " +
                                    std::to_string(it->second) + ")");
    names_.emplace_back(name);
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  return {};
}

std::string Reader::field_error(std::size_t c, std::string_view field) const {
  const std::string where = "column " + std::to_string(c + 1) + " (" + names_[c] + "): ";
  const std::string_view t = trim(field);
  double v = 0;
  const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  if (r.ec == std::errc() && r.ptr == t.data() + t.size() && !std::isfinite(v))
    return where + "NaN/Inf not allowed, got " + quote(t) +
           " (leave the field empty for a missing value)";
  if (r.ec == std::errc::result_out_of_range)
    return where + "number out of range, got " + quote(t);
  return where + "expected a number, got " + quote(t);
}

Reader::RowStatus Reader::parse_row(std::string_view line) {
  const char* p = line.data();
  const char* const end = p + line.size();
  const std::size_t n = names_.size();
  for (std::size_t c = 0; c < n; ++c) {
    const char* q = static_cast<const char*>(std::memchr(p, ',', static_cast<std::size_t>(end - p)));
    if (!q) q = end;
    double v;
    // Fast path: a plain number filling the whole field.
    const auto r = std::from_chars(p, q, v);
    if (r.ptr != q || r.ec != std::errc() || !std::isfinite(v)) {
      std::string_view field = trim(std::string_view(p, static_cast<std::size_t>(q - p)));
      if (field.empty()) {
        v = std::numeric_limits<double>::quiet_NaN();
      } else {
        if (field.front() == '+' && field.size() > 1 && field[1] != '-' && field[1] != '+')
          field.remove_prefix(1);
        const auto r2 = std::from_chars(field.data(), field.data() + field.size(), v);
        if (r2.ptr != field.data() + field.size() || r2.ec != std::errc() || !std::isfinite(v)) {
          message_ = field_error(c, std::string_view(p, static_cast<std::size_t>(q - p)));
          return RowStatus::bad_number;
        }
      }
    }
    row_[c] = v;
    if (c + 1 < n) {
      if (q == end) {
        fields_seen_ = c + 1;
        message_ = "expected " + std::to_string(n) + " fields, got " + std::to_string(c + 1);
        return RowStatus::too_few_fields;
      }
      p = q + 1;
    } else if (q != end) {
      const auto extra = static_cast<std::size_t>(std::count(q, end, ','));
      message_ = "expected " + std::to_string(n) + " fields, got " + std::to_string(n + extra);
      return RowStatus::too_many_fields;
    }
  }
  return RowStatus::ok;
}

Result<RunLog> Reader::run() {
  RunLog log;
  if (text_.starts_with("\xEF\xBB\xBF")) pos_ = 3;  // UTF-8 BOM from spreadsheet exports
  if (all_space(text_.substr(pos_))) return error(0, "empty file (expected a header line)");

  Line line;
  bool have_header = false;
  while (next_line(line)) {
    const std::string_view t = trim(line.text);
    if (t.empty()) continue;
    if (t.front() == '#') {
      if (auto kv = parse_meta(t)) log.metadata.push_back(std::move(*kv));
      continue;
    }
    if (auto r = parse_header(line); !r) return std::unexpected(r.error());
    have_header = true;
    if (report_) report_->header_line = line.number;
    if (auto r = check_required(line.number); !r) return std::unexpected(r.error());
    break;
  }
  if (!have_header) return error(0, "no header line (only comments)");
  const auto t_it = std::find(names_.begin(), names_.end(), "t");
  const std::size_t t_col = options_.require_increasing_time && t_it != names_.end()
                                ? static_cast<std::size_t>(t_it - names_.begin())
                                : names_.size();
  double last_t = -std::numeric_limits<double>::infinity();
  std::size_t last_t_line = 0;

  const std::size_t n = names_.size();
  const std::size_t estimate =
      static_cast<std::size_t>(std::count(text_.begin() + static_cast<std::ptrdiff_t>(pos_),
                                          text_.end(), '\n')) + 1;
  data_.resize(n);
  for (auto& c : data_) c.reserve(estimate);
  row_.resize(n);
  std::size_t rows = 0;

  while (next_line(line)) {
    std::string_view t = line.text;
    if (t.empty() || is_blank(t.front()) || t.front() == '\r') {
      t = trim(t);  // a line of blanks (and a stray \r) is a blank line, as the writer's empty line
      if (t.empty()) continue;
    }
    if (t.front() == '#') {
      if (auto kv = parse_meta(t))
        log.row_comments.push_back({rows, std::move(kv->first), std::move(kv->second)});
      continue;
    }
    if (const RowStatus status = parse_row(line.text); status != RowStatus::ok) {
      // A recorder killed mid-write leaves a partial last line: skip it, say so.
      const bool last = all_space(text_.substr(line.next));
      if (last && status == RowStatus::too_few_fields) {
        warn(line.number, "truncated last line skipped (" + std::to_string(fields_seen_) + " of " +
                              std::to_string(n) + " fields)");
        break;
      }
      if (last && !line.has_eol && status == RowStatus::bad_number) {
        warn(line.number, "truncated last line skipped (no line end; " + message_ + ")");
        break;
      }
      return error(line.number, std::move(message_));
    }
    if (t_col < n && !std::isnan(row_[t_col])) {
      if (row_[t_col] < last_t - kTimeBackstepToleranceS)
        return error(line.number, "column " + std::to_string(t_col + 1) + " (t): time goes back, got " +
                                      number_text(row_[t_col]) + " s after " + number_text(last_t) +
                                      " s on line " + std::to_string(last_t_line) +
                                      " (t must not decrease; repeated stamps are fine)");
      last_t = std::max(last_t, row_[t_col]);
      last_t_line = line.number;
    }
    for (std::size_t c = 0; c < n; ++c) data_[c].push_back(row_[c]);
    ++rows;
    if (!line.has_eol)
      warn(line.number, "no line end at the end of the file; last row kept (it may be truncated)");
  }

  if (options_.unwrap_angles)
    for (std::size_t c = 0; c < n; ++c)
      if (names_[c] == "x_angle_meas" || names_[c] == "y_angle_meas") unwrap_deg(data_[c]);
  if (report_) report_->lines_read = line_number_;
  detail::RunLogAccess::assign(log, std::move(names_), std::move(data_), rows);
  return log;
}

}  // namespace

Result<RunLog> parse_run_log(std::string_view text, std::string_view name,
                             const ReadLogOptions& options, ReadLogReport* report) {
  if (report) *report = {};
  return Reader(text, name, options, report).run();
}

Result<RunLog> read_run_log(const std::filesystem::path& path, const ReadLogOptions& options,
                            ReadLogReport* report) {
  auto text = detail::read_whole_file(path);
  if (!text) return std::unexpected(text.error());
  return parse_run_log(*text, path.string(), options, report);
}

}  // namespace imucal
