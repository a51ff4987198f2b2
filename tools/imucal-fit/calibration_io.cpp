#include "calibration_io.hpp"

#include <fmt/format.h>

#include <cstdio>
#include <fstream>
#include <imucal/ferraris.hpp>
#include <imucal/output_file.hpp>
#include <sstream>

#include "cli.hpp"
#include "commands.hpp"

namespace imucal_fit {

imucal::Result<imucal::Calibration> read_calibration_file(const std::string& path, const std::string& who) {
  // imucal's calibration-info JSON (its "cal_type" key): converted to ours, with a note.
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  imucal::Result<imucal::Calibration> cal = std::unexpected(imucal::Error{});
  if (in && imucal::looks_like_imucal_json(text.str())) {
    auto info = imucal::parse_imucal_json(text.str(), path);
    if (!info) return std::unexpected(info.error());
    cal = imucal::calibration_from_imucal(*info);
  } else {
    cal = imucal::read_calibration(path);
  }
  if (cal)
    for (const auto& note : cal->notes) fmt::print(stderr, "{}: {}: note: {}\n", who, path, note);
  return cal;
}

bool is_run_log(const std::string& path) {
  if (map_given() || path.ends_with(".m")) return true;
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);
  if (line.rfind("# format: gimbal-log/", 0) == 0) return true;
  // A log whose comment lines a spreadsheet dropped: its header names the column t.
  while (f && (line.empty() || line[0] == '#')) std::getline(f, line);
  std::string field;
  for (char c : line + ",") {
    if (c == ',' || c == ';' || c == '\t') {
      if (field == "t" || field == "\"t\"") return true;
      field.clear();
    } else if (c != ' ' && c != '\r') {
      field.push_back(c);
    }
  }
  return false;
}

imucal::TableColumns table_columns(const std::vector<int>& columns, double time_scale_s) {
  imucal::TableColumns c;
  c.time_scale_s = time_scale_s;
  if (!columns.empty()) {
    c.time = columns[0];
    for (int i = 0; i < 3; ++i) c.accel[i] = columns[1 + i];
    for (int i = 0; i < 3; ++i) c.gyro[i] = columns.size() == 7 ? columns[4 + i] : -1;
  }
  return c;
}

int output_calibration(const std::string& command, const imucal::Calibration& cal, const std::string& output,
                       const std::string& format, bool quiet, const std::string& text) {
  if (!output.empty() && output != "-") {
    if (auto w = imucal::write_calibration(output, cal); !w) {
      fmt::print(stderr, "imucal-fit {}: {}\n", command, w.error().what());
      return cli::kRuntimeFailure;
    }
    if (!quiet) fmt::print(stderr, "imucal-fit {}: wrote {}\n", command, output);
  }
  if (format == "json" || output == "-")
    std::fputs(imucal::format_calibration(cal).c_str(), stdout);
  else
    std::fputs(text.c_str(), stdout);
  return cli::kOk;
}

int write_text_output(const std::string& output, const std::string& text, bool quiet, const std::string& what) {
  if (output == "-") {
    std::fputs(text.c_str(), stdout);
    return cli::kOk;
  }
  if (auto w = imucal::write_text_file(output, text); !w) {
    fmt::print(stderr, "imucal-fit: {}\n", w.error().what());
    return cli::kRuntimeFailure;
  }
  if (!quiet) fmt::print(stderr, "imucal-fit: wrote {} ({})\n", output, what);
  return cli::kOk;
}

}  // namespace imucal_fit
