#include <imucal/run_log.hpp>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>

#include "temp_files.hpp"

namespace imucal {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using test::read_file;
using test::temp_path;

RunLog parse_ok(std::string_view text, ReadLogReport* report = nullptr,
                ReadLogOptions options = {}) {
  auto log = parse_run_log(text, "run.csv", options, report);
  EXPECT_TRUE(log.has_value()) << (log ? "" : log.error().what());
  return log ? std::move(*log) : RunLog{};
}

Error parse_err(std::string_view text) {
  auto log = parse_run_log(text, "run.csv");
  EXPECT_FALSE(log.has_value());
  return log ? Error{} : log.error();
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::bit_cast<std::uint64_t>(a[i]) != std::bit_cast<std::uint64_t>(b[i])) return false;
  return true;
}

// ------------------------------------------------------------------ RunLog

TEST(RunLog, StandardColumnsFollowLogFormatOrder) {
  const auto cols = standard_columns();
  ASSERT_EQ(cols.size(), 38u);
  EXPECT_EQ(cols[0], "t");
  EXPECT_EQ(cols[1], "x_control_mode");
  EXPECT_EQ(cols[7], "x_pwm");
  EXPECT_EQ(cols[8], "y_control_mode");
  EXPECT_EQ(cols[14], "y_pwm");
  EXPECT_EQ(cols[15], "acc1_x");
  EXPECT_EQ(cols[27], "comp_x");
  EXPECT_EQ(cols[30], "imu_data_index");
  EXPECT_EQ(cols[37], "diff_p");
}

TEST(RunLog, SetAndAppendKeepColumnsAligned) {
  RunLog log;
  log.set("t", {0.0, 0.004});
  log.set("gyr1_x", {1, 2});
  EXPECT_EQ(log.rows(), 2u);
  EXPECT_THROW(log.set("gyr1_y", {1, 2, 3}), std::invalid_argument);
  log.set("t", {0.5, 0.6});  // replacing keeps the length rule
  EXPECT_EQ(log.at("t")[0], 0.5);
  const double row[] = {1.0, 3.0};
  log.append_row(row);
  EXPECT_EQ(log.rows(), 3u);
  EXPECT_EQ(log.at("gyr1_x")[2], 3.0);
  const double short_row[] = {1.0};
  EXPECT_THROW(log.append_row(short_row), std::invalid_argument);
  EXPECT_THROW((void)log.at("nope"), std::out_of_range);
  EXPECT_EQ(log.find("nope"), nullptr);
  EXPECT_THROW(log.set("a,b", {1, 2, 3}), std::invalid_argument);
  EXPECT_THROW(log.set("", {1, 2, 3}), std::invalid_argument);
}

TEST(RunLog, SensorPresentOnlyWithAllThreeColumns) {
  RunLog log;
  log.set("acc1_x", {1});
  log.set("acc1_y", {1});
  EXPECT_FALSE(log.has_sensor("acc1"));
  log.set("acc1_z", {1});
  log.set("gyr2_x", {1});
  log.set("gyr2_y", {1});
  log.set("gyr2_z", {1});
  EXPECT_TRUE(log.has_sensor("acc1"));
  EXPECT_FALSE(log.has_sensor("bogus"));
  EXPECT_THAT(log.sensors(), ElementsAre("acc1", "gyr2"));
}

TEST(RunLog, MetaReturnsFirstValueAndSetMetaReplaces) {
  RunLog log;
  EXPECT_EQ(log.meta("rate_hz"), "");
  log.set_meta("rate_hz", "250");
  log.set_meta("note", "a");
  log.set_meta("rate_hz", "100");
  ASSERT_EQ(log.metadata.size(), 2u);
  EXPECT_EQ(log.meta("rate_hz"), "100");
}

TEST(UnwrapDeg, RemovesWholeTurnsAndSkipsNaN) {
  std::vector<double> a = {350, 355, 359, 3, 8, kNaN, 12, 358, 2};
  unwrap_deg(a);
  EXPECT_EQ(a[3], 363);
  EXPECT_EQ(a[4], 368);
  EXPECT_TRUE(std::isnan(a[5]));
  EXPECT_EQ(a[6], 372);
  EXPECT_EQ(a[7], 358);  // back down by 14°: a reversal, then the wrap again
  EXPECT_EQ(a[8], 362);
  std::vector<double> half = {0, 180, 0};  // exactly 180° is not a wrap
  unwrap_deg(half);
  EXPECT_THAT(half, ElementsAre(0, 180, 0));
}

TEST(UnwrapDeg, KeepsStepsOfAFullTurnOrMoreAndIsIdempotent) {
  // Already unwrapped, with a 2.5-turn jump across a gap: not wrapped data, kept.
  std::vector<double> a = {10, 20, 920, 930, 1e75, 5};
  unwrap_deg(a);
  EXPECT_THAT(a, ElementsAre(10, 20, 920, 930, 1e75, 5));
  std::vector<double> w = {350, 10, 30, 350, 200, 100};
  unwrap_deg(w);
  EXPECT_THAT(w, ElementsAre(350, 370, 390, 350, 200, 100));
  std::vector<double> again = w;
  unwrap_deg(again);
  EXPECT_EQ(again, w);
}

// ------------------------------------------------------------------ reader

TEST(ParseRunLog, ReadsMetadataHeaderAndRows) {
  ReadLogReport report;
  const RunLog log = parse_ok(
      "# format: gimbal-log/1\n"
      "# rate_hz: 250\n"
      "# a plain comment without a key\n"
      "#note:  spaces around  \n"
      "t,gyr1_x,gyr1_y,gyr1_z\n"
      "0,1,2,3\n"
      "0.004,-4,5.5,1e3\n",
      &report);
  EXPECT_EQ(log.rows(), 2u);
  EXPECT_THAT(log.column_names(), ElementsAre("t", "gyr1_x", "gyr1_y", "gyr1_z"));
  ASSERT_EQ(log.metadata.size(), 3u);
  EXPECT_EQ(log.metadata[0], (std::pair<std::string, std::string>{"format", "gimbal-log/1"}));
  EXPECT_EQ(log.meta("rate_hz"), "250");
  EXPECT_EQ(log.meta("note"), "spaces around");
  EXPECT_THAT(log.at("gyr1_z"), ElementsAre(3, 1000));
  EXPECT_THAT(log.at("t"), ElementsAre(0, 0.004));
  EXPECT_EQ(report.lines_read, 7u);
  EXPECT_TRUE(report.warnings.empty());
  EXPECT_TRUE(log.has_sensor("gyr1"));
}

TEST(ParseRunLog, AcceptsAnyColumnOrderAndKeepsUnknownColumns) {
  const RunLog log = parse_ok("my_extra,y_angle_meas,t\n7,10,0\n8,11,0.004\n");
  EXPECT_THAT(log.column_names(), ElementsAre("my_extra", "y_angle_meas", "t"));
  EXPECT_THAT(log.at("my_extra"), ElementsAre(7, 8));
  EXPECT_THAT(log.at("t"), ElementsAre(0, 0.004));
}

TEST(ParseRunLog, EmptyFieldIsNaN) {
  const RunLog log = parse_ok("t,a,b\n0,,1\n1,2,\n2, ,3\n");
  EXPECT_TRUE(std::isnan(log.at("a")[0]));
  EXPECT_TRUE(std::isnan(log.at("b")[1]));
  EXPECT_TRUE(std::isnan(log.at("a")[2]));
  EXPECT_EQ(log.at("b")[2], 3);
}

TEST(ParseRunLog, AcceptsCrlfAndBlanksAroundFields) {
  const RunLog log = parse_ok("# rate_hz: 250\r\n t , a \r\n0 , 1.5 \r\n\r\n 1,\t-2\t\r\n");
  EXPECT_THAT(log.column_names(), ElementsAre("t", "a"));
  EXPECT_THAT(log.at("a"), ElementsAre(1.5, -2));
  EXPECT_EQ(log.meta("rate_hz"), "250");
}

TEST(ParseRunLog, AcceptsLeadingPlusAndUtf8Bom) {
  const RunLog log = parse_ok("\xEF\xBB\xBFt,a\n0,+2.5\n");
  EXPECT_THAT(log.column_names(), ElementsAre("t", "a"));
  EXPECT_EQ(log.at("a")[0], 2.5);
}

TEST(ParseRunLog, UnwrapsAnglesWrappedToZero360) {
  const RunLog log =
      parse_ok("t,x_angle_meas,x_angle_ref\n0,358,358\n1,359.5,359.5\n2,0.5,0.5\n3,2,2\n");
  EXPECT_THAT(log.at("x_angle_meas"), ElementsAre(358, 359.5, 360.5, 362));
  EXPECT_THAT(log.at("x_angle_ref"), ElementsAre(358, 359.5, 0.5, 2));  // references stay as sent
}

TEST(ParseRunLog, UnwrapsAnglesWrappedToPlusMinus180) {
  const RunLog log = parse_ok("t,y_angle_meas\n0,178\n1,179.5\n2,-179.5\n3,-178\n4,179\n");
  EXPECT_THAT(log.at("y_angle_meas"), ElementsAre(178, 179.5, 180.5, 182, 179));
}

TEST(ParseRunLog, UnwrapsSeveralRevolutionsInBothDirections) {
  // 3.5 turns forward at 7°/sample then 2 turns back, written wrapped to [0, 360).
  std::string text = "t,x_angle_meas\n";
  std::vector<double> truth;
  double a = 10;
  for (int i = 0; i < 180 + 103; ++i) {
    truth.push_back(a);
    text += std::to_string(i) + "," + std::to_string(std::fmod(a, 360.0)) + "\n";
    a += i < 180 ? 7.0 : -7.0;
  }
  const RunLog log = parse_ok(text);
  const auto& got = log.at("x_angle_meas");
  ASSERT_EQ(got.size(), truth.size());
  double max_err = 0;
  for (std::size_t i = 0; i < got.size(); ++i) max_err = std::max(max_err, std::abs(got[i] - truth[i]));
  // std::to_string prints 6 decimals: that is all the error the unwrap may add.
  EXPECT_LT(max_err, 1e-6);
  EXPECT_GT(*std::max_element(got.begin(), got.end()), 3.4 * 360);
}

TEST(ParseRunLog, UnwrapCanBeTurnedOff) {
  ReadLogOptions o;
  o.unwrap_angles = false;
  const RunLog log = parse_ok("t,x_angle_meas\n0,359\n1,1\n", nullptr, o);
  EXPECT_THAT(log.at("x_angle_meas"), ElementsAre(359, 1));
}

TEST(ParseRunLog, KeepsKeyValueCommentsBetweenRowsWithTheirPosition) {
  const RunLog log = parse_ok(
      "# rate_hz: 250\nt,a\n# start: now\n0,1\n1,2\n# gap: 0.5 s after reconnect\n# just text\n"
      "2,3\n# end: done\n");
  ASSERT_EQ(log.rows(), 3u);
  ASSERT_EQ(log.row_comments.size(), 3u);
  EXPECT_EQ(log.row_comments[0].row, 0u);
  EXPECT_EQ(log.row_comments[0].key, "start");
  EXPECT_EQ(log.row_comments[1].row, 2u);
  EXPECT_EQ(log.row_comments[1].key, "gap");
  EXPECT_EQ(log.row_comments[1].value, "0.5 s after reconnect");
  EXPECT_EQ(log.row_comments[2].row, 3u);
  EXPECT_EQ(log.metadata.size(), 1u);
}

TEST(ParseRunLog, RecordingEndFromOurWritersFinalStopLine) {
  const std::string head = "# format: gimbal-log/1\n# writer: libgimbal 0.1.0\nt,a\n0,1\n1,2\n";
  EXPECT_EQ(parse_ok(head + "# stop: finished\n").recording_end, RecordingEnd::complete);
  // Killed mid-run: no stop line, or one that is not after the last row.
  EXPECT_EQ(parse_ok(head).recording_end, RecordingEnd::interrupted);
  EXPECT_EQ(parse_ok(head + "# stop: finished\n2,3\n").recording_end, RecordingEnd::interrupted);
  EXPECT_EQ(parse_ok(head + "# fault: link_lost: x\n").recording_end, RecordingEnd::interrupted);
  // Other writers promise no stop line: nothing to conclude.
  EXPECT_EQ(parse_ok("# format: gimbal-log/1\n# writer: other 2\nt,a\n0,1\n").recording_end, RecordingEnd::unknown);
  EXPECT_EQ(parse_ok("# format: gimbal-log/1\nt,a\n0,1\n").recording_end, RecordingEnd::unknown);
  EXPECT_EQ(to_string(RecordingEnd::interrupted), "interrupted");
}

TEST(ParseRunLog, HeaderOnlyGivesZeroRows) {
  const RunLog log = parse_ok("t,a\n");
  EXPECT_EQ(log.rows(), 0u);
  EXPECT_EQ(log.columns(), 2u);
}

TEST(ParseRunLog, BadNumberNamesFileLineColumnIndexAndName) {
  const Error e = parse_err("# format: gimbal-log/1\nt,a,b,c,x_angle_meas\n0,1,2,3,4\n0,1,2,3,abc\n1,1,1,1,1\n");
  EXPECT_EQ(e.code, Errc::parse_error);
  EXPECT_EQ(e.file, "run.csv");
  EXPECT_EQ(e.line, 4u);
  EXPECT_EQ(e.what(), "run.csv:4: column 5 (x_angle_meas): expected a number, got \"abc\"");
}

TEST(ParseRunLog, NanOrInfTextIsAnError) {
  for (const char* bad : {"nan", "NaN", "inf", "-Infinity"}) {
    // In a standard column; an unknown column holding text is dropped (ForeignCsv tests).
    const Error e = parse_err(std::string("t,acc1_x\n0,1\n1,") + bad + "\n2,2\n");
    EXPECT_EQ(e.code, Errc::parse_error);
    EXPECT_EQ(e.line, 3u);
    EXPECT_THAT(e.message, HasSubstr("column 2 (acc1_x): NaN/Inf not allowed"));
    EXPECT_THAT(e.message, HasSubstr("leave the field empty"));
  }
}

TEST(ParseRunLog, NumberWithTrailingGarbageIsAnError) {
  EXPECT_EQ(parse_err("t,gyr1_x\n0,1.5x\n1,1\n").what(),
            "run.csv:2: column 2 (gyr1_x): expected a number, got \"1.5x\"");
  EXPECT_EQ(parse_err("t,gyr1_x\n0,1 5\n1,1\n").what(),
            "run.csv:2: column 2 (gyr1_x): expected a number, got \"1 5\"");
  EXPECT_THAT(parse_err("t,gyr1_x\n0,1e999\n1,1\n").message, HasSubstr("out of range"));
}

TEST(ParseRunLog, WrongFieldCountInMiddleRowIsAnError) {
  Error e = parse_err("t,a,b\n0,1,2\n1,2\n2,3,4\n");
  EXPECT_EQ(e.what(), "run.csv:3: expected 3 fields, got 2");
  e = parse_err("t,a,b\n0,1,2,3,4\n1,2,3\n");
  EXPECT_EQ(e.what(), "run.csv:2: expected 3 fields, got 5");
}

TEST(ParseRunLog, LongLastLineIsAnErrorNotATruncation) {
  EXPECT_EQ(parse_err("t,a\n0,1\n1,2,3\n").what(), "run.csv:3: expected 2 fields, got 3");
}

TEST(ParseRunLog, DuplicateColumnIsAnError) {
  const Error e = parse_err("# x: y\nt,a,t\n0,1,2\n");
  EXPECT_EQ(e.code, Errc::parse_error);
  EXPECT_EQ(e.what(), "run.csv:2: column 3 (t): duplicate column name (also column 1)");
}

TEST(ParseRunLog, EmptyFileOrNoHeaderIsAnError) {
  EXPECT_EQ(parse_err("").what(), "run.csv: empty file (expected a header line)");
  EXPECT_EQ(parse_err(" \r\n\n").code, Errc::parse_error);
  EXPECT_EQ(parse_err("# format: gimbal-log/1\n# only: comments\n").what(),
            "run.csv: no header line (only comments)");
  const Error e = parse_err("0.0,1,2\n0.004,1,2\n");
  EXPECT_EQ(e.line, 1u);
  EXPECT_THAT(e.message, HasSubstr("expected a header line of column names"));
  // A column without a name is dropped (with a warning), not an error.
  ReadLogReport report;
  const RunLog log = parse_ok("t,,a\n0,1,2\n", &report);
  EXPECT_EQ(log.column_names(), (std::vector<std::string>{"t", "a"}));
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_THAT(report.warnings[0], HasSubstr("column 2 (no name)"));
}

TEST(ParseRunLog, TruncatedLastLineIsSkippedWithWarning) {
  ReadLogReport report;
  RunLog log = parse_ok("t,a,b\n0,1,2\n1,2,3\n2,3", &report);
  EXPECT_EQ(log.rows(), 2u);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_EQ(report.warnings[0], "run.csv:4: truncated last line skipped (2 of 3 fields)");

  // Fewer fields but with its line end (and trailing blank lines): still the last line.
  log = parse_ok("t,a,b\n0,1,2\n1,2\n\n", &report);
  EXPECT_EQ(log.rows(), 1u);
  EXPECT_EQ(report.warnings.size(), 1u);

  // The file ends inside a number: "1e" cannot be parsed.
  log = parse_ok("t,a,b\n0,1,2\n1,2,1e", &report);
  EXPECT_EQ(log.rows(), 1u);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_THAT(report.warnings[0], HasSubstr("run.csv:3: truncated last line skipped (no line end"));
  EXPECT_THAT(log.at("b"), ElementsAre(2));
}

TEST(ParseRunLog, LastLineWithoutLineEndIsKeptWithWarningWhenItParses) {
  ReadLogReport report;
  const RunLog log = parse_ok("t,a\n0,1\n1,2", &report);
  EXPECT_EQ(log.rows(), 2u);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_THAT(report.warnings[0], HasSubstr("run.csv:3: no line end"));
}

TEST(ParseRunLog, BadNumberOnLastLineWithLineEndIsAnError) {
  EXPECT_EQ(parse_err("t,acc1_x\n0,1\n1,x\n").what(), "run.csv:3: column 2 (acc1_x): expected a number, got \"x\"");
}

TEST(ReadRunLog, MissingFileIsAnIoErrorNamingIt) {
  auto log = read_run_log(temp_path("does_not_exist.csv"));
  ASSERT_FALSE(log);
  EXPECT_EQ(log.error().code, Errc::io_error);
  EXPECT_THAT(log.error().what(), HasSubstr("does_not_exist.csv"));
}

TEST(ReadRunLog, SampleFileFromTestData) {
  ReadLogReport report;
  auto log = read_run_log(std::filesystem::path(GIMBALCAL_TEST_DATA_DIR) / "sample_run.csv", {}, &report);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(log->meta("format"), "gimbal-log/1");
  EXPECT_EQ(log->meta("rate_hz"), "250");
  EXPECT_EQ(log->rows(), 20u);
  EXPECT_TRUE(report.warnings.empty());
  EXPECT_THAT(log->sensors(), ElementsAre("acc1", "acc2", "gyr1", "gyr2", "comp"));
  // x_angle_meas is wrapped in the file (359.x → 0.x); unwrapped it rises steadily.
  const auto& x = log->at("x_angle_meas");
  for (std::size_t i = 1; i < x.size(); ++i) EXPECT_GT(x[i], x[i - 1]) << "row " << i;
  EXPECT_GT(x.back(), 360.0);
  EXPECT_TRUE(std::isnan(log->at("x_current")[3]));  // an empty field in the sample
}

// ------------------------------------------------------------------ writer

TEST(FormatRunLog, WritesFormatFirstStandardOrderShortestNumbers) {
  RunLog log;
  log.set("zeta", {1.5, kNaN});
  log.set("gyr1_x", {-3, 12});
  log.set("t", {0, 0.004});
  log.set("alpha", {1e-5, 0.1});
  log.metadata = {{"rate_hz", "250"}, {"format", "something-old/0"}, {"note", ""}};
  EXPECT_EQ(format_run_log(log),
            "# format: gimbal-log/1\n"
            "# rate_hz: 250\n"
            "# note:\n"
            "t,gyr1_x,zeta,alpha\n"
            "0,-3,1.5,1e-05\n"
            "0.004,12,,0.1\n");
}

// Binary-float noise of the recorder's arithmetic (t_device - t0, lsb/340 + 36.53,
// ticks·2π/4096·180/π) is not written: each column at its resolution.
TEST(FormatRunLog, WritesEachColumnAtItsResolution) {
  RunLog log;
  log.set("t", {0.0040000000000000036, 1.0000104999, 2.5e-7});
  log.set("temp_mpu6050", {25.330000000000002, 30.647647058823528, -0.004});
  log.set("x_angle_meas", {123.48632812500001, 347.763671875, 41.099999999999994});
  log.set("x_w_meas", {10.123456, -0.0004, 90.00000000000001});
  log.set("abs_p", {101325, 100000, 99999.994});
  log.set("gyr1_x", {100000, -3, 12.5});               // counts: kept, integers in full
  log.set("imu_data_index", {1e6, 1, 2});
  log.set("custom", {0.30000000000000004, 1e-5, 1e22});  // unknown: bit-exact
  EXPECT_EQ(format_run_log(log),
            "# format: gimbal-log/1\n"
            "t,x_w_meas,x_angle_meas,gyr1_x,imu_data_index,temp_mpu6050,abs_p,custom\n"
            "0.004,10.123,123.486328125,100000,1000000,25.33,101325,0.30000000000000004\n"
            "1.00001,0,347.763671875,-3,1,30.65,100000,1e-05\n"
            "0,90,41.1,12.5,2,0,99999.99,1e+22\n");
  // What the writer writes is what round_for_log() says a reader gets back.
  ReadLogOptions raw;
  raw.unwrap_angles = false;
  const RunLog back = parse_ok(format_run_log(log), nullptr, raw);
  for (const auto& name : log.column_names())
    for (std::size_t r = 0; r < log.rows(); ++r)
      EXPECT_EQ(std::bit_cast<std::uint64_t>(back.at(name)[r]),
                std::bit_cast<std::uint64_t>(round_for_log(name, log.at(name)[r])))
          << name << " row " << r;
}

TEST(LogColumnDecimals, GivesTheResolutionOfEachStandardColumn) {
  EXPECT_EQ(log_column_decimals("t"), 6);             // µs
  EXPECT_EQ(log_column_decimals("y_angle_meas"), 9);  // 360/4096 = 0.087890625
  EXPECT_EQ(log_column_decimals("x_angle_ref"), 9);
  EXPECT_EQ(log_column_decimals("y_w_ref"), 3);
  EXPECT_EQ(log_column_decimals("temp_l3g4200d"), 2);
  EXPECT_EQ(log_column_decimals("diff_p"), 2);
  EXPECT_EQ(log_column_decimals("acc2_z"), std::nullopt);
  EXPECT_EQ(log_column_decimals("x_control_mode"), std::nullopt);
  EXPECT_EQ(log_column_decimals("custom"), std::nullopt);
  // Every multiple of the encoder step is exact at 9 decimals, also minus a zero of 12.5°.
  for (int k = 0; k < 4096; ++k) {
    const double a = k * (360.0 / 4096);
    ASSERT_EQ(round_for_log("x_angle_meas", a), a) << k;
    ASSERT_EQ(round_for_log("x_angle_meas", a + 12.5), a + 12.5) << k;
  }
  EXPECT_FALSE(std::signbit(round_for_log("t", -1e-9)));  // no "-0" from rounding…
  EXPECT_TRUE(std::signbit(round_for_log("t", -0.0)));    // …but a -0 stays: it is at resolution
  EXPECT_EQ(round_for_log("t", 1e300), 1e300);            // beyond 2^53 µs: nothing to round
  EXPECT_TRUE(std::isnan(round_for_log("t", kNaN)));
  EXPECT_EQ(round_for_log("gyr1_x", 0.30000000000000004), 0.30000000000000004);
}

TEST(FormatRunLog, RowCommentsGoBeforeTheirRows) {
  RunLog log;
  log.set("t", {0, 1, 2});
  log.row_comments = {{3, "end", "x"}, {1, "gap", "0.5 s"}, {0, "start", ""}};
  EXPECT_EQ(format_run_log(log),
            "# format: gimbal-log/1\nt\n# start:\n0\n# gap: 0.5 s\n1\n2\n# end: x\n");
}

TEST(FormatRunLog, InfIsRejected) {
  RunLog log;
  log.set("t", {0, std::numeric_limits<double>::infinity()});
  EXPECT_THROW(format_run_log(log), std::invalid_argument);
  auto r = write_run_log(temp_path("inf.csv"), log);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::invalid_data);
  EXPECT_THAT(r.error().message, HasSubstr("column t, row 2"));
}

// Found by the run-log fuzzer: a line of "\r " in a one-column log read as a row
// without a value, which the writer wrote as an empty line that read back as no row.
TEST(ParseRunLog, LineOfCarriageReturnAndBlanksIsABlankLine) {
  const RunLog log = parse_ok("x\n\r \n\r\t\r\n1\n");
  EXPECT_THAT(log.at("x"), ElementsAre(1));
}

TEST(FormatRunLog, OneColumnRowWithoutValueIsRejected) {
  RunLog log;
  log.set("x", {1, std::numeric_limits<double>::quiet_NaN()});
  EXPECT_THROW(format_run_log(log), std::invalid_argument);
  auto r = write_run_log(temp_path("nan1.csv"), log);
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr("column x, row 2: a one-column row without a value"));
  log.set("t", {0, 1});  // with a second column the empty field is written as such
  const RunLog back = parse_ok(format_run_log(log));
  ASSERT_EQ(back.rows(), 2u);
  EXPECT_TRUE(std::isnan(back.at("x")[1]));
}

TEST(FormatRunLog, BadMetadataOrNoColumnsIsAContractViolation) {
  RunLog log;
  EXPECT_THROW(format_run_log(log), std::invalid_argument);
  log.set("t", {0});
  log.metadata = {{"bad key", "v"}};
  EXPECT_THROW(format_run_log(log), std::invalid_argument);
  log.metadata = {{"key", "two\nlines"}};
  EXPECT_THROW(format_run_log(log), std::invalid_argument);
}

// Values that stress shortest round-trip printing: subnormals, huge and tiny
// exponents, -0, integers beyond 2^53, random bit patterns.
RunLog tricky_log(std::size_t rows) {
  std::mt19937_64 rng(7);
  RunLog log;
  std::vector<double> t(rows), a(rows), b(rows), ang(rows);
  for (std::size_t i = 0; i < rows; ++i) {
    t[i] = static_cast<double>(i) / 250.0;
    double v;
    do v = std::bit_cast<double>(rng()); while (!std::isfinite(v));
    a[i] = v;
    const double specials[] = {-0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                               9007199254740993.0, 0.1, 1.0 / 3.0, kNaN, 123456789012345678.0};
    b[i] = specials[i % std::size(specials)];
    ang[i] = std::fmod(i * 13.7, 360.0);
  }
  log.set("t", std::move(t));
  log.set("custom", std::move(a));
  log.set("gyr1_x", std::move(b));
  log.set("x_angle_meas", std::move(ang));
  log.metadata = {{"rate_hz", "250"}, {"profile", "spin.ctl"}};
  log.row_comments = {{5, "gap", "reconnect"}};
  return log;
}

TEST(FormatRunLog, ReadWriteReadIsBitExact) {
  const std::string first_text = format_run_log(tricky_log(500));
  const RunLog first = parse_ok(first_text);  // unwraps x_angle_meas
  const std::string second_text = format_run_log(first);
  const RunLog second = parse_ok(second_text);
  ASSERT_EQ(first.column_names(), second.column_names());
  for (const auto& name : first.column_names())
    EXPECT_TRUE(same_bits(first.at(name), second.at(name))) << name;
  EXPECT_EQ(first.metadata, second.metadata);
  EXPECT_EQ(second_text, format_run_log(second));  // the text is a fixed point
  // Columns not unwrapped survive the first trip bit-exactly too.
  const RunLog original = tricky_log(500);
  EXPECT_TRUE(same_bits(original.at("custom"), first.at("custom")));
  EXPECT_TRUE(same_bits(original.at("gyr1_x"), first.at("gyr1_x")));
  ASSERT_EQ(second.row_comments.size(), 1u);
  EXPECT_EQ(second.row_comments[0].row, 5u);
}

TEST(WriteRunLog, FileRoundTripMatchesFormat) {
  const RunLog log = tricky_log(50);
  const auto path = temp_path("round.csv");
  ASSERT_TRUE(write_run_log(path, log));
  EXPECT_EQ(read_file(path), format_run_log(log));
  auto back = read_run_log(path);
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_TRUE(same_bits(back->at("custom"), log.at("custom")));
}

TEST(WriteRunLog, UnwritablePathIsAnIoError) {
  RunLog log;
  log.set("t", {0});
  auto r = write_run_log(temp_path("no_such_dir") / "x.csv", log);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::io_error);
}

TEST(RunLogWriter, StreamsTheSameTextAsWriteRunLog) {
  const RunLog log = tricky_log(3000);  // > 64 KiB: exercises buffer draining
  const auto path = temp_path("stream.csv");
  RunLogWriter w;
  EXPECT_FALSE(w.is_open());
  // Columns in a different order than the log's: the writer reorders the same way.
  std::vector<std::string> names = {"custom", "x_angle_meas", "t", "gyr1_x"};
  ASSERT_TRUE(w.open(path, log.metadata, names));
  EXPECT_TRUE(w.is_open());
  for (std::size_t r = 0; r < log.rows(); ++r) {
    if (r == 5) {
      ASSERT_TRUE(w.write_comment("gap", "reconnect"));
    }
    const double row[] = {log.at("custom")[r], log.at("x_angle_meas")[r], log.at("t")[r],
                          log.at("gyr1_x")[r]};
    ASSERT_TRUE(w.write_row(row));
    if (r == 100) {
      ASSERT_TRUE(w.flush());
    }
  }
  ASSERT_TRUE(w.close());
  EXPECT_FALSE(w.is_open());
  EXPECT_EQ(read_file(path), format_run_log(log));
}

TEST(RunLogWriter, FlushMakesRowsVisibleAndDestructorCloses) {
  const auto path = temp_path("flush.csv");
  {
    RunLogWriter w;
    ASSERT_TRUE(w.open(path, {{"rate_hz", "250"}}, {"t", "a"}));
    const double row[] = {0.004, 1};
    ASSERT_TRUE(w.write_row(row));
    EXPECT_EQ(read_file(path), "# format: gimbal-log/1\n# rate_hz: 250\nt,a\n");  // still buffered
    ASSERT_TRUE(w.flush());
    EXPECT_EQ(read_file(path), "# format: gimbal-log/1\n# rate_hz: 250\nt,a\n0.004,1\n");
    ASSERT_TRUE(w.write_row(row));
    RunLogWriter moved = std::move(w);
    EXPECT_TRUE(moved.is_open());
  }
  EXPECT_EQ(read_file(path), "# format: gimbal-log/1\n# rate_hz: 250\nt,a\n0.004,1\n0.004,1\n");
}

TEST(RunLogWriter, MisuseIsAContractViolation) {
  RunLogWriter w;
  const double row[] = {1.0};
  EXPECT_THROW((void)w.write_row(row), std::logic_error);
  EXPECT_THROW((void)w.open(temp_path("dup.csv"), {}, {"t", "t"}), std::invalid_argument);
  EXPECT_THROW((void)w.open(temp_path("hash.csv"), {}, {"#t"}), std::invalid_argument);
  EXPECT_THROW((void)w.open(temp_path("num.csv"), {}, {"1.5", "a"}), std::invalid_argument);
  {
    RunLogWriter ok;  // '#' or a number is only ambiguous as the first header field
    EXPECT_TRUE(ok.open(temp_path("later.csv"), {}, {"t", "#a", "2"}));
  }
  ASSERT_TRUE(w.open(temp_path("misuse.csv"), {}, {"t", "a"}));
  EXPECT_THROW((void)w.write_row(row), std::invalid_argument);
  EXPECT_THROW((void)w.write_comment("a key", "v"), std::invalid_argument);
  const double inf_row[] = {1.0, std::numeric_limits<double>::infinity()};
  auto r = w.write_row(inf_row);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::invalid_data);
  ASSERT_TRUE(w.close());
  EXPECT_EQ(read_file(temp_path("misuse.csv")), "# format: gimbal-log/1\nt,a\n");
}

TEST(RunLogWriter, UnwritablePathIsAnIoError) {
  RunLogWriter w;
  auto r = w.open(temp_path("no_such_dir") / "x.csv", {}, {"t"});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::io_error);
  EXPECT_FALSE(w.is_open());
}

// ------------------------------------------------------------------ Matlab

TEST(WriteMatlab, RowTextScannedOnceAndSlicedIntoNamedArrays) {
  RunLog log;
  log.set("t", {0, 0.004});
  log.set("x_angle_meas", {1.5, 2});
  log.set("acc1_x", {1, 4});
  log.set("acc1_y", {2, 5});
  log.set("acc1_z", {3, kNaN});
  log.set("gyr1_x", {7, 8});  // gyr1_y/z absent → NaN columns
  log.set("x_current", {0.25, 0.5});
  log.set("unknown", {9, 9});
  log.metadata = {{"format", "gimbal-log/1"}, {"rate_hz", "250"}};
  const auto path = temp_path("small.m");
  ASSERT_TRUE(write_matlab(path, log));
  const std::string m = read_file(path);
  EXPECT_THAT(m, HasSubstr("% rate_hz: 250\n"));
  EXPECT_THAT(m, HasSubstr("gimbal_log_rows_ = 2;\n"));
  // Matrix columns: t, x_angle_meas, acc1_x..z, gyr1_x, x_current.
  EXPECT_THAT(m, HasSubstr("gimbal_log_text_ = {\n'0 1.5 1 2 3 7 0.25 '\n'0.004 2 4 5 NaN 8 0.5 '\n};\n"
                           "gimbal_log_data_ = reshape(sscanf([gimbal_log_text_{:}], '%f'), 7, []).';\n"
                           "clear gimbal_log_text_;\n"));
  EXPECT_THAT(m, HasSubstr("t = gimbal_log_data_(:,1);\n"));
  EXPECT_THAT(m, HasSubstr("x_angle_meas = gimbal_log_data_(:,2);\n"));
  EXPECT_THAT(m, HasSubstr("x_w_ref = NaN(gimbal_log_rows_,1);\n"));
  EXPECT_THAT(m, HasSubstr("IMU_Acc1 = [gimbal_log_data_(:,3), gimbal_log_data_(:,4), gimbal_log_data_(:,5)];\n"));
  EXPECT_THAT(m, HasSubstr("IMU_Gyr1 = [gimbal_log_data_(:,6), NaN(gimbal_log_rows_,1), NaN(gimbal_log_rows_,1)];\n"));
  EXPECT_THAT(m, HasSubstr("IMU_Acc2 = [NaN(gimbal_log_rows_,1), NaN(gimbal_log_rows_,1), NaN(gimbal_log_rows_,1)];\n"));
  EXPECT_THAT(m, HasSubstr("x_current = gimbal_log_data_(:,7);\n"));
  EXPECT_THAT(m, ::testing::Not(HasSubstr("x_pwm")));
  EXPECT_THAT(m, ::testing::Not(HasSubstr("unknown")));
  for (const char* name : {"y_control_mode", "y_w_ref", "y_angle_ref", "y_w_meas", "y_angle_meas",
                           "IMU_Comp", "IMU_Gyr2", "IMU_data_index", "IMU_L3G4200D_temp",
                           "IMU_MPU6050_temp", "IMU_SentDataSetNum", "IMU_abs_p_temp",
                           "IMU_diff_p_temp", "IMU_abs_p", "IMU_diff_p"})
    EXPECT_THAT(m, HasSubstr(std::string("\n") + name + " = ")) << name;
  EXPECT_THAT(m, HasSubstr("clear gimbal_log_data_ gimbal_log_rows_;\n"));
}

TEST(WriteMatlab, WritesTheValuesTheCsvWriterWrites) {
  RunLog log;
  log.set("t", {0.0040000000000000036});
  log.set("temp_mpu6050", {25.330000000000002});
  log.set("imu_data_index", {100000});
  const auto path = temp_path("resolution.m");
  ASSERT_TRUE(write_matlab(path, log));
  EXPECT_THAT(read_file(path), HasSubstr("gimbal_log_text_ = {\n'0.004 100000 25.33 '\n};\n"));
}

TEST(WriteMatlab, EmptyLogGivesZeroRowArrays) {
  RunLog log;
  log.set("t", {});
  const auto path = temp_path("empty.m");
  ASSERT_TRUE(write_matlab(path, log));
  EXPECT_THAT(read_file(path), HasSubstr("gimbal_log_data_ = zeros(gimbal_log_rows_,1);\n"));
}

}  // namespace
}  // namespace imucal
