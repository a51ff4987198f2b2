// The soak as a figure: simulated minutes through the in-process virtual gimbal on
// one fake time (Session + Controller + the gimbal in one thread), the real-time
// factor, the samples, and the RSS at 1 minute and at the end.
// Run: build/bin/bench-soak            (30 simulated minutes)
//      build/bin/bench-soak --benchmark_filter=/5   (5 minutes)
#include <benchmark/benchmark.h>

#include "gimbal/soak.hpp"

namespace {

void BM_Soak(benchmark::State& state) {
  const double minutes = static_cast<double>(state.range(0));
  gimbal::testing::SoakReport r;
  for (auto _ : state) r = gimbal::testing::run_soak(minutes);
  state.counters["sim_minutes"] = r.sim_s / 60;
  state.counters["realtime_factor"] = r.sim_s / r.wall_s;
  state.counters["samples"] = static_cast<double>(r.samples_taken);
  state.counters["lost_frames"] = static_cast<double>(r.health.decoder.dropped + r.health.decoder.corrupt +
                                                      r.health.assembler.servo_x_lost + r.health.assembler.imu_lost +
                                                      r.gimbal.frames_dropped_tx_buffer);
  state.counters["rss_1min_kB"] = static_cast<double>(r.rss_1min_kb);
  state.counters["rss_end_kB"] = static_cast<double>(r.rss_end_kb);
  state.counters["hwm_1min_kB"] = static_cast<double>(r.hwm_1min_kb);
  state.counters["hwm_end_kB"] = static_cast<double>(r.hwm_end_kb);
}
BENCHMARK(BM_Soak)->Arg(30)->Arg(5)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
BENCHMARK_MAIN();
