// Loads write_matlab's output in GNU Octave (when installed) and checks what the
// workspace holds. Skipped when octave-cli is absent (scripts/install-deps.sh --test
// installs it).

#include <imucal/run_log.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>
#include <iostream>
#include <map>
#include <random>
#include <sstream>

namespace imucal {
namespace {

bool have_octave() { return std::system("command -v octave-cli >/dev/null 2>&1") == 0; }

std::string run_capture(const std::string& command) {
  std::string out;
  FILE* p = ::popen(command.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  ::pclose(p);
  return out;
}

// One minute at 250 Hz with every standard column except diff_p: raw counts as
// integers, servo values with the recorder's few decimals, and abs_p_temp at full
// double precision to check it is written at its 0.01 °C.
RunLog minute_log() {
  constexpr std::size_t kRows = 60 * 250;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0, 1);
  RunLog log;
  for (std::string_view name : standard_columns()) {
    if (name == "diff_p") continue;
    std::vector<double> v(kRows);
    for (std::size_t r = 0; r < kRows; ++r) {
      if (name == "t")
        v[r] = r / 250.0;
      else if (name == "abs_p_temp")
        v[r] = 30 + noise(rng);
      else if (name.ends_with("_x") || name.ends_with("_y") || name.ends_with("_z"))
        v[r] = std::round(2000 * noise(rng));
      else
        v[r] = std::round(1e3 * 100 * noise(rng)) / 1e3;
    }
    log.set(name, std::move(v));
  }
  std::vector<double> w = log.at("x_w_meas");
  w[9] = std::nan("");
  log.set("x_w_meas", std::move(w));
  log.set_meta("rate_hz", "250");
  return log;
}

TEST(WriteMatlab, LoadsInOctaveWithTheNamedArrays) {
  if (!have_octave()) GTEST_SKIP() << "octave-cli not installed (scripts/install-deps.sh --test adds it)";
  const RunLog log = minute_log();
  const auto dir = std::filesystem::temp_directory_path() /
                   ("imucal_octave_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "minute_run.m";
  ASSERT_TRUE(write_matlab(path, log));

  const std::string eval =
      "tic; run('" + path.string() + "'); el = toc; "
      "printf('load_s %.3f\\n', el); "
      "printf('t %d %d\\n', size(t)); printf('IMU_Acc1 %d %d\\n', size(IMU_Acc1)); "
      "printf('IMU_Gyr2 %d %d\\n', size(IMU_Gyr2)); printf('IMU_Comp %d %d\\n', size(IMU_Comp)); "
      "printf('IMU_diff_p %d %d\\n', size(IMU_diff_p)); printf('y_angle_meas %d %d\\n', size(y_angle_meas)); "
      "printf('diff_p_nan %d\\n', all(isnan(IMU_diff_p))); "
      "printf('x_w_meas_nan %d\\n', isnan(x_w_meas(10))); "
      "printf('t_end %.17g\\n', t(end)); printf('gyr1_y_100 %.17g\\n', IMU_Gyr1(100,2)); "
      "printf('acc2_z_7 %.17g\\n', IMU_Acc2(7,3)); printf('p_temp_9 %.17g\\n', IMU_abs_p_temp(9)); "
      "printf('leftover %d\\n', exist('gimbal_log_data_'));";
  const std::string out =
      run_capture("octave-cli --norc --no-history --quiet --eval \"" + eval + "\" 2>&1");
  std::map<std::string, std::string> got;
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);)
    if (auto sp = line.find(' '); sp != std::string::npos) got[line.substr(0, sp)] = line.substr(sp + 1);
  ASSERT_TRUE(got.contains("load_s")) << "octave output:\n" << out;
  std::cout << "[ octave  ] run() of a 1-minute 250 Hz log: " << got["load_s"] << " s\n";
  RecordProperty("octave_load_s", got["load_s"]);

  EXPECT_EQ(got["t"], "15000 1");
  EXPECT_EQ(got["IMU_Acc1"], "15000 3");
  EXPECT_EQ(got["IMU_Gyr2"], "15000 3");
  EXPECT_EQ(got["IMU_Comp"], "15000 3");
  EXPECT_EQ(got["IMU_diff_p"], "15000 1");
  EXPECT_EQ(got["y_angle_meas"], "15000 1");
  EXPECT_EQ(got["diff_p_nan"], "1");
  EXPECT_EQ(got["x_w_meas_nan"], "1");
  EXPECT_EQ(got["leftover"], "0");
  // %.17g and the writer's text both identify the double exactly: the value itself,
  // or for a column with a resolution the value rounded to it (29.4418 → 29.44 °C).
  EXPECT_EQ(std::stod(got["t_end"]), round_for_log("t", log.at("t").back()));
  EXPECT_EQ(std::stod(got["gyr1_y_100"]), log.at("gyr1_y")[99]);
  EXPECT_EQ(std::stod(got["acc2_z_7"]), log.at("acc2_z")[6]);
  EXPECT_EQ(std::stod(got["p_temp_9"]), round_for_log("abs_p_temp", log.at("abs_p_temp")[8]));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace imucal
