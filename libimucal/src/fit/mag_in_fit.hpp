#pragma once
// The magnetometer inside fit_calibration(): fit_magnetometer() on the engine's
// fitted motion. Private to libimucal.

#include <span>

#include <imucal/fit.hpp>
#include <imucal/run_log.hpp>

#include "engine.hpp"

namespace imucal::detail {

// Whether the options and the first log ask for comp.
bool wants_magnetometer(const RunLog& first, const FitOptions& o);

// Fits comp over every log at the fitted τ with the engine's (possibly encoder-
// corrected) motion and adds it to `result` (calibration, summary, warnings). A
// magnetometer fit that fails is a warning, not an error: the motion fit stands.
// Errors (Errc::invalid_data): comp listed in o.sensors but missing from a log.
Result<void> fit_magnetometer_on_motion(std::span<const RunLog> logs, const Engine& engine, const FitOptions& o,
                                        FitResult& result);

}  // namespace imucal::detail
