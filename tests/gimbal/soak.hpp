#pragma once
// The long run: a Session and Controller driving the in-process virtual gimbal for
// `minutes` of simulated time on one fake time (cosim_rig.hpp), as fast as the CPU
// allows, with every sample taken and counted. Shared by the slow soak test and
// bench-soak (which prints the figures).

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <string>

#include <gimbal/control.hpp>

#include "cosim_rig.hpp"

namespace gimbal::testing {

// VmRSS / VmHWM of this process [kB] (0 when /proc is not there).
inline long proc_status_kb(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string k = std::string(key) + ":";
  while (std::getline(in, line))
    if (line.rfind(k, 0) == 0) return std::stol(line.substr(k.size()));
  return 0;
}

struct SoakReport {
  double sim_s = 0, wall_s = 0;
  std::uint64_t samples_taken = 0;
  std::uint64_t ticks_sent = 0;
  LinkHealth health;
  VirtualGimbalStats gimbal;
  StopReason reason = StopReason::finished;
  long rss_1min_kb = 0, hwm_1min_kb = 0, rss_end_kb = 0, hwm_end_kb = 0;
  std::uint64_t seq_gaps = 0;  // gaps in servo X sample_seq across the taken samples
};

inline SoakReport run_soak(double minutes) {
  SoakReport out;
  CoSimRig rig;
  SessionOptions so;
  auto session = rig.connect(so);
  if (!session) return out;
  Session& s = **session;
  Controller c(s);
  const auto ticks = static_cast<std::int64_t>(std::llround(minutes * 60 * 250));
  std::vector<TelemetrySample> batch;
  std::optional<std::uint16_t> last_seq;
  const auto wall0 = std::chrono::steady_clock::now();
  auto take = [&] {
    batch.clear();
    s.take_samples(batch);
    for (const auto& b : batch) {
      if (last_seq && static_cast<std::uint16_t>(*last_seq + 1) != b.x.sample_seq) ++out.seq_gaps;
      last_seq = b.x.sample_seq;
    }
    out.samples_taken += batch.size();
  };
  const RunSummary run = c.run([&](const TickInfo& t) -> std::optional<GimbalCommand> {
    take();
    if (t.tick == 60 * 250) {
      out.rss_1min_kb = proc_status_kb("VmRSS");
      out.hwm_1min_kb = proc_status_kb("VmHWM");
    }
    if (t.tick >= ticks) return std::nullopt;
    // Both axes back and forth: ±90 °/s on x, ±45 °/s on y, reversing every 10 s / 7 s.
    const double x = (t.tick / 2500) % 2 ? -1.0 : 1.0, y = (t.tick / 1750) % 2 ? -1.0 : 1.0;
    return GimbalCommand{ServoCommand::rate(x * std::numbers::pi / 2), ServoCommand::rate(y * std::numbers::pi / 4)};
  });
  s.wait_until(s.clock().now_ns() + 20'000'000);  // the last samples past the assembler's horizon
  take();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  out.reason = run.reason;
  out.ticks_sent = run.timing.ticks;
  out.sim_s = static_cast<double>(s.clock().now_ns()) * 1e-9;
  out.health = s.health();
  out.gimbal = rig.gimbal->stats();
  out.rss_end_kb = proc_status_kb("VmRSS");
  out.hwm_end_kb = proc_status_kb("VmHWM");
  return out;
}

}  // namespace gimbal::testing
