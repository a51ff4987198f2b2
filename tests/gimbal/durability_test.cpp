// The library's reader on a log that tests/cli/gimbal_faults.sh produced by
// kill -9 of gimbal-ctl mid-run (or by a reconnect): it must read back, a partial
// last line skipped with a warning, t strictly increasing, the last t no earlier
// than GIMBAL_DURABILITY_MIN_T, and GIMBAL_DURABILITY_GAPS `# gap:` lines when set.
// Without GIMBAL_DURABILITY_LOG the test is skipped (it only runs from that script).
#include <imucal/run_log.hpp>

#include <gtest/gtest.h>

#include <cstdlib>
#include <iostream>
#include <string>

namespace {

TEST(Durability, ReadsBackAKilledRecording) {
  const char* path = std::getenv("GIMBAL_DURABILITY_LOG");
  if (!path || !*path) GTEST_SKIP() << "run by tests/cli/gimbal_faults.sh with GIMBAL_DURABILITY_LOG set";
  imucal::ReadLogReport report;
  auto log = imucal::read_run_log(path, {}, &report);
  ASSERT_TRUE(log) << log.error().what();
  for (const auto& w : report.warnings) std::cout << "reader: " << w << "\n";
  ASSERT_GT(log->rows(), 0u);
  const auto& t = log->at("t");
  for (std::size_t i = 1; i < t.size(); ++i) ASSERT_GT(t[i], t[i - 1]) << "row " << i;
  std::cout << "read back " << log->rows() << " rows, last t " << t.back() << " s, " << log->row_comments.size()
            << " comment lines between rows\n";
  if (const char* min_t = std::getenv("GIMBAL_DURABILITY_MIN_T")) {
    EXPECT_GE(t.back(), std::strtod(min_t, nullptr)) << "more than the flush interval was lost";
  }
  if (const char* gaps = std::getenv("GIMBAL_DURABILITY_GAPS")) {
    std::size_t n = 0;
    for (const auto& c : log->row_comments) n += c.key == "gap";
    EXPECT_EQ(n, std::strtoul(gaps, nullptr, 10));
  }
}

}  // namespace
