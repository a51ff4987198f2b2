#pragma once
// The one time base of every reader: the sample instant of each run-log row, from
// the best evidence the log holds (docs/calibration-model.md, "Time base").
//
// log-format.md lets `t` be either the sample instant (a gateway sample clock, as
// gimbal-ctl records it) or the PC's receive time, which jitters, arrives late and
// repeats (rows that came in one USB transfer share a stamp). The rows themselves
// are samples of one fixed-rate stream, so each kept row gets a grid coordinate n
// (integer, strictly increasing) and the instants are a line a + b·n fitted to t:
//   - n from `imu_data_index` (unwrapped 16-bit counter, divided by its usual step)
//     when the index advances with the rows; a repeated index on a row whose other
//     columns all equal the previous row's is a duplicated row (dropped, counted);
//     a jump is a gap of lost rows, kept as a gap in n;
//   - else n = the row number (rows with regular stamps: a step of k sample periods
//     is a gap of k − 1 rows).
// The line is a one-sided fit: receive stamps are late, never early, so the line
// is the lower convex hull's edge under the mean n (the support line with the
// least total lateness; the correction Kalibr applies to receive-time stamps). It
// absorbs the offset and a clock drift (b against the nominal rate). A step in t
// that the grid does not explain (by more than segment_break_s) or an index that
// restarts starts a new segment, fitted on its own.
// Where t already lies on the fitted line within 2 % of a step (a sample clock),
// the instants are t itself, bit for bit, so such logs read exactly as before.

#include <cstddef>
#include <cstdint>
#include <span>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/export.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

// log-format.md: `t` is non-decreasing. Readers accept a step back of at most this
// (a receive clock's slew; rows handed over by two threads), s, and refuse larger ones.
inline constexpr double kTimeBackstepToleranceS = 1e-3;

enum class TimeSource {
  sample_clock,  // t already on the grid: kept as it is
  index_fit,     // receive stamps, grid from imu_data_index, one-sided line fit
  row_fit,       // receive stamps, grid from the row order, one-sided line fit
};
IMUCAL_EXPORT std::string_view to_string(TimeSource s) noexcept;

struct TimeBaseOptions {
  // Nominal row rate, Hz; 0: the log's `rate_hz` metadata when the rows agree with it
  // within 2 %. Only the reported drift depends on it; the step is always fitted.
  double nominal_rate_hz = 0.0;
  // A step in t longer than the grid explains by more than this starts a new segment, s.
  double segment_break_s = 0.25;
  IMUCAL_EXPORT std::string validate() const;  // empty when valid
};

// A run of rows on one fitted line.
struct TimeSegment {
  std::size_t first_row = 0, last_row = 0;  // log rows, inclusive
  std::size_t samples = 0;                  // rows given an instant
  TimeSource source = TimeSource::sample_clock;
  double t0_s = 0.0;      // instant of the segment's first grid point
  double step_s = 0.0;    // fitted sample period
  double jitter_s = 0.0;  // robust spread (1.4826·MAD) of t minus the line
  std::size_t gaps = 0, missing = 0;  // gaps inside the segment and the grid points they miss
};

struct TimeBase {
  // Per log row: the sample instant, s; NaN for rows without t and for duplicates.
  std::vector<double> instant_s;
  // Per log row: the grid coordinate (consecutive samples differ by 1; segments are
  // far apart, so no filter window spans two); kNoGrid where instant_s is NaN.
  std::vector<std::int64_t> grid;
  static constexpr std::int64_t kNoGrid = std::numeric_limits<std::int64_t>::min();
  std::vector<std::size_t> duplicate_rows;  // log rows dropped as duplicates
  std::vector<TimeSegment> segments;
  TimeSource source = TimeSource::sample_clock;  // of the segment holding most rows
  double nominal_rate_hz = 0.0;  // 0 when unknown
  double rate_hz = 0.0;          // fitted, sample-weighted over segments
  double drift_ppm = 0.0;        // rate_hz against nominal_rate_hz (0 when that is unknown)
  double jitter_s = 0.0;         // of the largest segment
  std::size_t gaps = 0, missing = 0;  // summed over segments
  std::vector<std::string> warnings;

  std::size_t duplicates() const noexcept { return duplicate_rows.size(); }
  // One line, e.g. "time base: receive stamps, 0.2 ms jitter -> 250 Hz grid from
  // imu_data_index, drift +12 ppm, 3 gaps".
  IMUCAL_EXPORT std::string describe() const;
  // The calibration JSON's `time_base` object (docs/calibration-json.md), as JSON text.
  IMUCAL_EXPORT std::string json() const;
};

// Errors (Errc::invalid_data): no column `t`, no row with a finite t, or t not
// advancing at all.
IMUCAL_EXPORT Result<TimeBase> time_base(const RunLog& log, const TimeBaseOptions& options = {});

// Records the logs' time bases in the calibration (top-level JSON fields): `time_base`
// (the first log's) and, for several logs, `time_base_per_log`.
IMUCAL_EXPORT void record_time_bases(Calibration& calibration, std::span<const TimeBase> per_log);

}  // namespace imucal
