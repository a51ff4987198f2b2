// Matlab/Octave export (log-format.md). Octave 7's parser needs ~4 µs per element
// of a numeric matrix literal (2-4 s per minute of a 250 Hz log), but reads a
// cell array of row strings quickly, and sscanf converts the joined text at C
// speed (~4x faster overall, measured). So the rows go in as text, one quoted
// line per row (no continuation lines, which Matlab may limit), are converted by
// one sscanf call and then sliced into the named arrays.

#include <cmath>

#include <imucal/run_log.hpp>

#include "file_io.hpp"
#include "matlab_arrays.hpp"
#include "run_log_text.hpp"

namespace imucal {

namespace {

std::string one_line(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c == '\n' || c == '\r') c = ' ';
  return out;
}

}  // namespace

Result<void> write_matlab(const std::filesystem::path& path, const RunLog& log) {
  constexpr std::string_view kData = "gimbal_log_data_";
  constexpr std::string_view kRows = "gimbal_log_rows_";
  constexpr std::string_view kText = "gimbal_log_text_";

  // Matrix columns: every exported log column that is present, in array order.
  std::vector<const RunLog::Column*> columns;
  std::vector<int> decimals;  // per matrix column: written at the CSV writer's resolution
  std::string slices;
  auto add_slice = [&](std::string_view array, std::span<const std::string_view> cols) {
    std::vector<std::size_t> index;  // 1-based matrix column, 0 = absent
    for (auto c : cols) {
      if (const auto* data = log.find(c)) {
        columns.push_back(data);
        decimals.push_back(log_column_decimals(c).value_or(-1));
        index.push_back(columns.size());
      } else {
        index.push_back(0);
      }
    }
    slices += array;
    slices += " = ";
    if (cols.size() == 1) {
      if (index[0])
        slices += std::string(kData) + "(:," + std::to_string(index[0]) + ");\n";
      else
        slices += "NaN(" + std::string(kRows) + ",1);\n";
      return;
    }
    slices += '[';
    for (std::size_t k = 0; k < index.size(); ++k) {
      if (k) slices += ", ";
      if (index[k])
        slices += std::string(kData) + "(:," + std::to_string(index[k]) + ")";
      else
        slices += "NaN(" + std::string(kRows) + ",1)";
    }
    slices += "];\n";
  };
  for (const auto& a : detail::matlab_arrays())
    if (!a.optional || log.has(a.columns[0]))
      add_slice(a.name, std::span<const std::string_view>(a.columns.data(), a.width));

  std::string out;
  out.reserve(1024 + log.rows() * (columns.size() + 1) * 10);
  out += "% Run log (";
  out += detail::kLogFormat;
  out += ") exported by libimucal. run() this file in Matlab or GNU Octave to create\n"
         "% t, x_*, y_*, IMU_* as in log-format.md; missing values are NaN.\n";
  for (const auto& [k, v] : log.metadata)
    if (k != "format") out += "% " + one_line(k) + ": " + one_line(v) + "\n";
  out += std::string(kRows) + " = " + std::to_string(log.rows()) + ";\n";
  if (log.rows() == 0 || columns.empty()) {
    out += std::string(kData) + " = zeros(" + std::string(kRows) + "," +
           std::to_string(columns.size()) + ");\n";
  } else {
    out += kText;
    out += " = {\n";
    for (std::size_t r = 0; r < log.rows(); ++r) {
      out.push_back('\'');
      for (std::size_t k = 0; k < columns.size(); ++k) {
        const double v = (*columns[k])[r];
        if (std::isnan(v))
          out += "NaN";
        else if (!detail::append_log_number(out, v, decimals[k]))
          out += v > 0 ? "Inf" : "-Inf";
        out.push_back(' ');  // also after the last: the rows are joined with [c{:}]
      }
      out += "'\n";
    }
    out += "};\n";
    out += std::string(kData) + " = reshape(sscanf([" + std::string(kText) + "{:}], '%f'), " +
           std::to_string(columns.size()) + ", []).';\n";
    out += "clear " + std::string(kText) + ";\n";
  }
  out += slices;
  out += "clear ";
  out += kData;
  out += ' ';
  out += kRows;
  out += ";\n";
  return detail::write_whole_file(path, out);
}

}  // namespace imucal
