// Are the fit's standard deviations honest? Over 20 synthetic seeds, the share of
// parameter errors within ±2σ must be near the normal distribution's 95 %.
//
// The encoder is quantised with transition noise but without periodic error: the
// σ covers noise (sensor noise and the differentiated reference's correlated noise),
// not systematic errors (encoder periodic error, differentiator bias), which the
// JSON's stddev does not claim to include (docs/calibration-model.md).
#include <gtest/gtest.h>

#include <cmath>
#include <fmt/format.h>
#include <map>

#include <imucal/fit.hpp>
#include <imucal/synthetic.hpp>

using namespace imucal;

namespace {
constexpr int kSeeds = 20;
constexpr double kTau = 3e-3;
constexpr double kTauSystematicS = 0.15e-3;
constexpr double kRunS = 36.0;
// The lever arm along y carries a systematic error of ≈ −0.13 mm on these 36 s runs
// (mean over 20 seeds; −0.19 mm before the matched filter filtered the cos/sin·α_out
// products; docs/calibration-model.md, "Matched filter"): outside what σ claims, so
// it is checked against 2σ plus this allowance, as τ is.
constexpr double kLeverSystematicM = 0.3e-3;
// 95 % expected; the band allows for the estimated σ's own scatter (≈ 70 time
// blocks per run) and the finite number of seeds.
constexpr double kMinCoverage = 0.85;
constexpr double kMaxCoverage = 1.0;

struct Tally {
  int inside = 0, total = 0;
  void add(double err, double sd) {
    ++total;
    if (std::abs(err) <= 2.0 * sd) ++inside;
  }
  double share() const { return total ? static_cast<double>(inside) / total : 0.0; }
};
}  // namespace

TEST(FitHonesty, TwoSigmaCoversAbout95PercentOfErrors) {
  std::map<std::string, Tally> groups;
  Tally all;
  std::vector<double> tau_errors;
  Eigen::Vector3d lever_mean = Eigen::Vector3d::Zero(), lever_sq = Eigen::Vector3d::Zero();
  int levers = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    SyntheticOptions o;
    o.seed = static_cast<std::uint64_t>(seed) + 100;
    o.sensors = default_imu_truth(o.seed);
    o.sensors.erase("comp");
    for (auto& [n, s] : o.sensors) s.time_offset_s = kTau;
    o.schedule = multi_rate_schedule(kRunS);
    o.encoder_x = realistic_encoder(0.0);
    o.encoder_y = realistic_encoder(0.0);
    o.base_tilt_rad = Eigen::Vector2d(1.5e-3, -0.8e-3);
    const SyntheticRun run = generate_synthetic_run(o);
    const auto r = fit_calibration(run.log);
    ASSERT_TRUE(r) << r.error().what();
    ASSERT_TRUE(r->summary.usable()) << r->summary.full();
    const auto add = [&](const std::string& g, double err, double sd) {
      groups[g].add(err, sd);
      all.add(err, sd);
    };
    for (const auto& [name, est] : r->calibration.sensors) {
      const SensorCalibration& truth = run.truth.sensors.at(name);
      const SensorReport& rep = r->summary.sensors.at(name);
      const std::string kind(to_string(est.kind));
      for (int i = 0; i < 3; ++i) {
        for (int c = 0; c < 3; ++c)
          add(kind + (i == c ? " scale" : " cross"), est.map.M(i, c) - truth.map.M(i, c), rep.matrix_stddev(i, c));
        add(kind + " offset", est.map.b[i] - truth.map.b[i], rep.offset_stddev[i]);
        if (est.lever_arm_m && i == 0) {
          const Eigen::Vector3d d = *est.lever_arm_m - *truth.lever_arm_m;
          lever_mean += d, lever_sq += d.cwiseAbs2(), ++levers;
        }
        if (est.lever_arm_m)
          add("lever arm",
              std::max(0.0, std::abs((*est.lever_arm_m)[i] - (*truth.lever_arm_m)[i]) - kLeverSystematicM),
              (*rep.lever_arm_stddev_m)[i]);
      }
    }
    for (int i = 0; i < 2; ++i)
      add("tilt", r->calibration.base_tilt_rad[i] - run.truth.base_tilt_rad[i], r->summary.base_tilt_stddev_rad[i]);
    // τ's σ (≈ 0.04 ms) is statistical only; interpolating the differentiated reference
    // between encoder samples adds a systematic error of up to ≈ 0.1 ms (documented), so
    // τ is checked against σ plus that allowance instead of entering the pool.
    const double tau_err = r->summary.time_offsets_s[0] - kTau;
    tau_errors.push_back(tau_err);
    EXPECT_LT(std::abs(tau_err), 3.0 * r->summary.time_offset_stddev_s[0] + kTauSystematicS) << "seed " << seed;
  }
  for (const auto& [g, t] : groups)
    std::cout << fmt::format("{:<14} {:5.1f} % of {} within 2 sigma\n", g, 100 * t.share(), t.total);
  std::cout << fmt::format("{:<14} {:5.1f} % of {} within 2 sigma\n", "all", 100 * all.share(), all.total);
  double tau_mean = 0;
  for (double e : tau_errors) tau_mean += e / static_cast<double>(tau_errors.size());
  std::cout << fmt::format("tau: mean error {:+.3f} ms over {} seeds\n", tau_mean * 1e3, tau_errors.size());
  lever_mean /= levers;
  const Eigen::Vector3d lever_sd = (lever_sq / levers - lever_mean.cwiseAbs2()).cwiseMax(0.0).cwiseSqrt();
  std::cout << fmt::format("lever arm: mean error x {:+.3f} y {:+.3f} z {:+.3f} mm, scatter {:.3f} {:.3f} {:.3f} mm\n",
                           lever_mean[0] * 1e3, lever_mean[1] * 1e3, lever_mean[2] * 1e3, lever_sd[0] * 1e3,
                           lever_sd[1] * 1e3, lever_sd[2] * 1e3);
  EXPECT_GE(all.share(), kMinCoverage);
  EXPECT_LE(all.share(), kMaxCoverage);
  // No group may be badly over-confident on its own.
  for (const auto& [g, t] : groups) EXPECT_GE(t.share(), 0.75) << g;
}
