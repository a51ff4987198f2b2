// Ferraris calibration (imucal's closed form) on a 10-minute 100 Hz session
// (60000 samples: six 80 s holds, three full turns, flips between them, sensor noise):
// with the sections given (target < 50 ms), and with finding them first.
//   build/bin/bench-ferraris --benchmark_repetitions=9 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <imucal/ferraris.hpp>
#include <numbers>
#include <random>

namespace {

constexpr double kRate = 100.0, kG = 9.81;

struct Session {
  imucal::ImuSeries series;
  imucal::FerrarisSections sections;
};

const Session& session() {
  static const Session s = [] {
    Session out;
    std::mt19937 rng(7);
    std::normal_distribution<double> acc_noise(0.0, 0.02), gyr_noise(0.0, 0.05);
    const Eigen::Matrix3d Ma = (Eigen::Matrix3d() << 1.01, 0.01, -0.005, 0.0, 0.99, 0.01, 0.01, 0.0, 1.02).finished();
    const Eigen::Matrix3d Mg = (Eigen::Matrix3d() << 0.98, -0.01, 0.0, 0.005, 1.03, 0.01, 0.0, 0.01, 1.0).finished();
    const Eigen::Vector3d ba(0.3, -0.2, 0.4), bg(-0.6, 0.35, 0.05);
    auto push = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& w) {
      auto& se = out.series;
      se.t_s.push_back(static_cast<double>(se.t_s.size()) / kRate);
      se.accel_counts.push_back(Ma * a + ba + Eigen::Vector3d(acc_noise(rng), acc_noise(rng), acc_noise(rng)));
      se.gyro_counts.push_back(Mg * w + bg + Eigen::Vector3d(gyr_noise(rng), gyr_noise(rng), gyr_noise(rng)));
    };
    auto hold = [&](std::size_t section, const Eigen::Vector3d& a, double seconds) {
      const std::size_t b = out.series.size();
      for (int k = 0; k < static_cast<int>(seconds * kRate); ++k) push(a, Eigen::Vector3d::Zero());
      if (section < imucal::kFerrarisSectionCount) out.sections[section].push_back({b, out.series.size()});
    };
    auto flip = [&](const Eigen::Vector3d& from, const Eigen::Vector3d& to, double seconds) {
      const double angle = std::acos(std::clamp(from.normalized().dot(to.normalized()), -1.0, 1.0));
      Eigen::Vector3d axis = from.cross(to);
      if (axis.norm() < 1e-9) axis = from.unitOrthogonal();
      axis.normalize();
      const int n = static_cast<int>(seconds * kRate);
      for (int k = 0; k < n; ++k) {
        const double frac = (k + 0.5) / n;
        push(Eigen::AngleAxisd(angle * frac, axis) * from, axis * angle / seconds * 180.0 / std::numbers::pi);
      }
    };
    Eigen::Vector3d last = kG * Eigen::Vector3d::UnitZ();
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d up = kG * Eigen::Vector3d::Unit(i);
      if (i > 0) flip(last, up, 4);
      hold(static_cast<std::size_t>(2 * i), up, 80);
      const std::size_t b = out.series.size();
      for (int k = 0; k < static_cast<int>(8 * kRate); ++k) push(up, -45.0 * Eigen::Vector3d::Unit(i));
      out.sections[static_cast<std::size_t>(6 + i)].push_back({b, out.series.size()});
      hold(99, up, 20);
      flip(up, -up, 4);
      hold(static_cast<std::size_t>(2 * i + 1), -up, 80);
      last = -up;
    }
    hold(99, last, (60000.0 - static_cast<double>(out.series.size())) / kRate);
    return out;
  }();
  return s;
}

imucal::FerrarisOptions options() {
  imucal::FerrarisOptions o;
  o.rate_hz = kRate;
  return o;
}

void BM_CalibrateFerraris(benchmark::State& state) {
  const Session& s = session();
  for (auto _ : state) {
    auto r = imucal::calibrate_ferraris(s.series, s.sections, options());
    if (!r) {
      state.SkipWithError(r.error().what().c_str());
      return;
    }
    benchmark::DoNotOptimize(r);
  }
  state.counters["samples"] = static_cast<double>(s.series.size());
}

void BM_FindSectionsAndCalibrate(benchmark::State& state) {
  const Session& s = session();
  for (auto _ : state) {
    auto sec = imucal::find_ferraris_sections(s.series, options());
    if (!sec) {
      state.SkipWithError(sec.error().what().c_str());
      return;
    }
    auto r = imucal::calibrate_ferraris(s.series, *sec, options());
    if (!r) {
      state.SkipWithError(r.error().what().c_str());
      return;
    }
    benchmark::DoNotOptimize(r);
  }
}

}  // namespace

BENCHMARK(BM_CalibrateFerraris)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FindSectionsAndCalibrate)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
