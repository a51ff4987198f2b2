// 30 minutes of simulated time through the in-process virtual gimbal, faster than
// real time: zero lost frames and samples, and memory that does not grow.
#include <gtest/gtest.h>

#include <iostream>

#include "gimbal/soak.hpp"

namespace {

TEST(Soak, ThirtySimulatedMinutesLoseNothingInConstantMemory) {
  const auto r = gimbal::testing::run_soak(30.0);
  std::cout << "soak: " << r.sim_s << " s simulated in " << r.wall_s << " s; " << r.samples_taken
            << " samples; RSS " << r.rss_1min_kb << " kB at 1 min, " << r.rss_end_kb << " kB at 30 min; VmHWM "
            << r.hwm_1min_kb << " / " << r.hwm_end_kb << " kB\n";
  EXPECT_EQ(r.reason, gimbal::StopReason::finished);
  EXPECT_GE(r.sim_s, 30 * 60.0);
  EXPECT_EQ(r.health.decoder.corrupt, 0u);
  EXPECT_EQ(r.health.decoder.dropped, 0u);
  EXPECT_EQ(r.health.assembler.servo_x_lost, 0u);
  EXPECT_EQ(r.health.assembler.imu_lost, 0u);
  EXPECT_EQ(r.health.assembler.unpaired_y, 0u);
  EXPECT_EQ(r.health.samples_discarded, 0u);
  EXPECT_EQ(r.seq_gaps, 0u);
  EXPECT_EQ(r.gimbal.frames_dropped_tx_buffer, 0u);
  EXPECT_EQ(r.gimbal.bytes_lost_link_full, 0u);
  EXPECT_EQ(r.samples_taken, r.health.assembler.samples);
  // Every servo tick the gimbal simulated became a sample, but the last ones inside the assembler's 6 ms horizon.
  EXPECT_GE(r.samples_taken + 3, r.gimbal.ticks);
  EXPECT_EQ(r.health.faults.telemetry_timeouts + r.health.faults.hangups, 0u);
  // Constant memory: what grows per sample would show as MBs over 450 000 samples.
  EXPECT_LT(r.rss_end_kb - r.rss_1min_kb, 2048) << "RSS grew";
  EXPECT_LT(r.hwm_end_kb - r.hwm_1min_kb, 2048) << "peak RSS grew";
}

}  // namespace
