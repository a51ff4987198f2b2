// Run logs this project did not write: the seed's Matlab/Octave `.m` logs (any
// numeric-matrix layout Octave accepts), our own `.m` export read back, and CSV
// from spreadsheets and other loggers (separator, quotes, text and unnamed
// columns, the column map).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <imucal/run_log.hpp>
#include <string>

#include "temp_files.hpp"

namespace imucal {
namespace {

const std::string kSample = std::string(GIMBALCAL_TEST_DATA_DIR) + "/sample_run.csv";

void write_text(const std::filesystem::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

// Columns equal bit for bit (NaN equal to NaN).
void expect_same_columns(const RunLog& a, const RunLog& b) {
  ASSERT_EQ(a.rows(), b.rows());
  for (const auto& name : a.column_names()) {
    const auto* cb = b.find(name);
    ASSERT_NE(cb, nullptr) << "column " << name << " lost";
    const auto& ca = a.at(name);
    for (std::size_t i = 0; i < a.rows(); ++i) {
      if (std::isnan(ca[i])) {
        EXPECT_TRUE(std::isnan((*cb)[i])) << name << " row " << i;
      } else {
        EXPECT_EQ(std::bit_cast<std::uint64_t>(ca[i]), std::bit_cast<std::uint64_t>((*cb)[i]))
            << name << " row " << i << ": " << ca[i] << " vs " << (*cb)[i];
      }
    }
  }
}

TEST(MatlabLog, ExportReadsBackBitExact) {
  auto csv = read_run_log(kSample);
  ASSERT_TRUE(csv) << csv.error().what();
  const auto m = test::temp_path("sample.m");
  ASSERT_TRUE(write_matlab(m, *csv));
  ReadLogReport report;
  auto back = read_run_log(m, {}, &report);
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_TRUE(report.matlab);
  expect_same_columns(*csv, *back);
  // Every column the export holds comes back (unknown CSV columns are not exported).
  for (const auto& name : back->column_names()) EXPECT_TRUE(csv->has(name)) << name;
  EXPECT_EQ(back->meta("rate_hz"), "250");
  EXPECT_EQ(back->meta("imu"), "lab-imu-2");
  // Content decides, not only the name: the same text under another name.
  auto text = test::read_file(m);
  auto again = parse_run_log(text, "renamed.txt");
  ASSERT_TRUE(again) << again.error().what();
  expect_same_columns(*csv, *again);
}

// The seed's lab software wrote numeric matrix literals; their layout varies.
TEST(MatlabLog, SeedLayoutsOfMatrixLiterals) {
  const std::string seed =
      "% gimbal log 2013-05-14 10:21\n"
      "%{\n"
      "a block comment; t = [9 9 9];\n"
      "%}\n"
      "t = [0.004\n"
      "0.008 ...   continued\n"
      "; 0.012\n"
      "  0.016];\n"
      "x_angle_meas = [359.5, 359.9, 0.3, 0.7];   # wrapped; a row vector\n"
      "y_angle_meas = [45;45;45;45];\n"
      "IMU_Acc1 = [ 1 -2 +3\n"
      "             4, 5, 6 ; 7 8 9\n"
      "             NaN NaN NaN ];\n"
      "IMU_Gyr1 = [1 2 3 4; 5 6 7 8; 9 10 11 12];  % 3xN: transposed\n"
      "IMU_Acc2 = NaN(4,3);  % not recorded\n"
      "IMU_data_index = [1 2 2 3]';\n"
      "x_control_mode=[2 2 2 2];x_w_ref=[90 90 90 90]\n";
  ReadLogReport report;
  auto log = parse_run_log(seed, "seed.m", {}, &report);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(log->rows(), 4u);
  EXPECT_EQ(log->at("t")[3], 0.016);
  EXPECT_EQ(log->at("acc1_y")[0], -2.0);
  EXPECT_EQ(log->at("acc1_z")[0], 3.0);
  EXPECT_EQ(log->at("acc1_x")[2], 7.0);
  EXPECT_TRUE(std::isnan(log->at("acc1_x")[3]));
  EXPECT_EQ(log->at("gyr1_x")[1], 2.0);
  EXPECT_EQ(log->at("gyr1_z")[3], 12.0);
  EXPECT_FALSE(log->has("acc2_x"));
  EXPECT_EQ(log->at("imu_data_index")[2], 2.0);
  EXPECT_EQ(log->at("x_w_ref")[1], 90.0);
  // Unwrapped as the CSV reader does: 359.9 → 360.3.
  EXPECT_NEAR(log->at("x_angle_meas")[2], 360.3, 1e-9);
  EXPECT_EQ(log->sensors(), (std::vector<std::string>{"acc1", "gyr1"}));
}

TEST(MatlabLog, IndexedAssignmentPerSample) {
  const std::string text =
      "t(1) = 0; x_angle_meas(1) = 10; y_angle_meas(1) = 0; IMU_Gyr1(1,:) = [1 2 3];\n"
      "t(2) = 0.004; x_angle_meas(2) = 11; y_angle_meas(2) = 0; IMU_Gyr1(2,:) = [4 5 6];\n"
      "t(3) = 0.008; x_angle_meas(3) = 12; y_angle_meas(3) = 0; IMU_Gyr1(3,:) = [7 8 9];\n";
  auto log = parse_run_log(text, "loop.m");
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(log->rows(), 3u);
  EXPECT_EQ(log->at("gyr1_z")[2], 9.0);
  EXPECT_EQ(log->at("t")[1], 0.004);
}

TEST(MatlabLog, RefusalsNameTheLine) {
  ReadLogOptions strict;
  strict.required_columns = {"t", "x_angle_meas", "y_angle_meas"};
  strict.require_increasing_time = true;
  const auto error_of = [&](const std::string& text) {
    auto r = parse_run_log(text, "bad.m", strict);
    return r ? std::string("(accepted)") : r.error().what();
  };
  EXPECT_EQ(error_of("t = [0 1 2];\nx_angle_meas = [0 1];\ny_angle_meas = [0 0 0];\n"),
            "bad.m:2: x_angle_meas is 1x2, expected 3x1 (N = 3, the rows of t)");
  EXPECT_EQ(error_of("t = [0 1 2];\nx_angle_meas = [0 1 Inf];\ny_angle_meas = [0 0 0];\n"),
            "bad.m:2: x_angle_meas: Inf is not a value a run log can hold (NaN marks a missing one)");
  // Repeated stamps (the seed's lumps) are read; a step back beyond jitter is not.
  EXPECT_EQ(error_of("t = [0\n1\n1\n];\nx_angle_meas = [0 1 2];\ny_angle_meas = [0 0 0];\n"), "(accepted)");
  EXPECT_EQ(error_of("t = [0\n1\n0.5\n];\nx_angle_meas = [0 1 2];\ny_angle_meas = [0 0 0];\n"),
            "bad.m:3: t(3): time goes back, got 0.5 s after 1 s at t(2) (t must not decrease; repeated stamps are fine)");
  EXPECT_EQ(error_of("t = [0 1 2];\ny_angle_meas = [0 0 0];\n"),
            "bad.m: no column 'x_angle_meas' in the file (needed: t, x_angle_meas, y_angle_meas; the file has: t, "
            "y_angle_meas)");
  EXPECT_EQ(error_of("t = [0 1 2];\nIMU_Acc1 = [1 2 3\n4 5\n];\n"),
            "bad.m:3: a row of 2 values under rows of 3 (every row of a matrix has as many values)");
  EXPECT_EQ(error_of("t = [0 1 2];\nplot(t);\n"),
            "bad.m:2: unknown function or array \"plot\" (this reader evaluates numeric arrays: [ ], NaN, zeros, "
            "reshape, sscanf)");
  EXPECT_EQ(error_of("t = [0 1 2;\n"), "bad.m:2: expected ']' to close the matrix opened on line 1, got the end of the file");
  EXPECT_EQ(error_of("t = [0 1 2] * 2;\n"), "bad.m:1: arithmetic (\"*\") is not supported: these files hold values");
  EXPECT_EQ(error_of("% nothing\nx = 3;\n"),
            "bad.m: no run-log arrays (expected t, x_angle_meas, y_angle_meas, IMU_Acc1, … as N×1 and N×3 arrays, "
            "log-format.md; the file defines: x)");
}

// A row of the export that lost a number is named by its line, not by a reshape.
TEST(MatlabLog, ExportRowWithAMissingNumberNamesItsLine) {
  auto csv = read_run_log(kSample);
  ASSERT_TRUE(csv);
  const auto m = test::temp_path("cut.m");
  ASSERT_TRUE(write_matlab(m, *csv));
  std::string text = test::read_file(m);
  const auto row = text.find("'0.011992 ");
  ASSERT_NE(row, std::string::npos);
  text.erase(row + 1, 9);  // the first number of that row
  const std::size_t line = static_cast<std::size_t>(std::count(text.begin(), text.begin() + row, '\n')) + 1;
  auto r = parse_run_log(text, "cut.m");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().line, line);
  EXPECT_NE(r.error().message.find("numbers in this row, got"), std::string::npos) << r.error().what();
}

// What Octave makes of a seed-layout file is what this reader makes of it.
TEST(MatlabLog, AgreesWithOctave) {
  if (std::system("command -v octave-cli >/dev/null 2>&1") != 0) GTEST_SKIP() << "octave-cli not installed";
  const auto m = test::temp_path("octave_seed.m");
  write_text(m,
             "t = [0.004; 0.008 ...\n ; 0.012\n 0.016];\nIMU_Acc1 = [1 -2 +3; 4,5,6\n7 -8 9\n10 11 12];\n"
             "x_angle_meas = [1e-3 2.5E2 -.5 NaN]';\ny_angle_meas(4) = 7;\n");
  const auto out = test::temp_path("octave_seed.txt");
  const std::string cmd = "cd '" + m.parent_path().string() +
                          "' && octave-cli --norc --no-history --quiet --eval \"run('octave_seed.m'); fid = fopen('" +
                          out.string() +
                          "', 'w'); fprintf(fid, '%.17g\\n', [t(:); IMU_Acc1(:); x_angle_meas(:); y_angle_meas(:)]); "
                          "fclose(fid);\" >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(out);
  std::vector<double> octave;
  for (std::string w; in >> w;) octave.push_back(w == "NaN" ? std::nan("") : std::stod(w));
  ReadLogOptions raw;
  raw.unwrap_angles = false;
  auto log = read_run_log(m, raw);
  ASSERT_TRUE(log) << log.error().what();
  std::vector<double> ours;
  for (auto c : {"t", "acc1_x", "acc1_y", "acc1_z", "x_angle_meas", "y_angle_meas"})
    for (double v : log->at(c)) ours.push_back(v);
  ASSERT_EQ(octave.size(), ours.size());
  for (std::size_t i = 0; i < ours.size(); ++i) {
    if (std::isnan(octave[i])) {
      EXPECT_TRUE(std::isnan(ours[i])) << i;
    } else {
      EXPECT_EQ(ours[i], octave[i]) << i;
    }
  }
}

// ---------------------------------------------------------------- CSV from elsewhere

TEST(ForeignCsv, SemicolonsWithDecimalCommas) {
  const std::string text =
      "t;x_angle_meas;y_angle_meas;gyr1_x;gyr1_y;gyr1_z\n"
      "0,004;10,5;45;1;2;3\n"
      "0,008;11,25;45;-4;5,5;6\n";
  ReadLogReport report;
  auto log = parse_run_log(text, "eu.csv", {}, &report);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(report.delimiter, ';');
  ASSERT_EQ(report.notes.size(), 1u);
  EXPECT_EQ(report.notes[0], "eu.csv:1: fields separated by ';' (a ',' inside a number is its decimal point)");
  EXPECT_EQ(log->at("t")[1], 0.008);
  EXPECT_EQ(log->at("x_angle_meas")[1], 11.25);
  EXPECT_EQ(log->at("gyr1_y")[1], 5.5);
}

TEST(ForeignCsv, TabsQuotesTextAndUnnamedColumns) {
  const std::string text =
      "# exported by a spreadsheet\n"
      "\"t\"\t\"x_angle_meas\"\t\"y_angle_meas\"\t\"acc1_x\"\t\"acc1_y\"\t\"acc1_z\"\t\"status\"\t\t\n"
      "\"0.004\"\t1\t2\t3\t4\t5\t\"ok\"\t\t\n"
      "0.008\t1.5\t2\t3\t4\t5\tok\t\t\n";
  ReadLogReport report;
  auto log = parse_run_log(text, "sheet.tsv", {}, &report);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(report.delimiter, '\t');
  EXPECT_EQ(log->columns(), 6u);
  EXPECT_FALSE(log->has("status"));
  EXPECT_EQ(log->at("t")[0], 0.004);
  ASSERT_EQ(report.warnings.size(), 1u) << report.warnings[1];
  EXPECT_EQ(report.warnings[0],
            "sheet.tsv:2: 3 columns ignored (no name, or text where numbers belong): column 7 (status: \"ok\" on "
            "line 3), column 8 (no name), column 9 (no name)");
}

TEST(ForeignCsv, TrailingSeparatorsAndEmptyTrailingFields) {
  const std::string text = "t,x_angle_meas,y_angle_meas,,\n0,1,2,,\n0.004,1,2,,,\n0.008,1,2\n";
  ReadLogReport report;
  auto log = parse_run_log(text, "trail.csv", {}, &report);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(log->rows(), 3u);
  EXPECT_EQ(log->columns(), 3u);
  // Only empty fields may follow: a value there is still too many fields.
  auto bad = parse_run_log("t,a\n0,1,5\n1,2\n", "extra.csv");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().what(), "extra.csv:2: expected 2 fields, got 3");
}

TEST(ForeignCsv, StandardColumnsStillNeedNumbers) {
  auto r = parse_run_log("t,x_control_mode\n0,rate\n", "word.csv");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().what(), "word.csv:2: column 2 (x_control_mode): expected a number, got \"rate\"");
}

TEST(ForeignCsv, ColumnMapRenamesAndScales) {
  auto map = parse_column_map("t=time_ms*0.001, x_angle_meas=enc_x, y_angle_meas=-enc_y+90, acc1_x=ax/2");
  ASSERT_TRUE(map) << map.error().what();
  ReadLogOptions o;
  o.column_map = *map;
  o.required_columns = {"t", "x_angle_meas", "y_angle_meas"};
  o.require_increasing_time = true;
  const std::string text = "time_ms,enc_x,enc_y,ax\n0,10,5,100\n4,11,6,-100\n";
  auto log = parse_run_log(text, "other.csv", o);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(log->at("t")[1], 0.004);
  EXPECT_EQ(log->at("x_angle_meas")[1], 11.0);
  EXPECT_EQ(log->at("y_angle_meas")[1], 84.0);
  EXPECT_EQ(log->at("acc1_x")[1], -50.0);
  EXPECT_TRUE(log->has("time_ms"));  // the source is kept, as an unknown column
  // The map's source is missing: the header line, the entry and what the file has.
  auto m2 = parse_column_map("t=time_s");
  ASSERT_TRUE(m2);
  o.column_map = *m2;
  o.required_columns = {};
  auto r = parse_run_log(text, "other.csv", o);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().what(), "other.csv:1: --map t=time_s: no column 'time_s' (the file has: time_ms, enc_x, enc_y, ax)");
}

TEST(ForeignCsv, ColumnMapSyntaxErrors) {
  const auto error_of = [](std::string_view s) {
    auto r = parse_column_map(s);
    return r ? std::string("(accepted)") : r.error().what();
  };
  EXPECT_EQ(error_of("acc1_x"), "--map entry \"acc1_x\": no '=' (expected NEW=OLD, NEW=OLD*K, NEW=OLD/K, NEW=-OLD, "
                                "optionally +C or -C)");
  EXPECT_EQ(error_of("acc1_x=ax*0"), "--map entry \"acc1_x=ax*0\": the factor after '*' must be a finite non-zero "
                                     "number (expected NEW=OLD, NEW=OLD*K, NEW=OLD/K, NEW=-OLD, optionally +C or -C)");
  EXPECT_EQ(error_of("t=-time"), "--map entry \"t=-time\": t must keep its direction (a positive factor) (expected "
                                 "NEW=OLD, NEW=OLD*K, NEW=OLD/K, NEW=-OLD, optionally +C or -C)");
  EXPECT_EQ(error_of("a=b,a=c"), "--map entry \"a=c\": 'a' is made twice (expected NEW=OLD, NEW=OLD*K, NEW=OLD/K, "
                                 "NEW=-OLD, optionally +C or -C)");
  auto ok = parse_column_map("gyr1_z=gz*1e-3-0.5");
  ASSERT_TRUE(ok);
  EXPECT_EQ((*ok)[0].source, "gz");
  EXPECT_EQ((*ok)[0].scale, 1e-3);
  EXPECT_EQ((*ok)[0].offset, -0.5);
}

}  // namespace
}  // namespace imucal
