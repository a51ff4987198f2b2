#pragma once
// Sample selection for the fit and for validation: which rows of a run log carry a
// new, unsaturated IMU sample away from the run's ends and from reference changes.
// Private to libimucal.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <imucal/error.hpp>
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>
#include <imucal/sensors.hpp>

namespace imucal::detail {

struct SelectionOptions {
  bool drop_repeated_imu_samples = true;
  bool exclude_saturated = true;
  double trim_start_s = 0, trim_end_s = 0;
  double settle_s = 0;
  double edge_s = 0;  // keep t + τ inside the run for |τ| ≤ edge_s
  // Filter the gyros (encoder rates only) and accelerometers with the differentiator's
  // effective kernels (differentiator.hpp); the engine filters the reference to match.
  bool matched_filter = false;
};

// The selection fields that FitOptions and ValidationOptions share (same names in
// both). The edge and the matched filter depend on the caller, so they are given.
template <class Options>
SelectionOptions selection_options(const Options& o, double edge_s, bool matched_filter) {
  SelectionOptions sel;
  sel.drop_repeated_imu_samples = o.drop_repeated_imu_samples;
  sel.exclude_saturated = o.exclude_saturated;
  sel.trim_start_s = o.trim_start_s;
  sel.trim_end_s = o.trim_end_s;
  sel.settle_s = o.settle_s;
  sel.edge_s = edge_s;
  sel.matched_filter = matched_filter;
  return sel;
}

// Per sensor: the rows that carry its sample, and which selection rule removed them
// (the first that applies, in this order).
struct SensorTally {
  std::size_t rows = 0, repeated = 0, saturated = 0, settling = 0, ends = 0, filter = 0;
  SensorTally& operator+=(const SensorTally& o);
};

struct SelectionCounts {
  std::size_t repeated_rows = 0, index_jumps = 0, saturated = 0, settling = 0;
  std::size_t filter_gaps = 0;  // samples whose filter window met a gap or an excluded sample
  std::vector<SensorTally> per_sensor;  // in the order of the sensors selected
};

// "acc1: 12 of 41800 samples usable (need at least 100): the matched filter's window
// ... dropped 41788 (--no-matched-filter relaxes it)": names the rule that removed most.
std::string too_few_samples(std::string_view sensor, std::size_t usable, std::size_t needed,
                            const SensorTally& tally);

// One log's samples: the motion, the rows used by any sensor (motion indices) and,
// per sensor, the raw value per used row (NaN where that sensor's sample is excluded).
struct LogSamples {
  Motion motion;
  std::vector<std::uint32_t> k;
  std::vector<std::vector<Eigen::Vector3d>> y;  // [sensor][row]
  std::vector<std::size_t> count;               // usable samples per sensor
  // Matched filter: the taps the accelerometer reference is filtered with (centred,
  // on motion rows); empty when the samples are not filtered.
  std::vector<double> accel_kernel;
  // Matched filter: the unfiltered raw values ([sensor][row] as y), for the residual
  // statistics people read (those validate reports); empty when not filtered.
  std::vector<std::vector<Eigen::Vector3d>> y_raw;
  std::vector<std::vector<double>> temperature_c;  // [sensor][row], temperature terms only
};

// The integer range of a sensor kind's raw values.
std::pair<double, double> raw_limits(SensorKind kind);

Result<LogSamples> select_samples(const RunLog& log, const std::vector<std::string>& sensors,
                                  const ReferenceOptions& reference, const SelectionOptions& o,
                                  SelectionCounts& counts);

}  // namespace imucal::detail
