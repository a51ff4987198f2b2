#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gimbal/recorder.hpp>
#include <imucal/run_log.hpp>

namespace gimbal {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  TempDir() : path(fs::temp_directory_path() / ("recorder_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" + std::to_string(reinterpret_cast<std::uintptr_t>(this)))) {
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  fs::path path;
};

TelemetrySample sample(int k) {
  TelemetrySample s;
  s.t_device_s = 100.0 + k * 0.004;
  s.x.valid = true;
  s.x.t_device_s = s.t_device_s;
  s.x.mode = ControlMode::rate;
  s.x.rate_ref_rad_s = 90 * kDegToRad;
  s.x.rate_meas_rad_s = 89.5 * kDegToRad;
  s.x.angle_meas_rad = (350 + k * 0.36) * kDegToRad;  // wraps past 360 at k = 28
  s.x.current_a = 0.25;
  s.x.pwm_duty = 0.1;
  s.y.valid = k != 3;  // one tick without servo Y
  s.y.mode = ControlMode::angle;
  s.y.angle_ref_rad = 45 * kDegToRad;
  s.y.angle_meas_rad = 45.1 * kDegToRad;
  s.y.rate_meas_rad_s = 0;
  s.y.current_a = 0.1;
  s.y.pwm_duty = 0;
  s.imu.valid = true;
  s.imu.fresh = k % 2 == 0;
  s.imu.data_index = static_cast<std::uint16_t>(k / 2);
  s.imu.gyr1_lsb = {1, -2, 3};
  s.imu.acc1_lsb = {0, 0, 16384};
  s.imu.comp_lsb = {-100, 200, -300};
  s.imu.temp_mpu6050_c = 30.25;
  s.imu.temp_l3g4200d_c = 31;
  s.imu.abs_p_pa = 101325;
  s.imu.sent_data_set_num = 12;
  return s;
}

TEST(Recorder, RowsReadBackWithMetadataInLogUnits) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "sub" / "run.csv";
  o.create_directory = true;  // one missing level, as for the default logs/ folder
  o.matlab_path = dir.path / "run_export.m";
  o.device = "sim";
  o.profile = "calibration.txt";
  o.imu = "lab IMU #2";
  o.created = "2024-05-01T12:00:00Z";
  auto rec = Recorder::open(o);
  ASSERT_TRUE(rec) << rec.error().what();
  for (int k = 0; k < 50; ++k) ASSERT_TRUE((*rec)->add(sample(k)));
  ASSERT_TRUE((*rec)->mark("stop", "finished"));
  auto sum = (*rec)->close();
  ASSERT_TRUE(sum) << sum.error().what();
  EXPECT_EQ(sum->rows, 50u);
  EXPECT_EQ(sum->imu_fresh_rows, 25u);
  EXPECT_EQ(sum->rows_without_y, 1u);
  EXPECT_NEAR(sum->duration_s, 49 * 0.004, 1e-9);
  EXPECT_NE(sum->brief().find("recorded 50 rows"), std::string::npos);

  auto log = imucal::read_run_log(o.csv_path);
  ASSERT_TRUE(log) << log.error().what();
  EXPECT_EQ(log->meta("format"), "gimbal-log/1");
  EXPECT_EQ(log->metadata.front().first, "format");
  EXPECT_EQ(log->meta("rate_hz"), "250");
  EXPECT_EQ(log->meta("created"), "2024-05-01T12:00:00Z");
  EXPECT_EQ(log->meta("device"), "sim");
  EXPECT_EQ(log->meta("profile"), "calibration.txt");
  EXPECT_EQ(log->meta("imu"), "lab IMU #2");
  EXPECT_EQ(log->meta("writer"), recorder_writer());
  EXPECT_EQ(log->meta("imu_index_step"), "");  // full telemetry: every IMU sample
  EXPECT_EQ(log->recording_end, imucal::RecordingEnd::complete);
  ASSERT_EQ(log->rows(), 50u);
  for (auto c : imucal::standard_columns()) EXPECT_TRUE(log->has(c)) << c;
  EXPECT_DOUBLE_EQ(log->at("t")[0], 0.0);
  EXPECT_NEAR(log->at("t")[10], 0.04, 1e-12);
  EXPECT_EQ(log->at("x_control_mode")[0], 2.0);
  EXPECT_NEAR(log->at("x_w_ref")[0], 90.0, 1e-9);
  EXPECT_TRUE(std::isnan(log->at("x_angle_ref")[0]));
  EXPECT_NEAR(log->at("x_w_meas")[0], 89.5, 1e-9);
  // Written wrapped to [0, 360), unwrapped by the reader.
  EXPECT_NEAR(log->at("x_angle_meas")[40], 350 + 40 * 0.36, 1e-9);
  EXPECT_NEAR(log->at("y_angle_ref")[0], 45.0, 1e-9);
  EXPECT_TRUE(std::isnan(log->at("y_angle_meas")[3]));
  EXPECT_EQ(log->at("gyr1_y")[5], -2.0);
  EXPECT_EQ(log->at("acc1_z")[5], 16384.0);
  EXPECT_EQ(log->at("comp_z")[5], -300.0);
  EXPECT_EQ(log->at("imu_data_index")[7], 3.0);
  EXPECT_EQ(log->at("temp_mpu6050")[0], 30.25);
  EXPECT_EQ(log->at("abs_p")[0], 101325.0);
  ASSERT_EQ(log->row_comments.size(), 1u);
  EXPECT_EQ(log->row_comments[0].key, "stop");
  EXPECT_EQ(log->row_comments[0].row, 50u);

  std::ifstream m(*o.matlab_path);
  std::stringstream text;
  text << m.rdbuf();
  EXPECT_NE(text.str().find("IMU_Acc1"), std::string::npos);
  EXPECT_NE(text.str().find("x_angle_meas"), std::string::npos);
}

TEST(Recorder, SubtractsTheZeroAndSaysSo) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "run.csv";
  o.zero = {0.0, 45 * kDegToRad};
  auto rec = Recorder::open(o);
  ASSERT_TRUE(rec);
  ASSERT_TRUE((*rec)->add(sample(0)));
  ASSERT_TRUE((*rec)->close());
  auto log = imucal::read_run_log(o.csv_path);
  ASSERT_TRUE(log);
  EXPECT_NEAR(log->at("y_angle_meas")[0], 0.1, 1e-9);
  EXPECT_NEAR(log->at("y_angle_ref")[0], 0.0, 1e-9);
  EXPECT_NE(log->meta("note").find("zero"), std::string::npos);
}

// The recorder's arithmetic leaves binary-float noise (t_device - t0 = 0.04000000000000625,
// lsb/340 + 36.53, a reading minus its own zero as 359.9999999999999): the text holds
// each value at its column's resolution, and a reading at its zero is 0, not 360.
TEST(Recorder, WritesEachValueAtItsResolution) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "run.csv";
  TelemetrySample s = sample(10);
  s.imu.temp_mpu6050_c = mpu6050_temp_c(-2000);  // 30.647647… °C
  // A zero a few ulps above the reading (as the zero file's degrees read back): the
  // difference, −2e-15 rad = −1.1e-13°, wraps to 359.9999999999999.
  o.zero = {0.0, s.y.angle_meas_rad + 2e-15};
  auto rec = Recorder::open(o);
  ASSERT_TRUE(rec);
  ASSERT_TRUE((*rec)->add(sample(0)));
  ASSERT_TRUE((*rec)->add(s));
  ASSERT_TRUE((*rec)->close());
  std::ifstream in(o.csv_path);
  std::string line, header, row;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (header.empty())
      header = line;
    else
      row = line;  // the last data row: sample(10)
  }
  auto fields = [](const std::string& text) {
    std::vector<std::string> out(1);
    for (char c : text) {
      if (c == ',')
        out.emplace_back();
      else
        out.back().push_back(c);
    }
    return out;
  };
  const auto names = fields(header), values = fields(row);
  ASSERT_EQ(names.size(), values.size());
  auto at = [&](std::string_view name) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == name) return values[i];
    return std::string("(no column)");
  };
  EXPECT_EQ(at("t"), "0.04");
  EXPECT_EQ(at("x_w_ref"), "90");
  EXPECT_EQ(at("x_angle_meas"), "353.6");
  EXPECT_EQ(at("y_angle_meas"), "0");
  EXPECT_EQ(at("temp_mpu6050"), "30.65");
  EXPECT_EQ(at("temp_l3g4200d"), "31");
  EXPECT_EQ(at("acc1_z"), "16384");
}

TEST(Recorder, FlushesAtLeastOncePerSecondOfData) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "run.csv";
  auto rec = Recorder::open(o);
  ASSERT_TRUE(rec);
  for (int k = 0; k <= 251; ++k) ASSERT_TRUE((*rec)->add(sample(k)));
  // Without closing: the first second is on disk.
  auto partial = imucal::read_run_log(o.csv_path);
  ASSERT_TRUE(partial) << partial.error().what();
  EXPECT_GE(partial->rows(), 250u);
  ASSERT_TRUE((*rec)->close());
}

TEST(Recorder, OpenFailureNamesThePath) {
  RecorderOptions o;
  o.csv_path = "/proc/no/such/dir/run.csv";
  o.create_directory = true;  // only one level: /proc/no/such is missing too
  auto rec = Recorder::open(o);
  ASSERT_FALSE(rec);
  EXPECT_EQ(rec.error().code, imucal::Errc::invalid_data);
  EXPECT_EQ(rec.error().what(),
            "/proc/no/such/dir/run.csv: the folder /proc/no/such/dir does not exist (only the default logs/ folder is "
            "created)");
}

TEST(Recorder, NeverReplacesAFileUnlessAsked) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "run.csv";
  {
    std::ofstream(o.csv_path) << "precious\n";
  }
  auto rec = Recorder::open(o);
  ASSERT_FALSE(rec);
  EXPECT_EQ(rec.error().what(), o.csv_path.string() + ": exists; a recording never replaces a file unless asked to (--force)");
  std::ifstream in(o.csv_path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "precious");
  // The Matlab export is protected the same way, before the CSV is created.
  o.csv_path = dir.path / "other.csv";
  o.matlab_path = dir.path / "export_run.m";
  { std::ofstream(*o.matlab_path) << "x = 1;\n"; }
  EXPECT_FALSE(Recorder::open(o));
  EXPECT_FALSE(fs::exists(o.csv_path));
  o.overwrite = true;
  rec = Recorder::open(o);
  ASSERT_TRUE(rec) << rec.error().what();
  ASSERT_TRUE((*rec)->add(sample(0)));
  ASSERT_TRUE((*rec)->close());
  EXPECT_GT(fs::file_size(*o.matlab_path), 100u);
}

TEST(Recorder, CreatesOnlyOneMissingFolderLevelWhenAsked) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "logs" / "run.csv";
  auto rec = Recorder::open(o);
  ASSERT_FALSE(rec);
  EXPECT_NE(rec.error().message.find("the folder " + (dir.path / "logs").string() + " does not exist"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir.path / "logs"));
  o.csv_path = dir.path / "a" / "b" / "run.csv";
  o.create_directory = true;
  EXPECT_FALSE(Recorder::open(o));
  EXPECT_FALSE(fs::exists(dir.path / "a"));
  o.csv_path = dir.path / "logs" / "run.csv";
  rec = Recorder::open(o);
  ASSERT_TRUE(rec) << rec.error().what();
  EXPECT_TRUE(fs::is_directory(dir.path / "logs"));
}

TEST(Recorder, EndsEveryClosedRecordingWithAStopLine) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "run.csv";
  auto rec = Recorder::open(o);
  ASSERT_TRUE(rec);
  ASSERT_TRUE((*rec)->add(sample(0)));
  ASSERT_TRUE((*rec)->mark("stop", "finished"));  // a stop line, then more rows: not the end
  ASSERT_TRUE((*rec)->add(sample(1)));
  ASSERT_TRUE((*rec)->close());
  auto log = imucal::read_run_log(o.csv_path);
  ASSERT_TRUE(log);
  ASSERT_EQ(log->row_comments.size(), 2u);
  EXPECT_EQ(log->row_comments.back().key, "stop");
  EXPECT_EQ(log->row_comments.back().value, "closed");
  EXPECT_EQ(log->recording_end, imucal::RecordingEnd::complete);
}

TEST(Recorder, ReducedTelemetryWritesItsRowRateAndIndexStep) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "run.csv";
  o.set_telemetry(TelemetryMode::reduced);
  auto rec = Recorder::open(o);
  ASSERT_TRUE(rec);
  ASSERT_TRUE((*rec)->close());
  auto log = imucal::read_run_log(o.csv_path);
  ASSERT_TRUE(log);
  EXPECT_EQ(log->meta("rate_hz"), "125");
  EXPECT_EQ(log->meta("imu_index_step"), "2");
  o.set_telemetry(TelemetryMode::full);
  EXPECT_EQ(o.rate_hz, 250.0);
  EXPECT_EQ(o.imu_index_step, 1);
}

TEST(Recorder, CalibratedColumnsKeepTheIMUsFloat32ValuesExactly) {
  TempDir dir;
  RecorderOptions o;
  o.csv_path = dir.path / "run.csv";
  o.calibrated = ImuOutputConfig{true, kImuSensorGyr2, kImuSensorAcc1};
  EXPECT_EQ(calibrated_columns(*o.calibrated), (std::vector<std::string>{"gyr2_cal_x", "gyr2_cal_y", "gyr2_cal_z",
                                                                         "acc1_cal_x", "acc1_cal_y", "acc1_cal_z"}));
  auto rec = Recorder::open(o);
  ASSERT_TRUE(rec);
  TelemetrySample with = sample(0), other = sample(2), none = sample(4);
  with.imu.cal_gyro_sensor = kImuSensorGyr2;
  with.imu.cal_accel_sensor = kImuSensorAcc1;
  with.imu.gyro_cal_rad_s = {0.1f, -1.0e-7f, 3.0000002f};  // digits a short format would lose
  with.imu.accel_cal_m_s2 = {9.80665f, -0.0f, 1.0f / 3.0f};
  other.imu.cal_gyro_sensor = kImuSensorGyr1;  // not the selected gyro: empty
  other.imu.cal_accel_sensor = kImuSensorAcc1;
  other.imu.accel_cal_m_s2 = {1, 2, 3};
  ASSERT_TRUE((*rec)->add(std::vector<TelemetrySample>{with, other, none}));
  ASSERT_TRUE((*rec)->close());
  auto log = imucal::read_run_log(o.csv_path);
  ASSERT_TRUE(log) << log.error().what();
  ASSERT_EQ(log->rows(), 3u);
  for (int i = 0; i < 3; ++i) {
    const std::string ax(1, "xyz"[i]);
    EXPECT_EQ(log->at("gyr2_cal_" + ax)[0], double(with.imu.gyro_cal_rad_s[static_cast<std::size_t>(i)]));
    EXPECT_EQ(log->at("acc1_cal_" + ax)[0], double(with.imu.accel_cal_m_s2[static_cast<std::size_t>(i)]));
    EXPECT_TRUE(std::isnan(log->at("gyr2_cal_" + ax)[1]));
    EXPECT_EQ(log->at("acc1_cal_" + ax)[1], i + 1.0);
    EXPECT_TRUE(std::isnan(log->at("gyr2_cal_" + ax)[2]));
    EXPECT_TRUE(std::isnan(log->at("acc1_cal_" + ax)[2]));
  }
  EXPECT_EQ(log->at("gyr1_x")[0], 1.0);  // the standard columns are unchanged
  o.calibrated->accel_sensor = kImuSensorGyr1;
  EXPECT_TRUE(o.validate().has_value());
}

TEST(Recorder, MatlabNamesMustBeRunnableIdentifiersThatShadowNothing) {
  EXPECT_EQ(matlab_name_problem("out/gimbal_20240501_120000.m"), std::nullopt);
  EXPECT_EQ(matlab_name_problem("calib_run_3.m"), std::nullopt);
  EXPECT_EQ(matlab_name_problem("run.m"),
            "\"run\" shadows the Matlab/Octave keyword or function of that name in its folder; use e.g. run_log.m");
  for (const char* name : {"load.m", "plot.m", "disp.m", "sum.m", "end.m", "t.m", "IMU_Acc1.m"})
    EXPECT_TRUE(matlab_name_problem(name)) << name;
  EXPECT_EQ(matlab_name_problem("out/2024-05-01 run.m"),
            "\"2024-05-01 run\" is not a Matlab identifier (a letter, then letters, digits or '_', at most 63), so "
            "run('2024-05-01 run.m') cannot work; use e.g. out/gimbal_2024_05_01_run.m");
  EXPECT_EQ(matlab_name_problem("run.txt"), "a Matlab/Octave script must end in .m, e.g. run_log.m");
  EXPECT_TRUE(matlab_name_problem(std::string(64, 'a') + ".m"));
  EXPECT_FALSE(matlab_name_problem(std::string(63, 'a') + ".m"));
  // Every suggestion is itself accepted.
  for (const char* name : {"run.m", "9lives.m", "a-b.m", "plot.m", "x.txt"}) {
    const auto problem = matlab_name_problem(name);
    ASSERT_TRUE(problem) << name;
    const auto at = problem->rfind(' ');
    EXPECT_EQ(matlab_name_problem(problem->substr(at + 1)), std::nullopt) << *problem;
  }
}

TEST(Recorder, DatedNamesFollowTheSeed) {
  const auto t = std::chrono::system_clock::from_time_t(0);
  const auto p = dated_log_path("logs", ".csv", t);
  EXPECT_EQ(p.parent_path(), fs::path("logs"));
  EXPECT_EQ(p.extension(), ".csv");
  // gimbal_YYYYmmdd_HHMMSS in local time: the seed's pattern, and a Matlab identifier for the .m beside it.
  EXPECT_EQ(p.stem().string().size(), std::string("gimbal_19700101_000000").size());
  EXPECT_TRUE(p.stem().string().starts_with("gimbal_19"));
  EXPECT_EQ(matlab_name_problem(fs::path(p).replace_extension(".m")), std::nullopt);
  EXPECT_EQ(iso8601_utc(t), "1970-01-01T00:00:00Z");
}

}  // namespace
}  // namespace gimbal
