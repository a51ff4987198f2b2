// The 250 Hz reference stream over a real PTY to the virtual gimbal, the path of
// `gimbal-ctl -d /dev/pts/N@1000000 run …`: SerialPort → Session (receiver thread)
// → Controller on absolute deadlines. Reports tick latency p50/p99/max, late ticks
// and frame loss. The target is a 10-minute run:
//   build/bin/bench-control_loop --duration-s=600
// (default 10 s). Needs the virtual gimbal in the tree; otherwise it says so.

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <gimbal/control.hpp>
#include <gimbal/pty.hpp>
#include <gimbal/serial_port.hpp>
#include <gimbal/session.hpp>

#if __has_include(<gimbal/virtual_gimbal.hpp>)
#include <gimbal/virtual_gimbal.hpp>
#define BENCH_HAVE_SIM 1
#else
#define BENCH_HAVE_SIM 0
#endif

namespace {

double g_duration_s = 10.0;
int g_rt_priority = 20;

void BM_ReferenceStreamOverPty(benchmark::State& state) {
#if BENCH_HAVE_SIM
  using namespace gimbal;
  for (auto _ : state) {
    auto pty = Pty::open();
    if (!pty) {
      state.SkipWithError(("no PTY: " + pty.error().what()).c_str());
      return;
    }
    VirtualGimbal sim(VirtualGimbalOptions{});
    std::thread server([&] { (void)sim.serve((*pty)->master()); });
    SerialOptions so;
    so.baud = 1000000;
    auto port = SerialPort::open((*pty)->slave_path(), so);
    if (!port) {
      sim.stop();
      server.join();
      state.SkipWithError(port.error().what().c_str());
      return;
    }
    // The bench measures timing and loss, not the watchdog: a shared machine may
    // stall the process past the 100 ms default without the link being at fault.
    SessionOptions sopt;
    sopt.link_lost_ms = 2000;
    auto session = Session::connect(std::move(*port), sopt);
    if (!session) {
      sim.stop();
      server.join();
      state.SkipWithError(session.error().what().c_str());
      return;
    }
    (*session)->start_receiver();
    ControlOptions co;
    co.realtime_priority = g_rt_priority;
    RunSummary run;
    {
      Controller c(**session, co);
      const auto ticks = static_cast<std::int64_t>(g_duration_s * 250);
      // Rates that reverse every 2 s on both axes, as a calibration profile does.
      run = c.run([ticks](const TickInfo& t) -> std::optional<GimbalCommand> {
        if (t.tick >= ticks) return std::nullopt;
        const double sign = (t.tick / 500) % 2 == 0 ? 1.0 : -1.0;
        return GimbalCommand{ServoCommand::rate(sign * 100 * kDegToRad), ServoCommand::rate(-sign * 80 * kDegToRad)};
      });
    }
    const LinkHealth h = (*session)->health();
    const VirtualGimbalStats st = sim.stats();
    (*session)->close();
    sim.stop();
    server.join();
    state.counters["ticks"] = static_cast<double>(run.timing.ticks);
    state.counters["late_ticks"] = static_cast<double>(run.timing.late_ticks);
    state.counters["p50_ms"] = run.timing.p50_ms;
    state.counters["p99_ms"] = run.timing.p99_ms;
    state.counters["max_ms"] = run.timing.max_ms;
    state.counters["sched_fifo"] = run.realtime ? 1 : 0;
    state.counters["frames_good"] = static_cast<double>(h.decoder.good);
    state.counters["frames_lost"] =
        static_cast<double>(h.decoder.dropped + h.decoder.corrupt + st.frames_dropped_tx_buffer);
    // References the gimbal got, the safe stop's included (0.4 s = 100 more than ticks).
    state.counters["refs_received"] = static_cast<double>(st.references_received);
    state.counters["send_failures"] = static_cast<double>(run.timing.send_failures);
    state.counters["finished"] = run.reason == StopReason::finished ? 1 : 0;
    if (run.reason != StopReason::finished) state.SetLabel(std::string(to_string(run.reason)) + ": " + run.message);
  }
#else
  state.SkipWithError("built without the virtual gimbal");
#endif
}
BENCHMARK(BM_ReferenceStreamOverPty)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--duration-s=", 13) == 0) g_duration_s = std::atof(argv[i] + 13);
    else if (std::strncmp(argv[i], "--rt-priority=", 14) == 0) g_rt_priority = std::atoi(argv[i] + 14);
    else rest.push_back(argv[i]);
  }
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
