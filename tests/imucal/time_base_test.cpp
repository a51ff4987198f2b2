// The time base: sample instants from exact stamps, receive stamps, lumps, gaps,
// duplicates, drift and a resumed log (time_base.hpp), and the reader's time rule.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <imucal/log_perturbation.hpp>
#include <imucal/run_log.hpp>
#include <imucal/time_base.hpp>

namespace imucal {
namespace {

constexpr double kRateHz = 250.0;

// A log of `n` rows at `rate_hz` (exact instants), an IMU index and a noisy gyro
// column, so that no two rows are copies of each other.
RunLog clock_log(std::size_t n, double rate_hz = kRateHz, bool index = true, std::uint64_t seed = 3) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 30.0);
  RunLog log;
  RunLog::Column t(n), idx(n), gx(n);
  for (std::size_t k = 0; k < n; ++k) {
    t[k] = static_cast<double>(k) / rate_hz;
    idx[k] = static_cast<double>((k + 7) % 65536);
    gx[k] = std::round(noise(rng));
  }
  log.set("t", std::move(t));
  if (index) log.set("imu_data_index", std::move(idx));
  log.set("gyr1_x", std::move(gx));
  log.set_meta("rate_hz", "250");
  return log;
}

// Largest |Δinstant − Δn/rate| between kept rows against the truth's own instants.
double worst_spacing_error(const TimeBase& tb, const RunLog::Column& truth) {
  double worst = 0;
  std::size_t first = tb.instant_s.size();
  for (std::size_t i = 0; i < tb.instant_s.size(); ++i) {
    if (std::isnan(tb.instant_s[i])) continue;
    if (first == tb.instant_s.size()) first = i;
    worst = std::max(worst, std::abs((tb.instant_s[i] - tb.instant_s[first]) - (truth[i] - truth[first])));
  }
  return worst;
}

TEST(TimeBase, ExactSampleInstantsPassThroughBitForBit) {
  const RunLog log = clock_log(5000);
  const auto tb = time_base(log);
  ASSERT_TRUE(tb) << tb.error().what();
  EXPECT_EQ(tb->source, TimeSource::sample_clock);
  for (std::size_t i = 0; i < log.rows(); ++i) ASSERT_EQ(tb->instant_s[i], log.at("t")[i]) << i;
  EXPECT_EQ(tb->gaps, 0u);
  EXPECT_EQ(tb->duplicates(), 0u);
  EXPECT_EQ(tb->segments.size(), 1u);
  EXPECT_NEAR(tb->rate_hz, kRateHz, 1e-6);
  EXPECT_NEAR(tb->drift_ppm, 0.0, 1e-3);
  EXPECT_EQ(tb->describe(), "time base: sample clock (t on a 250 Hz grid)");
}

TEST(TimeBase, ReceiveJitterIsFittedFromTheIndex) {
  const RunLog clean = clock_log(30000);  // 120 s
  PerturbOptions p;
  p.jitter_s = 0.2e-3;
  const RunLog log = perturb_log(clean, p);
  const auto tb = time_base(log);
  ASSERT_TRUE(tb) << tb.error().what();
  EXPECT_EQ(tb->source, TimeSource::index_fit);
  // The hull's slope error is about the jitter over the run's length: far below 1 µs.
  EXPECT_LT(worst_spacing_error(*tb, clean.at("t")), 1e-6);
  EXPECT_NEAR(tb->drift_ppm, 0.0, 2.0);
  // Half-normal latency of scale 0.2 ms: its robust spread is about 0.13 ms.
  EXPECT_GT(tb->jitter_s, 0.05e-3);
  EXPECT_LT(tb->jitter_s, 0.3e-3);
  EXPECT_NE(tb->describe().find("receive stamps"), std::string::npos) << tb->describe();
  EXPECT_NE(tb->describe().find("250 Hz grid from imu_data_index"), std::string::npos) << tb->describe();
}

TEST(TimeBase, PolledLumpsOfEqualStampsGetAUniformGrid) {
  const RunLog clean = clock_log(30000);
  PerturbOptions p;
  p.poll_hz = 20;
  for (bool index : {true, false}) {
    RunLog in = clean;
    PerturbOptions q = p;
    q.drop_index = !index;
    const RunLog log = perturb_log(in, q);
    // Lumps: many rows share nearly one stamp.
    std::size_t close = 0;
    for (std::size_t i = 1; i < log.rows(); ++i) close += log.at("t")[i] - log.at("t")[i - 1] < 1e-4;
    EXPECT_GT(close, log.rows() / 2);
    const auto tb = time_base(log);
    ASSERT_TRUE(tb) << tb.error().what();
    EXPECT_EQ(tb->source, index ? TimeSource::index_fit : TimeSource::row_fit);
    // The lumps' spread (tens of ms) over 120 s: a step error of a few ppm at most,
    // so the instants drift apart by well under a sample over the run.
    EXPECT_LT(worst_spacing_error(*tb, clean.at("t")), 0.5e-3) << index;
    EXPECT_NEAR(tb->drift_ppm, 0.0, 20.0) << index;
    EXPECT_EQ(tb->gaps, 0u);
  }
}

TEST(TimeBase, DroppedRowsAreGapsOnTheGrid) {
  const RunLog clean = clock_log(20000);
  PerturbOptions p;
  p.drop_fraction = 0.02;
  p.jitter_s = 1e-3;
  p.seed = 5;
  const RunLog log = perturb_log(clean, p);
  const auto tb = time_base(log);
  ASSERT_TRUE(tb) << tb.error().what();
  const std::size_t dropped = clean.rows() - log.rows();  // rows dropped at the ends are no gap
  EXPECT_LE(tb->missing, dropped);
  EXPECT_GE(tb->missing + 5, dropped);
  EXPECT_GT(tb->gaps, 300u);  // about 2 % of 20000, some adjacent
  // Each kept row's grid point is its original row number (the index says which).
  const auto& idx = log.at("imu_data_index");
  for (std::size_t i = 1; i < log.rows(); ++i) {
    double d = idx[i] - idx[i - 1];
    if (d < 0) d += 65536;
    ASSERT_EQ(tb->grid[i] - tb->grid[i - 1], static_cast<std::int64_t>(d)) << i;
  }
  EXPECT_NEAR(tb->rate_hz, kRateHz, 250 * 20e-6);
}

TEST(TimeBase, DuplicatedRowsAreDroppedAndCounted) {
  const RunLog clean = clock_log(10000);
  PerturbOptions p;
  p.duplicate_fraction = 0.01;
  p.seed = 9;
  const RunLog log = perturb_log(clean, p);
  const std::size_t copies = log.rows() - clean.rows();
  ASSERT_GT(copies, 50u);
  const auto tb = time_base(log);
  ASSERT_TRUE(tb) << tb.error().what();
  EXPECT_EQ(tb->duplicates(), copies);
  for (std::size_t r : tb->duplicate_rows) EXPECT_TRUE(std::isnan(tb->instant_s[r]));
  // With the copies gone the stamps are exact again: the instants are t itself.
  EXPECT_EQ(tb->source, TimeSource::sample_clock);
  EXPECT_EQ(tb->gaps, 0u);
  EXPECT_NE(tb->describe().find(std::to_string(copies) + " duplicated rows dropped"), std::string::npos);
}

TEST(TimeBase, StaleImuRowsAreNotDuplicates) {
  RunLog log = clock_log(2000);
  auto idx = log.at("imu_data_index");
  for (std::size_t i = 100; i < 2000; i += 100) idx[i] = idx[i - 1];  // no new IMU sample, new servo row
  log.set("imu_data_index", idx);
  const auto tb = time_base(log);
  ASSERT_TRUE(tb) << tb.error().what();
  EXPECT_EQ(tb->duplicates(), 0u);
  EXPECT_EQ(tb->gaps, 0u);
  EXPECT_EQ(tb->source, TimeSource::sample_clock);
}

TEST(TimeBase, ClockDriftIsReportedAgainstTheNominalRate) {
  // Rows 200 ppm faster than the rate_hz metadata says, stamped on receipt.
  const RunLog clean = clock_log(30000, kRateHz * (1 + 200e-6));
  PerturbOptions p;
  p.jitter_s = 0.2e-3;
  const auto tb = time_base(perturb_log(clean, p));
  ASSERT_TRUE(tb) << tb.error().what();
  EXPECT_NEAR(tb->drift_ppm, 200.0, 2.0);
  EXPECT_NEAR(tb->nominal_rate_hz, kRateHz, 0.0);
  EXPECT_NE(tb->describe().find("drift +200 ppm"), std::string::npos) << tb->describe();
}

TEST(TimeBase, AGapIsKeptAsAGapWithinOneSegment) {
  const RunLog clean = clock_log(30000);
  PerturbOptions p;
  p.gap_at_s = 50;
  p.gap_s = 2;
  p.jitter_s = 1e-3;
  const RunLog log = perturb_log(clean, p);
  const auto tb = time_base(log);
  ASSERT_TRUE(tb) << tb.error().what();
  EXPECT_EQ(tb->segments.size(), 1u);
  EXPECT_EQ(tb->gaps, 1u);
  EXPECT_EQ(tb->missing, 500u);
  // Rows were removed, so compare along the grid: instants n/250 s apart.
  double worst = 0;
  for (std::size_t i = 1; i < log.rows(); ++i)
    worst = std::max(worst, std::abs(tb->instant_s[i] - tb->instant_s[0] -
                                     static_cast<double>(tb->grid[i] - tb->grid[0]) / kRateHz));
  EXPECT_LT(worst, 5e-6);
  // The same without an index: regular stamps show the gap's length.
  PerturbOptions q = p;
  q.drop_index = true;
  q.jitter_s = 0.2e-3;
  const auto tb2 = time_base(perturb_log(clean, q));
  ASSERT_TRUE(tb2) << tb2.error().what();
  EXPECT_EQ(tb2->source, TimeSource::row_fit);
  EXPECT_EQ(tb2->missing, 500u);
}

TEST(TimeBase, AResumedLogIsFittedPerSegment) {
  // Two recordings appended: the index restarts and t jumps 7.3 s ahead.
  const RunLog a = clock_log(5000, kRateHz, true, 1), b = clock_log(5000, kRateHz, true, 2);
  RunLog log;
  for (const auto& name : a.column_names()) {
    RunLog::Column c = a.at(name);
    for (double v : b.at(name)) c.push_back(name == "t" ? v + 20.0 + 7.3 : v);
    log.set(name, std::move(c));
  }
  PerturbOptions p;
  p.jitter_s = 1e-3;
  const auto tb = time_base(perturb_log(log, p));
  ASSERT_TRUE(tb) << tb.error().what();
  ASSERT_EQ(tb->segments.size(), 2u);
  EXPECT_EQ(tb->segments[1].first_row, 5000u);
  for (const auto& s : tb->segments) EXPECT_NEAR(1.0 / s.step_s, kRateHz, 0.01);
  // The grids are far apart: no filter window spans the two.
  EXPECT_GT(tb->grid[5000] - tb->grid[4999], 1000);
  for (std::size_t i = 1; i < log.rows(); ++i) ASSERT_GT(tb->instant_s[i], tb->instant_s[i - 1]);
}

TEST(TimeBase, TheIndexWrapsAt65536) {
  RunLog log = clock_log(3000);
  auto idx = log.at("imu_data_index");
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<double>((65000 + i) % 65536);
  log.set("imu_data_index", idx);
  PerturbOptions p;
  p.jitter_s = 0.5e-3;
  const auto tb = time_base(perturb_log(log, p));
  ASSERT_TRUE(tb) << tb.error().what();
  EXPECT_EQ(tb->segments.size(), 1u);
  EXPECT_EQ(tb->gaps, 0u);
}

TEST(TimeBase, RefusesALogWithoutTime) {
  RunLog log;
  log.set("x_angle_meas", {1.0, 2.0});
  const auto tb = time_base(log);
  ASSERT_FALSE(tb);
  EXPECT_EQ(tb.error().message, "the log has no column 't'");
  RunLog same;
  same.set("t", {1.0, 1.0, 1.0});
  const auto tb2 = time_base(same);
  ASSERT_FALSE(tb2);
  EXPECT_EQ(tb2.error().message, "column 't' does not advance (every row has the same time)");
}

TEST(RunLogReader, AcceptsRepeatedTimeAndRefusesTimeGoingBack) {
  ReadLogOptions o;
  o.require_increasing_time = true;
  const auto ok = parse_run_log("t,a\n0,1\n0.004,2\n0.004,3\n0.0035,4\n0.012,5\n", "run.csv", o);
  ASSERT_TRUE(ok) << ok.error().what();
  EXPECT_EQ(ok->rows(), 5u);
  const auto bad = parse_run_log("t,a\n0,1\n0.004,2\n0.002,3\n", "run.csv", o);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().what(),
            "run.csv:4: column 1 (t): time goes back, got 0.002 s after 0.004 s on line 3 (t must not decrease; "
            "repeated stamps are fine)");
}

}  // namespace
}  // namespace imucal
