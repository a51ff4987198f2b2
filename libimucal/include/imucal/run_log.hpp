#pragma once
// The recorded run (docs/spec/log-format.md) as a column table, and its
// CSV reader/writer and Matlab/Octave export.
//
// Values are stored as double in the log's own units (deg, deg/s, raw counts, …);
// an empty CSV field is NaN. Conversion to SI happens where the mathematics reads
// the log (see reference.hpp), not here, so a read-then-write round trip is exact.

#include <cstddef>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/export.hpp>

namespace imucal {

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

  // Adds (or replaces) a column; its length must equal rows() unless the log is
  // still empty, in which case it sets rows(). Throws std::invalid_argument otherwise.
  Column& set(std::string_view name, Column values);
  // Appends one row; `values` are in column_names() order.
  void append_row(std::span<const double> values);
  void reserve(std::size_t rows);

  // A sensor is present when all three of its columns are (log-format.md).
  bool has_sensor(std::string_view sensor) const noexcept;
  // Names of the known sensors present, in known_sensors() order.
  std::vector<std::string> sensors() const;

  // `# key: value` metadata, in file order. Writers put `format` first.
  std::vector<std::pair<std::string, std::string>> metadata;
  std::string meta(std::string_view key) const;  // "" when absent
  void set_meta(std::string_view key, std::string value);

 private:
  std::vector<std::string> names_;
  std::vector<Column> data_;
  std::size_t rows_ = 0;
};

struct ReadLogOptions {
  // Unwrap x_angle_meas / y_angle_meas (the encoder may wrap to [0,360) or [-180,180)).
  bool unwrap_angles = true;
};

struct ReadLogReport {
  std::size_t lines_read = 0;
  std::vector<std::string> warnings;  // e.g. "run.csv:15002: truncated last line skipped"
};

// Tolerant reader: comments/metadata, any column order, unknown columns kept,
// empty fields, CRLF, wrapped angles. Errors name file, line, column and what was
// expected. A truncated last line is reported in `report` and skipped, not fatal.
IMUCAL_EXPORT Result<RunLog> read_run_log(const std::filesystem::path& path,
                                          const ReadLogOptions& options = {},
                                          ReadLogReport* report = nullptr);
// Same, from text already in memory; `name` is used in messages.
IMUCAL_EXPORT Result<RunLog> parse_run_log(std::string_view text, std::string_view name,
                                           const ReadLogOptions& options = {},
                                           ReadLogReport* report = nullptr);

// Exact writer: `# format: gimbal-log/1` first, then the other metadata, the
// header, and one line per row; known columns in log-format.md order, then the
// rest; NaN written as an empty field; numbers with enough digits to round-trip.
IMUCAL_EXPORT Result<void> write_run_log(const std::filesystem::path& path, const RunLog& log);
IMUCAL_EXPORT std::string format_run_log(const RunLog& log);

// Streaming writer for recorders (libgimbal's gimbal-ctl): the same text as
// write_run_log, row by row. Not thread-safe; one writer per file.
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

// Matlab/Octave script creating t, x_*, y_*, IMU_Acc1 (N×3), … (log-format.md).
IMUCAL_EXPORT Result<void> write_matlab(const std::filesystem::path& path, const RunLog& log);

// The canonical column order of log-format.md.
IMUCAL_EXPORT std::span<const std::string_view> standard_columns() noexcept;

// Unwraps a degree angle sequence in place (jumps > 180° are wraps). NaNs are skipped.
IMUCAL_EXPORT void unwrap_deg(std::vector<double>& angle_deg);

}  // namespace imucal
