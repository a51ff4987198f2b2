// The virtual gimbal in fast mode (FakeClock): CPU time per simulated minute,
// full telemetry at 1 Mbaud over a MemoryPipe, the host draining every second.
// Run: build/bin/bench-virtual_gimbal   (simulated_s_per_s = real-time factor)
#include <benchmark/benchmark.h>

#include <array>

#include <gimbal/clock.hpp>
#include <gimbal/frame_codec.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/virtual_gimbal.hpp>

namespace {

void BM_SimulatedMinute(benchmark::State& state) {
  const auto mode = static_cast<gimbal::TelemetryMode>(state.range(0));
  std::uint64_t frames = 0;
  for (auto _ : state) {
    gimbal::FakeClock clock;
    gimbal::VirtualGimbalOptions o;
    o.clock = &clock;
    o.telemetry = mode;
    gimbal::MemoryPipeOptions p;
    p.clock = &clock;
    auto pipe = gimbal::make_memory_pipe(p);
    gimbal::VirtualGimbal g(o);
    gimbal::FrameDecoder dec;
    std::array<std::uint8_t, 8192> buf{};
    for (int s = 0; s < 60; ++s) {
      if (!g.serve_for(*pipe.device, 1'000'000'000)) state.SkipWithError("serve failed");
      for (;;) {
        auto r = pipe.host->read(buf, clock.now_ns());
        if (!r || *r == 0) break;
        dec.feed(std::span<const std::uint8_t>(buf.data(), *r), [](const gimbal::FrameView&) {});
      }
    }
    frames += dec.stats().good;
  }
  state.counters["simulated_s_per_s"] =
      benchmark::Counter(60.0 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["frames"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_SimulatedMinute)
    ->Arg(static_cast<int>(gimbal::TelemetryMode::full))
    ->Arg(static_cast<int>(gimbal::TelemetryMode::reduced))
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
