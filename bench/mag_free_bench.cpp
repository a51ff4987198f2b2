// Magnetometer without a gimbal (mag_free.hpp) on a 10-minute 100 Hz hand-waved
// recording (60 000 samples, the acceptance case's sensor and coverage): the ellipsoid
// fit alone, with the accelerometer alignment, and parsing the recording's CSV.
// The budget: under 50 ms for the fit.
//   build/bin/bench-mag_free --benchmark_repetitions=9 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>
#include <cstdio>
#include <imucal/mag_free.hpp>
#include <string>

namespace {

const imucal::HandWavedRun& recording() {
  static const imucal::HandWavedRun run = [] {
    imucal::HandWavedOptions o;
    o.samples = 60000;  // 10 min at 100 Hz
    o.mag_to_accel_deg = 3;
    return imucal::synthesize_hand_waved(o);
  }();
  return run;
}

void fit(benchmark::State& state, bool with_accel) {
  const auto& run = recording();
  imucal::MagFreeOptions o;
  o.field_uT = run.options.field_uT;
  int iterations = 0;
  for (auto _ : state) {
    auto r = imucal::fit_magnetometer_free(run.mag, with_accel ? std::span(run.accel) : std::span<const Eigen::Vector3d>(), o);
    if (!r || !r->usable()) {
      state.SkipWithError("fit failed");
      return;
    }
    iterations = r->iterations;
    benchmark::DoNotOptimize(r);
  }
  state.counters["samples"] = static_cast<double>(run.mag.size());
  state.counters["lm_iterations"] = iterations;
}

void BM_MagFreeFit(benchmark::State& state) { fit(state, false); }
void BM_MagFreeFitWithAccel(benchmark::State& state) { fit(state, true); }

void BM_MagFreeParseCsv(benchmark::State& state) {
  const auto& run = recording();
  std::string text = "t,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";
  char line[160];
  for (std::size_t i = 0; i < run.mag.size(); ++i) {
    const int n = std::snprintf(line, sizeof line, "%.2f,%.0f,%.0f,%.0f,%.4f,%.4f,%.4f\n", static_cast<double>(i) * 0.01,
                                run.mag[i].x(), run.mag[i].y(), run.mag[i].z(), run.accel[i].x(), run.accel[i].y(),
                                run.accel[i].z());
    text.append(line, static_cast<std::size_t>(n));
  }
  for (auto _ : state) {
    auto t = imucal::parse_mag_table(text, "bench.csv");
    if (!t) {
      state.SkipWithError("parse failed");
      return;
    }
    benchmark::DoNotOptimize(t);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(text.size()));
}

}  // namespace

BENCHMARK(BM_MagFreeFit)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MagFreeFitWithAccel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MagFreeParseCsv)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
