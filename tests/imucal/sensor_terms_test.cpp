// The optional sensor terms (gyro g-sensitivity, accelerometer size effect,
// temperature): recovery on synthetic runs within 3σ of the reported standard
// deviation, what leaving them out costs, and their JSON / corrector / validation use.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <imucal/corrector.hpp>
#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/sensor_terms.hpp>
#include <imucal/synthetic.hpp>
#include <imucal/validation.hpp>

using namespace imucal;

namespace {

constexpr double kDegSPerG = kDegToRad / kStandardGravity;  // 1 °/s/g in rad/s per m/s²

// Quantised 4096-count encoders (no periodic error) unless `fine`: a 2^20-count
// encoder, so the reference's own noise does not hide small gyro errors.
SyntheticOptions options(std::uint64_t seed, double duration_s, bool fine = false) {
  SyntheticOptions o;
  o.seed = seed;
  o.sensors = default_imu_truth(seed);
  o.sensors.erase("comp");
  o.schedule = multi_rate_schedule(duration_s);
  o.base_tilt_rad = Eigen::Vector2d(1.5e-3, -0.8e-3);
  if (fine) {
    o.encoder_x.counts_per_rev = o.encoder_y.counts_per_rev = 1 << 20;
    // τ off the row grid: with a noise-free reference, τ ≈ 0 sits on an interpolation
    // knot and Gauss–Newton alternates around it without meeting the step criterion.
    for (auto& [name, s] : o.sensors) s.time_offset_s = 1.3e-3;
  }
  return o;
}

// A g-sensitivity of up to `deg_s_per_g` per element, fixed signs.
Eigen::Matrix3d gsens(double deg_s_per_g, double phase) {
  Eigen::Matrix3d G;
  for (int i = 0; i < 9; ++i) G(i / 3, i % 3) = deg_s_per_g * kDegSPerG * std::sin(1.7 * i + phase + 0.4);
  return G;
}

void add_gsens(SyntheticOptions& o, double deg_s_per_g) {
  o.sensors.at("gyr1").g_sensitivity = gsens(deg_s_per_g, 0.0);
  o.sensors.at("gyr2").g_sensitivity = gsens(deg_s_per_g, 1.0);
}

Eigen::Matrix3d size_effect(double sign) {
  Eigen::Matrix3d d = Eigen::Matrix3d::Zero();
  d.row(1) << 1.5e-3, -2.0e-3 * sign, 0.8e-3;
  d.row(2) << -1.0e-3 * sign, 1.2e-3, 2.5e-3;
  return d;
}

// Datasheet-class temperature coefficients: gyro offset 0.03 °/s/°C and scale
// 200 ppm/°C, accelerometer offset 0.5 mg/°C and scale 150 ppm/°C (signs vary).
void add_temperature(SyntheticOptions& o) {
  int n = 0;
  for (auto& [name, s] : o.sensors) {
    const bool gyro = s.kind == SensorKind::gyro;
    const double off = gyro ? 0.03 * kDegToRad : 0.5e-3 * kStandardGravity;
    const double scale = gyro ? 200e-6 : 150e-6;
    TemperatureModel t;
    t.reference_c = 25.0;
    Eigen::Vector3d sgn(n % 2 ? 1.0 : -1.0, 1.0, n % 3 ? -1.0 : 1.0);
    t.offset.push_back(off * sgn);
    Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
    m.diagonal() = scale * sgn.reverse().cwiseProduct(s.map.M.diagonal());
    t.matrix.push_back(m);
    s.temperature = t;
    ++n;
  }
}

void expect_within_3_sigma(const Eigen::MatrixXd& est, const Eigen::MatrixXd& truth, const Eigen::MatrixXd& sd,
                           const std::string& what) {
  double worst = 0;
  for (Eigen::Index i = 0; i < est.size(); ++i)
    if (sd.data()[i] > 0) worst = std::max(worst, std::abs(est.data()[i] - truth.data()[i]) / sd.data()[i]);
  std::printf("%-22s max |error|/sigma %.2f, max sigma %.3g, max |truth| %.3g\n", what.c_str(), worst, sd.maxCoeff(),
              truth.cwiseAbs().maxCoeff());
  for (Eigen::Index i = 0; i < est.size(); ++i) {
    EXPECT_GT(sd.data()[i], 0.0) << what << "[" << i << "]";
    EXPECT_LE(std::abs(est.data()[i] - truth.data()[i]), 3.0 * sd.data()[i])
        << what << "[" << i << "]: estimate " << est.data()[i] << ", truth " << truth.data()[i] << ", sigma "
        << sd.data()[i];
  }
}

// Runs of the IMU `imu_seed` starting at each temperature; noise seeds from noise_seed.
std::vector<RunLog> temperature_logs(std::initializer_list<double> start_c, std::uint64_t imu_seed,
                                     std::uint64_t noise_seed, double duration_s, Calibration* truth = nullptr) {
  std::vector<RunLog> logs;
  std::uint64_t seed = noise_seed;
  for (double t0 : start_c) {
    SyntheticOptions o = options(imu_seed, duration_s);
    o.seed = seed++;  // same IMU, new noise
    add_temperature(o);
    o.temperature_c = t0;
    o.temperature_rise_c = 2.0;  // self-heating during each run
    o.temperature_time_constant_s = 20.0;
    SyntheticRun run = generate_synthetic_run(o);
    if (truth) *truth = run.truth;
    logs.push_back(std::move(run.log));
  }
  return logs;
}

}  // namespace

TEST(SensorTerms, GyroGSensitivityRecoveredWithinThreeSigma) {
  SyntheticOptions o = options(31, 40.0);
  add_gsens(o, 0.1);
  const SyntheticRun run = generate_synthetic_run(o);
  FitOptions fo;
  fo.terms.gyro_g_sensitivity = true;
  const auto r = fit_calibration(run.log, fo);
  ASSERT_TRUE(r) << r.error().what();
  ASSERT_TRUE(r->summary.usable()) << r->summary.full();
  for (const char* g : {"gyr1", "gyr2"}) {
    const SensorReport& rep = r->summary.sensors.at(g);
    ASSERT_TRUE(rep.terms.g_sensitivity && rep.terms_stddev.g_sensitivity) << g;
    expect_within_3_sigma(*rep.terms.g_sensitivity, o.sensors.at(g).g_sensitivity, *rep.terms_stddev.g_sensitivity, g);
    // σ well below the effect, so the check means something: < 0.03 °/s/g.
    EXPECT_LT(rep.terms_stddev.g_sensitivity->maxCoeff(), 0.03 * kDegSPerG) << g;
    EXPECT_TRUE(std::find(rep.unidentified.begin(), rep.unidentified.end(), "g_sensitivity") == rep.unidentified.end());
  }
  EXPECT_NE(r->summary.full().find("g-sensitivity"), std::string::npos);
  EXPECT_FALSE(r->summary.sensors.at("acc1").terms.g_sensitivity);
}

// 0.1 °/s/g left out of the model: the gyro residual grows visibly. Fine encoder and
// the ramps left out, so the residual is the gyro's own noise and not the
// differentiated reference's (its noise, and its bias where the servo's acceleration
// steps, are ≈ 0.25 °/s rms and would hide a 0.1 °/s effect: ratio ≈ 1.05 there).
TEST(SensorTerms, UnmodelledGSensitivityMakesGyroResidualWorse) {
  SyntheticOptions o = options(32, 40.0, /*fine=*/true);
  add_gsens(o, 0.1);
  const SyntheticRun run = generate_synthetic_run(o);
  FitOptions with;
  with.terms.gyro_g_sensitivity = true;
  with.settle_s = 0.6;
  FitOptions without;
  without.settle_s = 0.6;
  const auto r1 = fit_calibration(run.log, with);
  const auto r0 = fit_calibration(run.log, without);
  ASSERT_TRUE(r1 && r0);
  ASSERT_TRUE(r1->summary.usable()) << r1->summary.full();
  ASSERT_TRUE(r0->summary.usable()) << r0->summary.full();
  const double rms1 = r1->calibration.sensors.at("gyr2").residual.rms.norm();
  const double rms0 = r0->calibration.sensors.at("gyr2").residual.rms.norm();
  EXPECT_GT(rms0 / rms1, 1.15) << "rms without G " << rms0 << ", with G " << rms1;
  std::printf("gyr2 residual rms without G %.3e rad/s, with G %.3e rad/s: ratio %.2f\n", rms0, rms1, rms0 / rms1);
  // Without G the fit is as good as its noise: modelling G on a sensor without it costs nothing.
  SyntheticOptions clean = options(32, 40.0, true);
  const auto rc = fit_calibration(generate_synthetic_run(clean).log, with);
  ASSERT_TRUE(rc);
  EXPECT_NEAR(rc->calibration.sensors.at("gyr2").residual.rms.norm() / rms1, 1.0, 0.05);
}

TEST(SensorTerms, AccelerometerSizeEffectRecoveredWithinThreeSigma) {
  SyntheticOptions o = options(33, 40.0, /*fine=*/true);
  // Smooth angular acceleration (1 Hz speed ripple) carries the arms' information.
  o.ripple_rel = 0.3;
  o.ripple_hz = 1.0;
  o.sensors.at("acc1").size_effect_m = size_effect(1.0);
  o.sensors.at("acc2").size_effect_m = size_effect(-1.0);
  const SyntheticRun run = generate_synthetic_run(o);
  FitOptions fo;
  fo.terms.size_effect = true;
  // The ramps are kept: with the matched filter they no longer bias the arms (≈ 1.5 mm,
  // 3-4 σ, without it, and ≈ 0.3 mm before the cos/sin·α_out products were filtered).
  const auto r = fit_calibration(run.log, fo);
  ASSERT_TRUE(r) << r.error().what();
  ASSERT_TRUE(r->summary.usable()) << r->summary.full();
  for (const char* a : {"acc1", "acc2"}) {
    const SensorReport& rep = r->summary.sensors.at(a);
    ASSERT_TRUE(rep.terms.size_effect_m) << a;
    const Eigen::Matrix<double, 6, 1> est = rep.terms.size_effect_m->bottomRows<2>().transpose().reshaped();
    const Eigen::Matrix<double, 6, 1> sd = rep.terms_stddev.size_effect_m->bottomRows<2>().transpose().reshaped();
    const Eigen::Matrix<double, 6, 1> truth = o.sensors.at(a).size_effect_m.bottomRows<2>().transpose().reshaped();
    expect_within_3_sigma(est, truth, sd, a);
    EXPECT_LT(sd.maxCoeff(), 1.5e-3) << a;  // against arms of 1-2.5 mm
    EXPECT_EQ(rep.terms.size_effect_m->row(0).norm(), 0.0);
    // The common lever arm (the x axis's point) is still recovered.
    EXPECT_LT((*r->calibration.sensors.at(a).lever_arm_m - o.sensors.at(a).lever_arm_m).norm(), 3e-3) << a;
  }
}

// Three runs 10 °C apart (20 °C span, each warming by 2 °C): coefficients within 3σ,
// and at an unseen 30 °C the offset drift left is ≤ 10 % of the uncompensated drift.
TEST(SensorTerms, TemperatureCompensationRemovesOffsetDrift) {
  Calibration truth;
  const std::vector<RunLog> logs = temperature_logs({15.0, 25.0, 35.0}, 41, 41, 30.0, &truth);
  FitOptions fo;
  fo.terms.temperature = true;
  const auto r = fit_calibration(logs, fo);
  ASSERT_TRUE(r) << r.error().what();
  ASSERT_TRUE(r->summary.usable()) << r->summary.full();
  const auto plain = fit_calibration(logs);
  ASSERT_TRUE(plain && plain->summary.usable());
  constexpr double kUnseenC = 30.0;
  for (const auto& [name, sc] : r->calibration.sensors) {
    const SensorReport& rep = r->summary.sensors.at(name);
    ASSERT_TRUE(rep.terms.temperature) << name;
    const TemperatureModel& tm = *rep.terms.temperature;
    const TemperatureModel& ts = *rep.terms_stddev.temperature;
    auto true_terms = sensor_terms(truth.sensors.at(name));
    ASSERT_TRUE(true_terms && true_terms->temperature) << name;
    const TemperatureModel& tt = *true_terms->temperature;
    EXPECT_EQ(tm.column, tt.column);
    EXPECT_GE(tm.min_c, 14.5);
    EXPECT_LE(tm.max_c, 39.0);
    EXPECT_GT(tm.max_c - tm.min_c, 20.0);
    // The fitted reference differs from the truth's: compare in the truth's T_ref.
    expect_within_3_sigma(tm.offset[0], tt.offset[0], ts.offset[0], name + " offset/degC");
    const Eigen::Vector3d s_est = tm.matrix[0].diagonal(), s_sd = ts.matrix[0].diagonal(),
                          s_true = tt.matrix[0].diagonal();
    expect_within_3_sigma(s_est, s_true, s_sd, name + " scale/degC");
    // Offset drift at the unseen temperature (relative to each calibration's own offset
    // at the reference): uncompensated = the truth's drift, compensated = what is left.
    const SensorCalibration& ts_true = truth.sensors.at(name);
    const Eigen::Vector3d b_true = tt.at(ts_true.map, kUnseenC).b;
    const Eigen::Vector3d uncompensated = b_true - plain->calibration.sensors.at(name).map.b;
    const Eigen::Vector3d compensated = b_true - tm.at(sc.map, kUnseenC).b;
    const Eigen::Vector3d drift = b_true - tt.at(ts_true.map, tm.reference_c).b;
    EXPECT_GT(uncompensated.norm(), 0.5 * drift.norm()) << name;
    std::printf("%s at %.0f degC: offset drift uncompensated %.3e, compensated %.3e %s (%.1f %%)\n", name.c_str(),
                kUnseenC, uncompensated.norm(), compensated.norm(), sc.unit.c_str(),
                100 * compensated.norm() / uncompensated.norm());
    EXPECT_LE(compensated.norm(), 0.10 * uncompensated.norm())
        << name << ": left " << compensated.transpose() << " of " << uncompensated.transpose();
  }
  // Held-out run at the unseen temperature: the compensated calibration validates better.
  const std::vector<RunLog> held = temperature_logs({kUnseenC - 1.0}, 41, 77, 20.0);
  const auto v1 = validate_calibration(r->calibration, held[0]);
  const auto v0 = validate_calibration(plain->calibration, held[0]);
  ASSERT_TRUE(v1 && v0);
  EXPECT_TRUE(v1->warnings.empty());
  EXPECT_LT(v1->sensors.at("acc1").errors.rms.norm(), v0->sensors.at("acc1").errors.rms.norm());
}

TEST(SensorTerms, TemperatureFitRefusesLogsAtOneTemperature) {
  SyntheticOptions o = options(34, 20.0);
  const SyntheticRun run = generate_synthetic_run(o);
  FitOptions fo;
  fo.terms.temperature = true;
  const auto r = fit_calibration(run.log, fo);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("several temperatures"), std::string::npos) << r.error().message;
}

TEST(SensorTerms, OptionsValidateDegree) {
  FitOptions fo;
  fo.terms.temperature_degree = 0;
  EXPECT_NE(fo.validate(), "");
  fo.terms.temperature_degree = kMaxTemperatureDegree + 1;
  EXPECT_NE(fo.validate(), "");
  fo.terms.temperature_degree = 2;
  EXPECT_EQ(fo.validate(), "");
}

// JSON round trip of every term, the corrector's M(T)·y + b(T) + G·f, and the
// validation's warning outside the fitted range.
TEST(SensorTerms, JsonCorrectorAndRangeWarning) {
  SensorCalibration g;
  g.kind = SensorKind::gyro;
  g.unit = "rad/s";
  g.map.M = 1e-4 * Eigen::Matrix3d::Identity();
  g.map.b = Eigen::Vector3d(0.01, -0.02, 0.03);
  SensorTerms t;
  t.g_sensitivity = gsens(0.1, 0.3);
  TemperatureModel tm;
  tm.column = "temp_l3g4200d";
  tm.reference_c = 24.0;
  tm.min_c = 14.0, tm.max_c = 36.0;
  tm.offset = {Eigen::Vector3d(1e-4, 2e-4, -3e-4), Eigen::Vector3d(1e-6, 0, 0)};
  tm.matrix = {Eigen::Matrix3d::Identity() * 2e-8, Eigen::Matrix3d::Identity() * 1e-10};
  t.temperature = tm;
  SensorTerms sd = t;
  set_sensor_terms(g, t, &sd);
  Calibration c;
  c.sensors["gyr1"] = g;
  const std::string text = format_calibration(c);
  EXPECT_NE(text.find("\"temperature\""), std::string::npos);
  EXPECT_NE(text.find("\"valid_range_c\""), std::string::npos);
  auto back = parse_calibration(text, "t.json");
  ASSERT_TRUE(back) << back.error().what();
  auto bt = sensor_terms(back->sensors.at("gyr1"));
  ASSERT_TRUE(bt && bt->g_sensitivity && bt->temperature);
  EXPECT_TRUE(bt->g_sensitivity->isApprox(*t.g_sensitivity, 1e-15));
  EXPECT_EQ(bt->temperature->degree(), 2);
  EXPECT_DOUBLE_EQ(bt->temperature->reference_c, 24.0);
  EXPECT_DOUBLE_EQ(bt->temperature->max_c, 36.0);

  const ImuCorrector corr(*back);
  const int s = ImuCorrector::slot("gyr1").value();
  ASSERT_TRUE(corr.has_temperature_model(s) && corr.has_g_sensitivity(s));
  const Eigen::Vector3d raw(1000, -2000, 300), f(0.5, -9.7, 1.0);
  const Eigen::Vector3d expect = tm.at(g.map, 31.0).apply(raw) + *t.g_sensitivity * f;
  EXPECT_LT((corr.apply(s, raw, 31.0, f) - expect).norm(), 1e-12);
  EXPECT_LT((corr.apply(s, raw) - g.map.apply(raw)).norm(), 1e-15);  // at the reference, no G
  EXPECT_TRUE(corr.in_temperature_range(s, 20.0));
  EXPECT_FALSE(corr.in_temperature_range(s, 40.0));

  // A malformed block is rejected by the reader, with its path.
  std::string bad = text;
  bad.replace(bad.find("\"reference_c\": 24.0"), 19, "\"reference_c\": \"x\"");
  auto rb = parse_calibration(bad, "bad.json");
  ASSERT_FALSE(rb);
  EXPECT_NE(rb.error().message.find("sensors.gyr1.temperature.reference_c"), std::string::npos) << rb.error().message;

  // Validation on a run warmer than the fitted range warns.
  SyntheticOptions o = options(35, 12.0);
  o.temperature_c = 44.0;
  const SyntheticRun run = generate_synthetic_run(o);
  Calibration cal = run.truth;
  set_sensor_terms(cal.sensors.at("gyr1"), t);
  std::vector<std::string> logged;
  ValidationOptions vo;
  vo.log = [&](std::string_view w) { logged.emplace_back(w); };
  const auto v = validate_calibration(cal, run.log, vo);
  ASSERT_TRUE(v) << v.error().what();
  ASSERT_EQ(v->warnings.size(), 1u);
  EXPECT_NE(v->warnings[0].find("gyr1"), std::string::npos);
  EXPECT_NE(v->warnings[0].find("outside"), std::string::npos);
  EXPECT_EQ(logged, v->warnings);
}

// The synthetic truth carries the terms into its calibration form, and a fit of the
// truth's own model validates to the noise on a run with every term present.
TEST(SensorTerms, TruthCalibrationCarriesTheTerms) {
  SyntheticOptions o = options(36, 12.0);
  add_gsens(o, 0.1);
  o.sensors.at("acc1").size_effect_m = size_effect(1.0);
  const SyntheticRun run = generate_synthetic_run(o);
  auto t = sensor_terms(run.truth.sensors.at("gyr2"));
  ASSERT_TRUE(t && t->g_sensitivity);
  EXPECT_TRUE(t->g_sensitivity->isApprox(o.sensors.at("gyr2").g_sensitivity));
  auto a = sensor_terms(run.truth.sensors.at("acc1"));
  ASSERT_TRUE(a && a->size_effect_m);
  // The truth validates to the sensors' noise: no model mismatch between generator and reference.
  const auto v = validate_calibration(run.truth, run.log);
  ASSERT_TRUE(v);
  const double acc_sigma = o.sensors.at("acc1").noise_sigma;
  EXPECT_LT(v->sensors.at("acc1").errors.rms.maxCoeff(), 1.5 * acc_sigma + 0.05);
}
