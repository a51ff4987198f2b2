// Run-log throughput: parse and format of a realistic 10-minute 250 Hz log with
// every standard column (values as the recorder writes them), and reading its
// Matlab/Octave export back.
//   build/bin/bench-run_log --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

#include <imucal/run_log.hpp>

namespace {

constexpr double kRateHz = 250.0;
constexpr std::size_t kRows = 10 * 60 * 250;

double round_to(double v, double step) { return std::round(v / step) * step; }

imucal::RunLog make_log() {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> noise(0.0, 1.0);
  imucal::RunLog log;
  log.set_meta("rate_hz", "250");
  log.set_meta("device", "serial:/dev/ttyUSB0@115200");
  std::vector<std::vector<double>> cols(imucal::standard_columns().size(),
                                        std::vector<double>(kRows));
  auto col = [&](std::string_view name) -> std::vector<double>& {
    const auto names = imucal::standard_columns();
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == name) return cols[i];
    throw std::logic_error("no column");
  };
  double x_deg = 0, y_deg = 0;
  for (std::size_t r = 0; r < kRows; ++r) {
    const double t = r / kRateHz + 1e-4 * noise(rng);
    const double wx = 30.0 * std::sin(0.05 * t), wy = 45.0;
    x_deg += wx / kRateHz;
    y_deg += wy / kRateHz;
    col("t")[r] = round_to(t, 1e-6);
    for (char axis : {'x', 'y'}) {
      const std::string a(1, axis);
      const double w = axis == 'x' ? wx : wy, ang = axis == 'x' ? x_deg : y_deg;
      col(a + "_control_mode")[r] = 2;
      col(a + "_w_ref")[r] = round_to(w, 0.01);
      col(a + "_angle_ref")[r] = round_to(std::fmod(ang, 360.0), 0.01);
      col(a + "_w_meas")[r] = round_to(w + 0.05 * noise(rng), 0.001);
      // Encoder: 4096 counts/rev, wrapped to [0, 360).
      col(a + "_angle_meas")[r] = std::fmod(std::round(ang / 360.0 * 4096.0), 4096.0) * 360.0 / 4096.0;
      col(a + "_current")[r] = round_to(0.3 + 0.02 * noise(rng), 0.001);
      col(a + "_pwm")[r] = std::round(400 + 20 * noise(rng));
    }
    for (auto s : {"acc1", "acc2", "gyr1", "gyr2", "comp"})
      for (auto ax : {"_x", "_y", "_z"})
        col(std::string(s) + ax)[r] = std::round(2000 * noise(rng));
    col("imu_data_index")[r] = std::floor(r * 0.8);
    col("temp_l3g4200d")[r] = 31;
    col("temp_mpu6050")[r] = round_to(32.5 + 0.01 * noise(rng), 0.01);
    col("imu_sent_data_set_num")[r] = r;
    col("abs_p_temp")[r] = round_to(29.8 + 0.01 * noise(rng), 0.01);
    col("diff_p_temp")[r] = round_to(30.1 + 0.01 * noise(rng), 0.01);
    col("abs_p")[r] = round_to(101325 + 3 * noise(rng), 0.1);
    col("diff_p")[r] = round_to(0.4 * noise(rng), 0.01);
  }
  for (std::size_t i = 0; i < cols.size(); ++i)
    log.set(imucal::standard_columns()[i], std::move(cols[i]));
  return log;
}

const std::string& log_text() {
  static const std::string text = imucal::format_run_log(make_log());
  return text;
}

void BM_ParseRunLog(benchmark::State& state) {
  const std::string& text = log_text();
  for (auto _ : state) {
    auto log = imucal::parse_run_log(text, "bench.csv");
    if (!log || log->rows() != kRows) state.SkipWithError("parse failed");
    benchmark::DoNotOptimize(log);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * text.size()));
  state.counters["file_MB"] = static_cast<double>(text.size()) / 1e6;
}
BENCHMARK(BM_ParseRunLog)->Unit(benchmark::kMillisecond);

void BM_FormatRunLog(benchmark::State& state) {
  const std::string& text = log_text();
  auto log = imucal::parse_run_log(text, "bench.csv");
  if (!log) {
    state.SkipWithError("parse failed");
    return;
  }
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::string out = imucal::format_run_log(*log);
    bytes = out.size();
    benchmark::DoNotOptimize(out);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * bytes));
}
BENCHMARK(BM_FormatRunLog)->Unit(benchmark::kMillisecond);

// The same log as write_matlab's `.m` export, read back by the Matlab reader
// (the seed's logs and our export go through it).
void BM_ParseMatlabExport(benchmark::State& state) {
  auto log = imucal::parse_run_log(log_text(), "bench.csv");
  const auto path = std::filesystem::temp_directory_path() / ("bench_run_log_" + std::to_string(::getpid()) + ".m");
  if (!log || !imucal::write_matlab(path, *log)) {
    state.SkipWithError("export failed");
    return;
  }
  std::ifstream in(path, std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::filesystem::remove(path);
  for (auto _ : state) {
    auto back = imucal::parse_run_log(text, "bench.m");
    if (!back || back->rows() != kRows) state.SkipWithError("parse failed");
    benchmark::DoNotOptimize(back);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * text.size()));
  state.counters["file_MB"] = static_cast<double>(text.size()) / 1e6;
}
BENCHMARK(BM_ParseMatlabExport)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
