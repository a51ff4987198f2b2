#pragma once
// The recorded run (docs/spec/log-format.md) as a column table, and its
// CSV reader/writer and Matlab/Octave export.
//
// Values are stored as double in the log's own units (deg, deg/s, raw counts, …);
// an empty CSV field is NaN. Conversion to SI happens where the mathematics reads
// the log (see reference.hpp), not here, so a read-then-write round trip is exact
// for values at their column's resolution (log_column_decimals()).

#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/export.hpp>

namespace imucal {

namespace detail {
struct RunLogAccess;  // the reader fills a RunLog in bulk
}  // namespace detail

// A `# key: value` line that sat between data rows (e.g. a gap marked after a
// reconnect): it precedes row `row` (0-based; rows() means after the last row).
struct LogComment {
  std::size_t row = 0;
  std::string key;
  std::string value;
};

// How a recording ended, as its comment lines tell. A recorder that names itself
// in the metadata (`writer: libgimbal …`, see kRecorderWriterPrefix) ends every
// recording it closes with a `# stop: REASON` line after the last row; a log of
// that writer without it was interrupted (the recorder was killed or lost power),
// so its last rows may be missing. Other writers promise nothing: unknown.
enum class RecordingEnd { unknown, complete, interrupted };
IMUCAL_EXPORT std::string_view to_string(RecordingEnd e) noexcept;
// The `writer` metadata value prefix of the recorder that writes the stop line.
inline constexpr std::string_view kRecorderWriterPrefix = "libgimbal";

class IMUCAL_EXPORT RunLog {
 public:
  using Column = std::vector<double>;

  std::size_t rows() const noexcept { return rows_; }
  std::size_t columns() const noexcept { return names_.size(); }
  const std::vector<std::string>& column_names() const noexcept { return names_; }

  bool has(std::string_view name) const noexcept { return find(name) != nullptr; }
  // nullptr when the log has no such column.
  const Column* find(std::string_view name) const noexcept;
  // Throws std::out_of_range naming the column when absent.
  const Column& at(std::string_view name) const;

  // Adds (or replaces) a column; its length must equal rows() unless the log has
  // no other column, in which case it sets rows(). Throws std::invalid_argument
  // otherwise, or for a name that cannot be written (empty, or holding ',', CR, LF,
  // or leading/trailing blanks). The reference is valid until the next set().
  Column& set(std::string_view name, Column values);
  // Appends one row; `values` are in column_names() order. Throws
  // std::invalid_argument when values.size() != columns().
  void append_row(std::span<const double> values);
  void reserve(std::size_t rows);

  // A sensor is present when all three of its columns are (log-format.md).
  bool has_sensor(std::string_view sensor) const noexcept;
  // Names of the known sensors present, in known_sensors() order.
  std::vector<std::string> sensors() const;

  // `# key: value` metadata, in file order. Writers put `format` first.
  std::vector<std::pair<std::string, std::string>> metadata;
  std::string meta(std::string_view key) const;  // "" when absent
  void set_meta(std::string_view key, std::string value);  // replaces the first, else appends

  // Metadata lines found between data rows, in file order (rows non-decreasing).
  std::vector<LogComment> row_comments;

  // Set by the reader from `writer` and the last `stop` comment (see RecordingEnd).
  RecordingEnd recording_end = RecordingEnd::unknown;

 private:
  friend struct detail::RunLogAccess;
  std::vector<std::string> names_;
  std::vector<Column> data_;
  std::size_t rows_ = 0;
};

// One entry of a column map for logs written by other loggers: the run-log column
// `name` is made as `scale·source + offset` from the file's column `source` (which
// is kept as an unknown column unless it is `name` itself).
struct ColumnMap {
  std::string name;
  std::string source;
  double scale = 1.0;
  double offset = 0.0;
};

// Parses a column map "NEW=OLD[*K|/K][+C|-C],…", OLD optionally negated:
//   "t=time_ms*0.001,acc1_x=ax,acc1_y=-ay,gyr1_z=gz/131"
// Errc::invalid_data (no file) naming the entry and what was expected: names must be
// writable column names, K finite and non-zero, `t`'s scale positive, each NEW once.
IMUCAL_EXPORT Result<std::vector<ColumnMap>> parse_column_map(std::string_view text);

struct ReadLogOptions {
  // Unwrap x_angle_meas / y_angle_meas (the encoder may wrap to [0,360) or [-180,180)).
  bool unwrap_angles = true;
  // Columns the caller cannot do without: a header lacking one is a parse error at
  // the header line that names the missing column and the columns the file has.
  std::vector<std::string> required_columns;
  // log-format.md: `t` is non-decreasing (a receive time may repeat). When set, a row
  // whose t is not above the previous row's is a parse error at its line (rows with an
  // empty t are not compared): for callers that need strictly increasing stamps.
  bool require_increasing_time = false;
  // Columns made from others (--map); their sources must hold numbers, and a
  // required column may be a map's target.
  std::vector<ColumnMap> column_map;
};

struct ReadLogReport {
  std::size_t lines_read = 0;  // physical lines in the file
  std::size_t header_line = 0;  // 1-based line of the column names
  std::vector<std::string> warnings;  // e.g. "run.csv:15002: truncated last line skipped"
  // What the reader decided about the layout, e.g. "run.csv:3: fields separated by ';'
  // (',' read as the decimal point)"; not problems, but worth a line on stderr.
  std::vector<std::string> notes;
  char delimiter = ',';  // CSV field separator found in the header (',' ';' or '\t')
  bool matlab = false;   // read as a Matlab/Octave script
};

// Tolerant reader: comments/metadata, any column order, unknown columns kept,
// empty fields, CRLF, blanks around fields, wrapped angles. Dispatches on the
// content (and a `.m` name): a Matlab/Octave script (the seed's logs and
// write_matlab's) is evaluated as described in io/matlab_log_reader.hpp. CSV from
// other programs: the field separator is ',' ';' or tab, the one found most often
// in the header (with ';' or tab, a ',' inside a number is its decimal point: 12,5
// is 12.5; there are no thousands separators); fields and names may be in double
// quotes ("" for a quote); columns without a name, and columns that are not
// standard (log-format.md) and hold text, are dropped with one warning naming
// them; empty fields after the last column are ignored. Errors are
// Errc::parse_error naming file and line, with the field's 1-based index, column
// name and what was expected in the message, e.g.
//   run.csv:17: column 5 (x_angle_meas): expected a number, got "abc"
// (Error::column stays 0: the field index is not a character column.) Text "nan" or
// "inf" is an error: an empty field is the way to say "no value". A truncated last
// line (fewer fields, or no line end and an unparsable number) is skipped with a
// warning in `report`, not fatal; Errc::io_error when the file cannot be read.
IMUCAL_EXPORT Result<RunLog> read_run_log(const std::filesystem::path& path,
                                          const ReadLogOptions& options = {},
                                          ReadLogReport* report = nullptr);
// Same, from text already in memory; `name` is used in messages.
IMUCAL_EXPORT Result<RunLog> parse_run_log(std::string_view text, std::string_view name,
                                           const ReadLogOptions& options = {},
                                           ReadLogReport* report = nullptr);

// Writer: `# format: gimbal-log/1` first, then the other metadata (any `format`
// entry of `log.metadata` is replaced), the header, and one `\n`-ended line per
// row, row_comments before their rows; known columns in log-format.md order, then
// the rest in log order; NaN written as an empty field. A column with a resolution
// (log_column_decimals()) is written rounded to it, as the shortest fixed-notation
// text that reads back exactly to the rounded value: t = 0.0040000000000000036 is
// "0.004", a temperature of 25.330000000000002 "25.33". Other columns (counts,
// indices, unknown columns) as the shortest text that reads back bit-exactly, an
// integer in full ("100000", without ".0" or an exponent).
// ±Inf cannot be written: write_run_log returns Errc::invalid_data, format_run_log
// throws std::invalid_argument. Metadata keys must be non-empty without blanks or
// ':'; keys and values must not hold CR/LF (std::invalid_argument otherwise).
IMUCAL_EXPORT Result<void> write_run_log(const std::filesystem::path& path, const RunLog& log);
IMUCAL_EXPORT std::string format_run_log(const RunLog& log);

// Streaming writer for recorders (libgimbal's gimbal-ctl): the same text as
// write_run_log, row by row, buffered in memory (64 KiB) and written with write(2).
// Not thread-safe; one writer per file. write_row/write_comment on a closed writer
// throw std::logic_error; a row of the wrong size throws std::invalid_argument; an
// Inf value returns Errc::invalid_data (nothing written); OS failures Errc::io_error.
class IMUCAL_EXPORT RunLogWriter {
 public:
  RunLogWriter();
  ~RunLogWriter();  // flushes and closes; never throws
  RunLogWriter(RunLogWriter&&) noexcept;
  RunLogWriter& operator=(RunLogWriter&&) noexcept;

  // Writes metadata (format first) and the header line.
  Result<void> open(const std::filesystem::path& path,
                    const std::vector<std::pair<std::string, std::string>>& metadata,
                    std::vector<std::string> column_names);
  // `values` in the order given to open(); NaN is an empty field.
  Result<void> write_row(std::span<const double> values);
  // A `# key: value` line between rows (e.g. a marked gap after a reconnect).
  Result<void> write_comment(std::string_view key, std::string_view value);
  Result<void> flush();  // to the OS (fflush + fdatasync)
  Result<void> close();
  bool is_open() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Matlab/Octave script creating t, x_*, y_*, IMU_Acc1 (N×3), … (log-format.md):
// the rows as one cell array of text lines, converted by a single sscanf and
// sliced into the named arrays, so Octave's run('file.m') stays fast (a numeric
// matrix literal is ~4x slower to parse); missing values and absent columns are NaN;
// metadata as `%` comments; ±Inf as Inf. Errc::io_error on OS failure.
IMUCAL_EXPORT Result<void> write_matlab(const std::filesystem::path& path, const RunLog& log);

// The canonical column order of log-format.md.
IMUCAL_EXPORT std::span<const std::string_view> standard_columns() noexcept;

// The resolution the writers keep of a standard column, in decimal places
// (log-format.md gives units only; these are the gateway protocol's and the encoder's):
//   t 6 (µs); x/y_angle_meas and x/y_angle_ref 9, the decimals of the 4096-count
//   encoder's step 360/4096 = 0.087890625° (so a reading, and a reading minus a zero
//   offset given to 9 decimals, stays exact; rounding to the step itself would shift
//   a log recorded with a zero that is not a multiple of it); x/y_w_ref, x/y_w_meas 3
//   (mdeg/s); x/y_current 3 (mA); x/y_pwm 3 (permille); the four temperatures 2
//   (0.01 °C); abs_p, diff_p 2 (cPa).
// nullopt for the integer columns (modes, counts, indices) and for unknown columns:
// the writers keep their values bit-exactly.
IMUCAL_EXPORT std::optional<int> log_column_decimals(std::string_view column) noexcept;
// `value` as the writers write it in `column` (the value a reader gets back): rounded
// to the column's decimals, +0 for a non-zero value that rounds to zero (±0 stay);
// unchanged without a resolution, when not finite, or when too large (≥ 2^53 units of
// the resolution). A value at its column's resolution is kept bit-exactly.
IMUCAL_EXPORT double round_for_log(std::string_view column, double value) noexcept;

// Unwraps a degree angle sequence in place: a step between consecutive finite
// samples of more than 180° and less than 360° is a wrap and is removed by one
// turn; steps of a full turn or more cannot come from wrapped values and are kept.
// NaNs are kept and skipped. Unwrapping an unwrapped sequence changes nothing.
IMUCAL_EXPORT void unwrap_deg(std::vector<double>& angle_deg);

}  // namespace imucal
