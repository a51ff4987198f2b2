// Fuzz target: the CSV run-log reader (hand-edited lab files reach it).
#include <cstddef>
#include <cstdint>
#include <imucal/run_log.hpp>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  imucal::ReadLogReport report;
  auto log = imucal::parse_run_log(text, "fuzz.csv", {}, &report);
  if (log) {
    // What was read must survive the writer (values at their columns' resolution) and read
    // back to the same shape.
    imucal::ReadLogOptions raw;
    raw.unwrap_angles = false;
    auto again = imucal::parse_run_log(imucal::format_run_log(*log), "again.csv", raw);
    if (!again || again->rows() != log->rows() || again->columns() != log->columns()) __builtin_trap();
  }
  // The checks the calibration tools ask for: refusals stay parse errors at a line.
  imucal::ReadLogOptions strict;
  strict.required_columns = {"t", "x_angle_meas"};
  strict.require_increasing_time = true;
  auto checked = imucal::parse_run_log(text, "fuzz.csv", strict, &report);
  if (checked && (!log || checked->rows() != log->rows())) __builtin_trap();
  if (!checked && (checked.error().code != imucal::Errc::parse_error || checked.error().file != "fuzz.csv"))
    __builtin_trap();
  return 0;
}
