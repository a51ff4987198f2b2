// Full calibration fit: 4 sensors, affine, τ, lever arms, base tilt and standard
// deviations, on synthetic 250 Hz logs of 30 s … 600 s (generated once, not timed;
// 0.15° once-per-revolution encoder errors). BM_FitAffine is the default fit, with the
// automatic encoder self-calibration; BM_FitNoSelfCal turns it off, BM_FitK3 forces K = 3.
//   build/bin/bench-fit --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// The whole process from CSV (parse included): bench/fit_process.sh.

#include <benchmark/benchmark.h>

#include <map>

#include <imucal/fit.hpp>
#include <imucal/synthetic.hpp>

namespace {

const imucal::RunLog& log_of(int seconds) {
  static std::map<int, imucal::RunLog> cache;
  auto it = cache.find(seconds);
  if (it == cache.end()) {
    imucal::SyntheticOptions o;
    o.seed = 3;
    o.sensors = imucal::default_imu_truth(3);
    o.sensors.erase("comp");
    for (auto& [n, s] : o.sensors) s.time_offset_s = 3e-3;
    o.schedule = imucal::multi_rate_schedule(seconds);
    o.encoder_x = imucal::realistic_encoder(0.15, 0.3);
    o.encoder_y = imucal::realistic_encoder(0.15, 1.7);
    it = cache.emplace(seconds, imucal::generate_synthetic_run(o).log).first;
  }
  return it->second;
}

void run(benchmark::State& state, const imucal::FitOptions& o) {
  const imucal::RunLog& log = log_of(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    auto r = imucal::fit_calibration(log, o);
    if (!r || !r->summary.usable()) state.SkipWithError("fit failed");
    benchmark::DoNotOptimize(r);
  }
  state.counters["rows"] = static_cast<double>(log.rows());
  state.counters["us_per_row"] = benchmark::Counter(static_cast<double>(log.rows()) * 1e-6,
                                                    benchmark::Counter::kIsIterationInvariantRate |
                                                        benchmark::Counter::kInvert);
}

void BM_FitAffine(benchmark::State& state) { run(state, imucal::FitOptions{}); }
void BM_FitNoSelfCal(benchmark::State& state) {
  imucal::FitOptions o;
  o.encoder_harmonics = 0;
  run(state, o);
}
void BM_FitK3(benchmark::State& state) {
  imucal::FitOptions o;
  o.encoder_harmonics = 3;
  run(state, o);
}
void BM_FitAffineNoStddev(benchmark::State& state) {
  imucal::FitOptions o;
  o.compute_stddev = false;
  run(state, o);
}
void BM_FitAffineHuber(benchmark::State& state) {
  imucal::FitOptions o;
  o.loss = imucal::RobustLoss::huber;
  run(state, o);
}
void BM_FitSeed1(benchmark::State& state) {
  imucal::FitOptions o;
  o.model = imucal::FitModel::seed1;
  run(state, o);
}

}  // namespace

BENCHMARK(BM_FitAffine)->Arg(30)->Arg(60)->Arg(120)->Arg(300)->Arg(600)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitNoSelfCal)->Arg(60)->Arg(600)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitK3)->Arg(60)->Arg(600)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitAffineNoStddev)->Arg(60)->Arg(600)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitAffineHuber)->Arg(60)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitSeed1)->Arg(60)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
