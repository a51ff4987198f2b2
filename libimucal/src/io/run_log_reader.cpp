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

#include "column_map.hpp"
#include "file_io.hpp"
#include "matlab_log_reader.hpp"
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

// Only our recorder promises a final `# stop:` line after the last row.
RecordingEnd recording_end(const RunLog& log) {
  if (!log.meta("writer").starts_with(kRecorderWriterPrefix)) return RecordingEnd::unknown;
  const bool stopped = !log.row_comments.empty() && log.row_comments.back().key == "stop" &&
                       log.row_comments.back().row == log.rows();
  return stopped ? RecordingEnd::complete : RecordingEnd::interrupted;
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
  RowStatus parse_quoted_row(std::string_view line);
  bool store(std::size_t c, std::string_view field);
  std::string field_error(std::size_t c, std::string_view field) const;
  Result<void> finish_columns(std::size_t header_line);

  // Standard columns (and map sources, required columns) must hold numbers; other
  // columns that hold text are dropped, as are columns without a name.
  enum class Kind : unsigned char { strict, lenient, ignored };
  struct Dropped {
    std::size_t column = 0;  // 0-based
    std::string why;
  };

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

  char delim_ = ',';
  bool decimal_comma_ = false;  // ';' or tab separated: "12,5" is 12.5
  std::vector<Kind> kind_;
  std::size_t unnamed_tail_ = 0;  // columns from here on have no name (a spreadsheet's trailing ones)
  bool unnamed_from(std::size_t c) const { return c >= unnamed_tail_; }
  std::vector<Dropped> dropped_;
  std::vector<Dropped> pending_;  // text found in this row's lenient columns
  std::size_t row_line_ = 0;
  std::size_t header_line_ = 0;
  std::string scratch_;
  std::vector<std::string_view> fields_;
};

// Splits at `delim` outside double quotes; a quoted field gives its inner text
// (a doubled quote stays doubled: only names are unescaped, numbers hold none).
void split_quoted(std::string_view line, char delim, std::vector<std::string_view>& out,
                  std::vector<bool>* quoted = nullptr) {
  out.clear();
  if (quoted) quoted->clear();
  std::size_t p = 0;
  for (;;) {
    std::size_t b = p;
    while (b < line.size() && (line[b] == ' ' || line[b] == '\t') && line[b] != delim) ++b;
    if (b < line.size() && line[b] == '"') {
      std::size_t q = b + 1;
      while (q < line.size() && !(line[q] == '"' && (q + 1 >= line.size() || line[q + 1] != '"'))) q += line[q] == '"' ? 2 : 1;
      const std::size_t close = std::min(q, line.size());
      std::size_t e = close + (close < line.size() ? 1 : 0);
      while (e < line.size() && line[e] != delim && (line[e] == ' ' || line[e] == '\t' || line[e] == '\r')) ++e;
      if (e >= line.size() || line[e] == delim) {
        out.push_back(line.substr(b + 1, close - b - 1));
        if (quoted) quoted->push_back(true);
        if (e >= line.size()) return;
        p = e + 1;
        continue;
      }
      // Text after the closing quote: the field as written (it will not be a number).
    }
    const auto d = line.find(delim, p);
    out.push_back(line.substr(p, d == std::string_view::npos ? std::string_view::npos : d - p));
    if (quoted) quoted->push_back(false);
    if (d == std::string_view::npos) return;
    p = d + 1;
  }
}

std::string unquote_name(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    out.push_back(s[i]);
    if (s[i] == '"' && i + 1 < s.size() && s[i + 1] == '"') ++i;
  }
  return out;
}

bool is_standard(std::string_view name) {
  const auto cols = standard_columns();
  return std::find(cols.begin(), cols.end(), name) != cols.end();
}

// The separator of a header line: the most frequent of ',' ';' tab outside quotes
// (',' on a tie or when there is none: a one-column log).
char sniff_delimiter(std::string_view header) {
  std::size_t comma = 0, semi = 0, tab = 0;
  bool quoted = false;
  for (char c : header) {
    if (c == '"') quoted = !quoted;
    if (quoted) continue;
    comma += c == ',';
    semi += c == ';';
    tab += c == '\t';
  }
  if (semi > comma && semi >= tab) return ';';
  if (tab > comma && tab > semi) return '\t';
  return ',';
}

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
  std::vector<std::string> named;
  for (std::size_t c = 0; c < names_.size(); ++c)
    if (kind_[c] != Kind::ignored) named.push_back(names_[c]);
  for (const auto& want : options_.required_columns) {
    if (detail::provides(named, options_.column_map, want)) continue;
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
  delim_ = sniff_delimiter(line.text);
  decimal_comma_ = delim_ != ',';
  if (report_) report_->delimiter = delim_;
  if (delim_ != ',' && report_)
    report_->notes.push_back(name_ + ":" + std::to_string(line.number) + ": fields separated by " +
                             (delim_ == ';' ? "';'" : "tabs") + " (a ',' inside a number is its decimal point)");
  std::vector<bool> quoted;
  split_quoted(line.text, delim_, fields_, &quoted);
  std::unordered_map<std::string, std::size_t> seen;
  const auto strict = [&](std::string_view n) {
    if (is_standard(n)) return true;
    for (const auto& m : options_.column_map)
      if (m.source == n) return true;
    return std::find(options_.required_columns.begin(), options_.required_columns.end(), n) !=
           options_.required_columns.end();
  };
  for (std::size_t c = 1; c <= fields_.size(); ++c) {
    const std::string name(quoted[c - 1] ? trim(unquote_name(fields_[c - 1])) : trim(fields_[c - 1]));
    const std::string where = "column " + std::to_string(c);
    if (name.find('\r') != std::string_view::npos)
      return error(line.number, where + ": column name holds a carriage return");
    if (c == 1 && detail::parses_as_number(name))
      return error(line.number, "expected a header line of column names, got " + quote(name) +
                                    " (a data line?)");
    Kind kind = strict(name) ? Kind::strict : Kind::lenient;
    // Spreadsheets leave columns without a name (often trailing). A name that
    // holds a separator (quoted) or starts with '#', '"' or '%' would not read
    // back from the exact writer's comma-separated header ('%' first marks a
    // MATLAB-style log): not a run-log column.
    if (name.empty()) {
      kind = Kind::ignored;
      dropped_.push_back({c - 1, where + " (no name)"});
    } else if (name.find_first_of(",;\t\n") != std::string::npos || name.front() == '#' || name.front() == '"' ||
               name.front() == '%') {
      kind = Kind::ignored;
      dropped_.push_back({c - 1, where + " (" + quote(name) + ": not a column name)"});
    } else if (auto [it, fresh] = seen.emplace(name, c); !fresh) {
      return error(line.number, where + " (" + name + "): duplicate column name (also column " +
                                    std::to_string(it->second) + ")");
    }
    names_.push_back(name);
    kind_.push_back(kind);
  }
  unnamed_tail_ = names_.size();
  while (unnamed_tail_ > 0 && names_[unnamed_tail_ - 1].empty()) --unnamed_tail_;
  if (std::all_of(kind_.begin(), kind_.end(), [](Kind k) { return k == Kind::ignored; }))
    return error(line.number, "no column names in the header (expected e.g. t,x_angle_meas,...)");
  return {};
}

// A field of column c into row_[c]. False (message_ set) for a bad number in a
// column that must hold numbers; in another column the first text drops the column.
bool Reader::store(std::size_t c, std::string_view raw) {
  if (kind_[c] == Kind::ignored) {
    row_[c] = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  double v;
  const auto r = std::from_chars(raw.data(), raw.data() + raw.size(), v);
  if (r.ptr == raw.data() + raw.size() && r.ec == std::errc() && std::isfinite(v) && !raw.empty()) {
    row_[c] = v;
    return true;
  }
  std::string_view field = trim(raw);
  if (field.empty()) {
    row_[c] = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (field.front() == '+' && field.size() > 1 && field[1] != '-' && field[1] != '+') field.remove_prefix(1);
  auto r2 = std::from_chars(field.data(), field.data() + field.size(), v);
  bool ok = r2.ptr == field.data() + field.size() && r2.ec == std::errc() && std::isfinite(v);
  if (!ok && decimal_comma_ && std::count(field.begin(), field.end(), ',') == 1 &&
      field.find('.') == std::string_view::npos) {
    scratch_.assign(field);
    std::replace(scratch_.begin(), scratch_.end(), ',', '.');
    r2 = std::from_chars(scratch_.data(), scratch_.data() + scratch_.size(), v);
    ok = r2.ptr == scratch_.data() + scratch_.size() && r2.ec == std::errc() && std::isfinite(v);
  }
  if (ok) {
    row_[c] = v;
    return true;
  }
  if (kind_[c] == Kind::lenient) {  // dropped once the row is known not to be a cut last line
    pending_.push_back({c, "column " + std::to_string(c + 1) + " (" + names_[c] + ": " + quote(field) +
                               " on line " + std::to_string(row_line_) + ")"});
    row_[c] = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  message_ = field_error(c, raw);
  return false;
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

bool only_empty_fields(std::string_view rest, char delim) {
  return std::all_of(rest.begin(), rest.end(),
                     [delim](char c) { return c == delim || c == ' ' || c == '\t' || c == '\r'; });
}

Reader::RowStatus Reader::parse_row(std::string_view line) {
  if (std::memchr(line.data(), '"', line.size())) return parse_quoted_row(line);
  const char* p = line.data();
  const char* const end = p + line.size();
  const std::size_t n = names_.size();
  for (std::size_t c = 0; c < n; ++c) {
    const char* q = static_cast<const char*>(std::memchr(p, delim_, static_cast<std::size_t>(end - p)));
    if (!q) q = end;
    if (!store(c, std::string_view(p, static_cast<std::size_t>(q - p)))) return RowStatus::bad_number;
    if (c + 1 < n) {
      if (q == end && unnamed_from(c + 1)) {  // the row stops where only unnamed columns remain
        for (std::size_t k = c + 1; k < n; ++k) row_[k] = std::numeric_limits<double>::quiet_NaN();
        return RowStatus::ok;
      }
      if (q == end) {
        fields_seen_ = c + 1;
        message_ = "expected " + std::to_string(n) + " fields, got " + std::to_string(c + 1);
        return RowStatus::too_few_fields;
      }
      p = q + 1;
    } else if (q != end && !only_empty_fields(std::string_view(q, static_cast<std::size_t>(end - q)), delim_)) {
      // Empty fields after the last column (a spreadsheet's trailing separators) are no data.
      const auto extra = static_cast<std::size_t>(std::count(q, end, delim_));
      message_ = "expected " + std::to_string(n) + " fields, got " + std::to_string(n + extra);
      return RowStatus::too_many_fields;
    }
  }
  return RowStatus::ok;
}

Reader::RowStatus Reader::parse_quoted_row(std::string_view line) {
  split_quoted(line, delim_, fields_);
  const std::size_t n = names_.size();
  const std::size_t k = std::min(n, fields_.size());
  for (std::size_t c = 0; c < k; ++c)
    if (!store(c, fields_[c])) return RowStatus::bad_number;
  if (fields_.size() < n && unnamed_from(fields_.size())) {
    for (std::size_t c = fields_.size(); c < n; ++c) row_[c] = std::numeric_limits<double>::quiet_NaN();
    return RowStatus::ok;
  }
  if (fields_.size() < n) {
    fields_seen_ = fields_.size();
    message_ = "expected " + std::to_string(n) + " fields, got " + std::to_string(fields_.size());
    return RowStatus::too_few_fields;
  }
  for (std::size_t c = n; c < fields_.size(); ++c)
    if (!trim(fields_[c]).empty()) {
      message_ = "expected " + std::to_string(n) + " fields, got " + std::to_string(fields_.size());
      return RowStatus::too_many_fields;
    }
  return RowStatus::ok;
}

// Drops the ignored columns (one warning naming them) and applies the column map.
Result<void> Reader::finish_columns(std::size_t header_line) {
  if (!dropped_.empty()) {
    std::sort(dropped_.begin(), dropped_.end(), [](const Dropped& a, const Dropped& b) { return a.column < b.column; });
    std::string list;
    for (const auto& d : dropped_) list += (list.empty() ? "" : ", ") + d.why;
    warn(header_line, std::to_string(dropped_.size()) + (dropped_.size() == 1 ? " column" : " columns") +
                          " ignored (no name, or text where numbers belong): " + list);
    std::size_t k = 0;
    for (std::size_t c = 0; c < names_.size(); ++c)
      if (kind_[c] != Kind::ignored) {
        if (k != c) {
          names_[k] = std::move(names_[c]);
          data_[k] = std::move(data_[c]);
        }
        ++k;
      }
    names_.resize(k);
    data_.resize(k);
    if (k == 0) return error(header_line, "no column holds numbers");
    // The exact writer puts the first standard column first, else the first kept one.
    const std::string& first = names_[detail::output_order(names_).front()];
    if (detail::parses_as_number(first))
      return error(header_line, "expected a header line of column names, got " + quote(first) + " (a data line?)");
  }
  return detail::apply_column_map(names_, data_, options_.column_map, name_, header_line);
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
    header_line_ = line.number;
    if (report_) report_->header_line = line.number;
    if (auto r = check_required(line.number); !r) return std::unexpected(r.error());
    break;
  }
  if (!have_header) return error(0, "no header line (only comments)");
  const std::string_view t_name = detail::map_source(options_.column_map, "t").empty()
                                      ? std::string_view("t")
                                      : detail::map_source(options_.column_map, "t");
  const auto t_it = std::find(names_.begin(), names_.end(), t_name);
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
    row_line_ = line.number;
    pending_.clear();
    RowStatus status = parse_row(line.text);
    // Text in a column that may hold it: a cut number on an unended last line is a
    // truncation, otherwise the column is text and is dropped.
    if (status == RowStatus::ok && !pending_.empty()) {
      if (!line.has_eol && all_space(text_.substr(line.next))) {
        message_ = "expected a number in " + pending_.front().why;
        status = RowStatus::bad_number;
      } else {
        for (auto& d : pending_) {
          kind_[d.column] = Kind::ignored;
          dropped_.push_back(std::move(d));
        }
      }
    }
    if (status != RowStatus::ok) {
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

  if (auto r = finish_columns(header_line_); !r) return std::unexpected(r.error());
  // One column without a value in a row: that row says nothing (and an empty line
  // could not hold it when written back).
  if (names_.size() == 1) {
    std::vector<std::size_t> kept_before(rows + 1, 0);  // rows kept before each old row
    for (std::size_t r = 0; r < rows; ++r) kept_before[r + 1] = kept_before[r] + !std::isnan(data_[0][r]);
    for (auto& c : log.row_comments) c.row = kept_before[c.row];
    std::erase_if(data_[0], [](double x) { return std::isnan(x); });
    rows = data_[0].size();
  }
  if (options_.unwrap_angles)
    for (std::size_t c = 0; c < names_.size(); ++c)
      if (names_[c] == "x_angle_meas" || names_[c] == "y_angle_meas") unwrap_deg(data_[c]);
  if (report_) report_->lines_read = line_number_;
  detail::RunLogAccess::assign(log, std::move(names_), std::move(data_), rows);
  log.recording_end = recording_end(log);
  return log;
}

}  // namespace

std::string_view to_string(RecordingEnd e) noexcept {
  switch (e) {
    case RecordingEnd::complete: return "complete";
    case RecordingEnd::interrupted: return "interrupted";
    case RecordingEnd::unknown: break;
  }
  return "unknown";
}

Result<RunLog> parse_run_log(std::string_view text, std::string_view name,
                             const ReadLogOptions& options, ReadLogReport* report) {
  if (report) *report = {};
  if (detail::looks_like_matlab(text)) return detail::parse_matlab_log(text, name, options, report);
  return Reader(text, name, options, report).run();
}

Result<RunLog> read_run_log(const std::filesystem::path& path, const ReadLogOptions& options,
                            ReadLogReport* report) {
  auto text = detail::read_whole_file(path);
  if (!text) return std::unexpected(text.error());
  if (path.extension() == ".m") {
    if (report) *report = {};
    return detail::parse_matlab_log(*text, path.string(), options, report);
  }
  return parse_run_log(*text, path.string(), options, report);
}

}  // namespace imucal
