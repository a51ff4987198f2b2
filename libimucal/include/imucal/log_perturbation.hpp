#pragma once
// Rewrites a run log recorded with exact sample instants into what other recording
// set-ups produce: receive-time stamps (jitter, the lumps of a polled USB-serial
// link), lost and duplicated rows, a gap. For testing readers against the time
// base (time_base.hpp); imucal-perturb is the command-line front end.
//
// Order: rows are removed (drop_fraction, the gap), then duplicated
// (duplicate_fraction; a copy shares its original's receive stamp), then stamped:
//   jitter:  t' = max(t'_prev, t + |N(0, jitter_s)|)  (late, never early, in order)
//   polling: the USB-serial chip hands data over every usb_latency_s (an FTDI's
//            latency timer, random phase); a timer at poll_hz (period jitter
//            poll_jitter_s) reads what has arrived and stamps each row with the
//            poll time plus row_parse_s per row already read in that poll.
// Both may be combined (polling first).

#include <cstdint>
#include <string>

#include <imucal/export.hpp>
#include <imucal/run_log.hpp>

namespace imucal {

struct PerturbOptions {
  double drop_fraction = 0.0;       // share of rows removed at random
  double duplicate_fraction = 0.0;  // share of rows written twice
  double gap_at_s = 0.0, gap_s = 0.0;  // rows with gap_at_s <= t < gap_at_s + gap_s removed
  double jitter_s = 0.0;               // receive latency scale (half-normal), s
  double poll_hz = 0.0;                // receive-time stamping by a polling timer; 0: off
  double poll_jitter_s = 0.003;        // standard deviation of the timer's period
  double usb_latency_s = 0.016;        // USB-serial latency timer
  double row_parse_s = 20e-6;          // stamp increment per row within one poll
  bool drop_index = false;             // remove imu_data_index (a logger that has none)
  std::uint64_t seed = 1;

  IMUCAL_EXPORT std::string validate() const;  // empty when valid
};

// Throws std::invalid_argument when options.validate() fails or the log has no `t`.
IMUCAL_EXPORT RunLog perturb_log(const RunLog& log, const PerturbOptions& options);

}  // namespace imucal
