// System tests of the calibration engine on synthetic runs: time offset, the seed's
// models and `best`, robust loss, identifiability, several logs, local gravity, and
// the JSON fields. Short runs (40 s) keep them fast.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include <imucal/fit.hpp>
#include <imucal/synthetic.hpp>

using namespace imucal;

namespace {

// A perfect (quantised) encoder unless `realistic`: isolates what a test checks
// from the 0.15° encoder error, which alone biases accelerometer scale by ≈ 600 ppm.
SyntheticOptions options(std::uint64_t seed, double duration_s = 40.0, bool realistic = false) {
  SyntheticOptions o;
  o.seed = seed;
  o.sensors = default_imu_truth(seed);
  o.sensors.erase("comp");
  o.schedule = multi_rate_schedule(duration_s);
  if (realistic) {
    o.encoder_x = realistic_encoder(0.15, 0.3);
    o.encoder_y = realistic_encoder(0.15, 1.7);
  }
  o.base_tilt_rad = Eigen::Vector2d(1.5e-3, -0.8e-3);
  return o;
}

void set_time_offset(SyntheticOptions& o, double tau_s) {
  for (auto& [name, s] : o.sensors) s.time_offset_s = tau_s;
}

double max_scale_ppm(const Calibration& est, const Calibration& truth, SensorKind kind) {
  double worst = 0;
  for (const auto& [name, e] : est.sensors)
    if (e.kind == kind) worst = std::max(worst, compare(e.map, truth.sensors.at(name).map).max_scale_ppm());
  return worst;
}

bool has_warning(const FitSummary& s, const std::string& text) {
  for (const auto& w : s.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

}  // namespace

// The figure: τ = 3 ms recovered within 0.3 ms, here on a realistic encoder.
TEST(FitEngine, RecoversTimeOffsetWithinTenthOfAMillisecondScale) {
  SyntheticOptions o = options(11, 40.0, /*realistic=*/true);
  set_time_offset(o, 3e-3);
  const SyntheticRun run = generate_synthetic_run(o);
  const auto r = fit_calibration(run.log);
  ASSERT_TRUE(r) << r.error().what();
  ASSERT_TRUE(r->summary.usable()) << r->summary.full();
  ASSERT_EQ(r->summary.time_offsets_s.size(), 1u);
  EXPECT_NEAR(r->summary.time_offsets_s[0], 3e-3, 0.3e-3) << r->summary.full();
  EXPECT_GT(r->summary.time_offset_stddev_s[0], 0.0);
  EXPECT_LT(r->summary.time_offset_stddev_s[0], 0.3e-3);
  // Without τ in the model, a 3 ms offset is a visible gyro error (α·τ at the ramps).
  FitOptions fixed;
  fixed.fit_time_offset = false;
  const auto r0 = fit_calibration(run.log, fixed);
  ASSERT_TRUE(r0);
  EXPECT_GT(r0->calibration.sensors.at("gyr2").residual.rms.maxCoeff(),
            r->calibration.sensors.at("gyr2").residual.rms.maxCoeff());
  for (const auto& [name, s] : r->calibration.sensors) EXPECT_EQ(s.time_offset_s, r->summary.time_offsets_s[0]);
}

TEST(FitEngine, NegativeTimeOffsetAndBoundAreRespected) {
  SyntheticOptions o = options(12);
  set_time_offset(o, -7e-3);
  const SyntheticRun run = generate_synthetic_run(o);
  auto r = fit_calibration(run.log);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->summary.time_offsets_s[0], -7e-3, 0.3e-3);
  FitOptions narrow;
  narrow.time_offset_bound_s = 2e-3;
  r = fit_calibration(run.log, narrow);
  ASSERT_TRUE(r);
  EXPECT_NEAR(r->summary.time_offsets_s[0], -2e-3, 1e-9);
  EXPECT_TRUE(has_warning(r->summary, "search bound"));
}

// Seed models on a sensor whose true map *is* diag(s)·rotation: both recover it, and
// since both orders span the same set of maps their minima coincide.
TEST(FitEngine, SeedModelsRecoverOrthogonalSensorsAndAgree) {
  SyntheticOptions o = options(13);
  std::mt19937_64 rng(5);
  for (auto& [name, s] : o.sensors) {
    const double scale = s.map.M.row(0).norm();
    const Eigen::Vector3d b = s.map.b;
    s.map = AffineModel::random(rng, scale, 0.03, /*misalign=*/0.0, 0.05, 0.0);
    s.map.b = b;
  }
  const SyntheticRun run = generate_synthetic_run(o);
  FitOptions f;
  std::map<FitModel, FitResult> res;
  for (FitModel m : {FitModel::affine, FitModel::seed1, FitModel::seed2}) {
    f.model = m;
    auto r = fit_calibration(run.log, f);
    ASSERT_TRUE(r) << r.error().what();
    ASSERT_TRUE(r->summary.usable()) << to_string(m) << "\n" << r->summary.full();
    res.emplace(m, std::move(*r));
  }
  for (const auto& [name, truth] : run.truth.sensors) {
    const double c_aff = res.at(FitModel::affine).summary.sensors.at(name).cost;
    const double c1 = res.at(FitModel::seed1).summary.sensors.at(name).cost;
    const double c2 = res.at(FitModel::seed2).summary.sensors.at(name).cost;
    EXPECT_LE(c_aff, c1 * (1 + 1e-9)) << name;  // affine contains the seed models
    EXPECT_NEAR(c1, c2, 1e-6 * c1) << name;     // same family, same minimum
    for (FitModel m : {FitModel::seed1, FitModel::seed2}) {
      const SensorCalibration& e = res.at(m).calibration.sensors.at(name);
      EXPECT_EQ(e.model, to_string(m));
      const AffineError err = compare(e.map, truth.map);
      EXPECT_LT(err.max_scale_ppm(), 300.0) << name << " " << to_string(m);
      EXPECT_LT(err.max_misalign_rad(), 0.5e-3) << name << " " << to_string(m);
      // The seed parameters themselves: the orientation is the truth's rotation.
      const SensorReport& rep = res.at(m).summary.sensors.at(name);
      ASSERT_TRUE(rep.seed_euler_xyz_rad && rep.seed_scale_stddev);
      const AffineDecomposition d = decompose(truth.map.M);
      EXPECT_LT((*rep.seed_euler_xyz_rad - d.mount_euler_xyz_rad).cwiseAbs().maxCoeff(), 0.5e-3) << name;
      EXPECT_TRUE(e.extra.count("offset_model")) << name;
    }
  }
}

TEST(FitEngine, BestKeepsAffineForCrossAxisSensorsAndSeedForOrthogonalOnes) {
  SyntheticOptions o = options(14);
  std::mt19937_64 rng(9);
  // gyr2 orthogonal (seed form); the others keep the datasheet's ±2 % cross-axis.
  auto& g2 = o.sensors.at("gyr2");
  const Eigen::Vector3d b = g2.map.b;
  g2.map = AffineModel::random(rng, g2.map.M.row(0).norm(), 0.03, 0.0, 0.05, 0.0);
  g2.map.b = b;
  const SyntheticRun run = generate_synthetic_run(o);
  FitOptions f;
  f.model = FitModel::best;
  const auto r = fit_calibration(run.log, f);
  ASSERT_TRUE(r) << r.error().what();
  ASSERT_TRUE(r->summary.usable()) << r->summary.full();
  EXPECT_EQ(r->summary.comparison.size(), 12u);
  EXPECT_EQ(r->calibration.sensors.at("gyr1").model, "affine");
  EXPECT_EQ(r->calibration.sensors.at("acc1").model, "affine");
  EXPECT_NE(r->calibration.sensors.at("gyr2").model, "affine") << model_comparison_table(r->summary);
  EXPECT_NE(model_comparison_table(r->summary).find("<- chosen"), std::string::npos);
}

// A few glitches (corrupted frames) pull least squares; Huber and Cauchy ignore them.
TEST(FitEngine, RobustLossResistsInjectedOutliers) {
  SyntheticOptions o = options(15, 30.0);
  const SyntheticRun clean = generate_synthetic_run(o);
  o.glitch_prob = 0.004;
  const SyntheticRun dirty = generate_synthetic_run(o);
  const auto ref = fit_calibration(clean.log);
  ASSERT_TRUE(ref);
  const double clean_gyro = max_scale_ppm(ref->calibration, clean.truth, SensorKind::gyro);
  const double clean_acc = max_scale_ppm(ref->calibration, clean.truth, SensorKind::accel);
  const auto ls = fit_calibration(dirty.log);
  ASSERT_TRUE(ls);
  const double ls_acc = max_scale_ppm(ls->calibration, dirty.truth, SensorKind::accel);
  const double ls_gyro = max_scale_ppm(ls->calibration, dirty.truth, SensorKind::gyro);
  for (RobustLoss loss : {RobustLoss::huber, RobustLoss::cauchy}) {
    FitOptions f;
    f.loss = loss;
    const auto r = fit_calibration(dirty.log, f);
    ASSERT_TRUE(r) << r.error().what();
    ASSERT_TRUE(r->summary.usable()) << r->summary.full();
    EXPECT_GT(r->summary.downweighted, 0u);
    const double acc = max_scale_ppm(r->calibration, dirty.truth, SensorKind::accel);
    const double gyro = max_scale_ppm(r->calibration, dirty.truth, SensorKind::gyro);
    std::cout << to_string(loss) << ": accel " << acc << " ppm (LS " << ls_acc << ", clean " << clean_acc
              << "), gyro " << gyro << " ppm (LS " << ls_gyro << ", clean " << clean_gyro << ")\n";
    // Within the clean fit's error plus a noise margin, and clearly better than LS.
    EXPECT_LT(acc, clean_acc + 150.0) << to_string(loss);
    EXPECT_LT(gyro, clean_gyro + 100.0) << to_string(loss);
    EXPECT_LT(acc, ls_acc) << to_string(loss);
  }
}

// A single constant inner rate: the gyro axis along the inner rotor sees a constant
// rate, so its scale and offset cannot be separated — the fit must say so by name.
TEST(FitEngine, NamesUnidentifiableScaleAndOffsetOfInnerAxis) {
  SyntheticOptions o = options(16);
  o.schedule = {{10, 100, 80}, {10, -60, 80}, {10, 140, 80}, {10, -120, 80}};
  const SyntheticRun run = generate_synthetic_run(o);
  const auto r = fit_calibration(run.log);
  ASSERT_TRUE(r) << r.error().what();
  for (const char* g : {"gyr1", "gyr2"}) {
    EXPECT_TRUE(has_warning(r->summary, std::string(g) + ": scale and offset of axis y (along the inner rotor) not "
                                                         "separable"))
        << r->summary.full();
    const auto& rep = r->summary.sensors.at(g);
    EXPECT_NE(std::find(rep.unidentified.begin(), rep.unidentified.end(), "scale_y"), rep.unidentified.end());
    const SensorCalibration& sc = r->calibration.sensors.at(g);
    ASSERT_TRUE(sc.extra.count("unidentified"));
    EXPECT_NE(sc.extra.at("unidentified").find("offset_y"), std::string::npos);
    ASSERT_TRUE(sc.extra.count("warnings"));
  }
  // The table prints no number for them.
  EXPECT_NE(fit_table(r->summary).find("unidentified"), std::string::npos);
  // The x and z gyro axes see the outer rate and are not flagged.
  const auto& u = r->summary.sensors.at("gyr2").unidentified;
  EXPECT_EQ(std::find(u.begin(), u.end(), "scale_x"), u.end());
}

TEST(FitEngine, GoodProfileHasNoIdentifiabilityWarnings) {
  const SyntheticRun run = generate_synthetic_run(options(17));
  const auto r = fit_calibration(run.log);
  ASSERT_TRUE(r);
  for (const auto& [name, rep] : r->summary.sensors) EXPECT_TRUE(rep.unidentified.empty()) << name << r->summary.full();
}

// Two runs of the same IMU at different rates and latencies: shared parameters, τ per log.
TEST(FitEngine, FitsSeveralLogsWithOneTimeOffsetEach) {
  SyntheticOptions a = options(18, 30.0);
  set_time_offset(a, 2e-3);
  SyntheticOptions b = a;
  b.rate_hz = 200;
  b.seed = 19;
  b.schedule = multi_rate_schedule(24.0);
  set_time_offset(b, 5e-3);
  const SyntheticRun ra = generate_synthetic_run(a);
  const SyntheticRun rb = generate_synthetic_run(b);
  const std::vector<RunLog> logs = {ra.log, rb.log};
  const auto r = fit_calibration(logs);
  ASSERT_TRUE(r) << r.error().what();
  ASSERT_TRUE(r->summary.usable()) << r->summary.full();
  ASSERT_EQ(r->summary.time_offsets_s.size(), 2u);
  EXPECT_NEAR(r->summary.time_offsets_s[0], 2e-3, 0.3e-3);
  EXPECT_NEAR(r->summary.time_offsets_s[1], 5e-3, 0.3e-3);
  EXPECT_TRUE(r->calibration.extra.count("time_offset_per_log_s"));
  EXPECT_LT(max_scale_ppm(r->calibration, ra.truth, SensorKind::gyro), 300.0);
  EXPECT_LT(max_scale_ppm(r->calibration, ra.truth, SensorKind::accel), 400.0);
  // More data than either log alone: smaller standard deviations.
  const auto ra_only = fit_calibration(ra.log);
  ASSERT_TRUE(ra_only);
  EXPECT_LT(r->summary.sensors.at("gyr1").scale_stddev[0], ra_only->summary.sensors.at("gyr1").scale_stddev[0]);
}

TEST(FitEngine, UsesLocalGravity) {
  SyntheticOptions o = options(20);
  o.gravity_m_s2 = 9.8100;
  const SyntheticRun run = generate_synthetic_run(o);
  FitOptions f;
  f.gravity_m_s2 = 9.8100;
  const auto right = fit_calibration(run.log, f);
  const auto wrong = fit_calibration(run.log);  // standard g: 342 ppm low
  ASSERT_TRUE(right && wrong);
  EXPECT_LT(max_scale_ppm(right->calibration, run.truth, SensorKind::accel), 250.0);
  EXPECT_GT(max_scale_ppm(wrong->calibration, run.truth, SensorKind::accel), 250.0);
  EXPECT_EQ(right->calibration.gravity_m_s2, 9.81);
}

TEST(FitEngine, WritesStddevAndPhysicalTermsToJsonExactly) {
  const SyntheticRun run = generate_synthetic_run(options(21, 30.0));
  const auto r = fit_calibration(run.log);
  ASSERT_TRUE(r);
  const std::string text = format_calibration(r->calibration);
  const auto back = parse_calibration(text, "cal.json");
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_EQ(format_calibration(*back), text);
  const auto j = nlohmann::json::parse(text);
  const auto& acc1 = j["sensors"]["acc1"];
  ASSERT_TRUE(acc1.contains("stddev"));
  const auto& rep = r->summary.sensors.at("acc1");
  EXPECT_EQ(acc1["stddev"]["lever_arm_m"][2].get<double>(), (*rep.lever_arm_stddev_m)[2]);
  EXPECT_EQ(acc1["stddev"]["matrix"][1][1].get<double>(), rep.matrix_stddev(1, 1));
  EXPECT_EQ(acc1["scale"][0].get<double>(), rep.physical.scale[0]);
  EXPECT_TRUE(acc1.contains("nonorthogonality_rad"));
  EXPECT_TRUE(acc1.contains("orientation_euler_rad"));
  EXPECT_TRUE(j.contains("base_tilt_stddev_rad"));
  // Plausible magnitudes: gyro scale known to tens of ppm, lever arm to a fraction of a mm.
  const auto& g = r->summary.sensors.at("gyr2");
  EXPECT_GT(g.scale_stddev[0] / g.physical.scale[0], 5e-6);
  EXPECT_LT(g.scale_stddev[0] / g.physical.scale[0], 5e-4);
  EXPECT_LT(rep.lever_arm_stddev_m->maxCoeff(), 1e-3);
}

TEST(FitEngine, DropsSettlingAfterReferenceChanges) {
  const SyntheticRun run = generate_synthetic_run(options(22, 30.0));
  FitOptions f;
  f.settle_s = 0.5;
  const auto r = fit_calibration(run.log, f);
  ASSERT_TRUE(r);
  // 12 segments: 11 changes × 0.5 s × 250 Hz ≈ 1375 rows.
  EXPECT_NEAR(static_cast<double>(r->summary.settling), 11 * 0.5 * 250, 30.0);
}

TEST(FitEngine, RejectsInvalidOptions) {
  const SyntheticRun run = generate_synthetic_run(options(23, 12.0));
  FitOptions f;
  f.time_offset_s = 0.05;  // outside the ±20 ms bound
  EXPECT_FALSE(fit_calibration(run.log, f));
  EXPECT_EQ(parse_fit_model("seed1"), FitModel::seed1);
  EXPECT_EQ(parse_robust_loss("cauchy"), RobustLoss::cauchy);
  EXPECT_FALSE(parse_fit_model("quadratic"));
  EXPECT_FALSE(fit_calibration(std::span<const RunLog>{}));
}
