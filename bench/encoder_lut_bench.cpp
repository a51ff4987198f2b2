// Both encoder-table estimators on a 10-minute constant-rate run (60 deg/s, 250 Hz,
// 150 000 samples, 100 revolutions), the length docs/encoder-compensation.md
// recommends. Run: build/bin/bench-encoder_lut --benchmark_repetitions=5
// --benchmark_report_aggregates_only=true (medians in the report).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <imucal/encoder.hpp>
#include <imucal/encoder_lut.hpp>
#include <random>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Run {
  std::vector<double> t_s, angle_deg;
};

const Run& ten_minute_run() {
  static const Run run = [] {
    imucal::EncoderModel enc;
    enc.harmonics = {{1, 1.4 * kPi / 180, 0.3}, {2, 0.5 * kPi / 180, 1.1}, {3, 0.2 * kPi / 180, -2.0}};
    enc.noise_rms_rad = 0.06 * kPi / 180;
    std::mt19937_64 rng(7);
    Run r;
    const double rate_hz = 250, rate_deg_s = 60;
    for (int i = 0; i < 600 * 250; ++i) {
      const double t = i / rate_hz;
      const double theta_deg = rate_deg_s * t - 0.35 * std::cos(2 * kPi * 0.41 * t);
      r.t_s.push_back(t);
      r.angle_deg.push_back(enc.read_counts(theta_deg * kPi / 180, &rng) * 360.0 / 4096);
    }
    return r;
  }();
  return run;
}

void BM_EstimateLutSeed(benchmark::State& state) {
  const Run& run = ten_minute_run();
  for (auto _ : state) {
    auto est = imucal::estimate_lut_seed(run.t_s, run.angle_deg);
    if (!est) state.SkipWithError(est.error().what().c_str());
    benchmark::DoNotOptimize(est);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(run.t_s.size()));
}
BENCHMARK(BM_EstimateLutSeed)->Unit(benchmark::kMillisecond);

void BM_EstimateLutFourier(benchmark::State& state) {
  const Run& run = ten_minute_run();
  imucal::EncoderLutOptions o;
  o.harmonics = static_cast<int>(state.range(0));
  int iterations = 0;
  for (auto _ : state) {
    auto est = imucal::estimate_lut_fourier(run.t_s, run.angle_deg, o);
    if (!est) state.SkipWithError(est.error().what().c_str());
    else iterations = est->iterations;
    benchmark::DoNotOptimize(est);
  }
  state.counters["irls_iterations"] = iterations;
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(run.t_s.size()));
}
BENCHMARK(BM_EstimateLutFourier)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond);

void BM_ApplyLutToAngles(benchmark::State& state) {
  const Run& run = ten_minute_run();
  const auto est = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
  std::vector<double> col;
  for (auto _ : state) {
    col = run.angle_deg;
    imucal::apply_lut_to_angles(col, est->lut);
    benchmark::DoNotOptimize(col.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(run.t_s.size()));
}
BENCHMARK(BM_ApplyLutToAngles)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
