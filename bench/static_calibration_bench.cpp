// Static multi-position calibration on the real Xsens recording of imu_tk
// (51175 samples, 38 poses): detection with the automatic threshold (9 candidate
// accelerometer fits) + gyro fit. imu_tk's calibration step takes ≈ 0.5 s on one core.
//   build/bin/bench-static_calibration --benchmark_repetitions=9 --benchmark_report_aggregates_only=true
// The data folder comes from GIMBALCAL_SHARED_DATA_DIR (CMake cache); without it the
// benchmark reports an error and does nothing.

#include <benchmark/benchmark.h>

#include <filesystem>
#include <imucal/static_calibration.hpp>

namespace {

const std::filesystem::path kDir = std::filesystem::path(GIMBALCAL_SHARED_DATA_DIR) / "imu_tk-xsens";
constexpr double kImuTkSeconds = 0.5;

const imucal::ImuSeries* xsens() {
  static const auto series = imucal::read_imu_tables(kDir / "xsens_acc.mat", kDir / "xsens_gyro.mat");
  return series ? &*series : nullptr;
}

void run(benchmark::State& state, imucal::StaticCalibrationOptions o) {
  const imucal::ImuSeries* s = xsens();
  if (!s) {
    state.SkipWithError("no imu_tk-xsens data under GIMBALCAL_SHARED_DATA_DIR");
    return;
  }
  o.gravity_m_s2 = 9.81744;
  std::size_t poses = 0;
  for (auto _ : state) {
    auto r = imucal::calibrate_static(*s, o);
    if (!r || !r->summary.usable()) {
      state.SkipWithError("calibration failed");
      return;
    }
    poses = r->summary.poses.size();
    benchmark::DoNotOptimize(r);
  }
  state.counters["poses"] = static_cast<double>(poses);
  // Speed-up over imu_tk's 0.5 s, from the mean time per iteration.
  state.counters["x_vs_imu_tk"] =
      benchmark::Counter(kImuTkSeconds * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_StaticCalibration(benchmark::State& state) { run(state, {}); }
void BM_StaticCalibrationEstimatedBias(benchmark::State& state) {
  imucal::StaticCalibrationOptions o;
  o.gyro_bias = imucal::GyroBias::estimate;
  run(state, o);
}
void BM_StaticCalibrationImuTkSamples(benchmark::State& state) {
  imucal::StaticCalibrationOptions o;
  o.samples_per_pose = 100;
  run(state, o);
}
void BM_ReadXsensTables(benchmark::State& state) {
  for (auto _ : state) {
    auto s = imucal::read_imu_tables(kDir / "xsens_acc.mat", kDir / "xsens_gyro.mat");
    if (!s) {
      state.SkipWithError("no imu_tk-xsens data under GIMBALCAL_SHARED_DATA_DIR");
      return;
    }
    benchmark::DoNotOptimize(s);
  }
}

BENCHMARK(BM_StaticCalibration)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StaticCalibrationEstimatedBias)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StaticCalibrationImuTkSamples)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadXsensTables)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
