// Ferraris calibration: imucal's own example session against imucal's calibrated
// output (tests/data/imucal-ferraris), and a synthetic session of known truth.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <imucal/ferraris.hpp>
#include <imucal/sensor_terms.hpp>
#include <numbers>
#include <random>
#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using namespace imucal;

const fs::path kDir = fs::path(GIMBALCAL_TEST_DATA_DIR) / "imucal-ferraris";
constexpr double kRateHz = 102.4;  // imucal's examples/basic_ferraris.py
constexpr double kRelTol = 1e-9;   // the acceptance: imucal's numbers to 1e-9 relative

ImuSeries read_session() {
  TableColumns c;
  c.time = 0;  // n_samples
  c.time_scale_s = 1.0 / kRateHz;
  c.gyro = {1, 2, 3};
  c.accel = {4, 5, 6};
  auto s = read_imu_table(kDir / "example_ferraris_session.csv", c);
  EXPECT_TRUE(s) << s.error().what();
  return *s;
}

FerrarisOptions example_options() {
  FerrarisOptions o;
  o.rate_hz = kRateHz;
  return o;
}

// imucal's calibrated rows: n_samples, gyr_x..z (deg/s), acc_x..z (m/s^2).
std::vector<std::array<double, 7>> read_expected() {
  std::ifstream f(kDir / "ferraris_example.csv");
  std::string line;
  std::getline(f, line);
  std::vector<std::array<double, 7>> rows;
  while (std::getline(f, line)) {
    std::array<double, 7> r{};
    std::stringstream ss(line);
    std::string field;
    for (auto& v : r) {
      std::getline(ss, field, ',');
      v = std::stod(field);
    }
    rows.push_back(r);
  }
  return rows;
}

void expect_rel(double got, double want, double tol, const std::string& what) {
  EXPECT_LE(std::abs(got - want), tol * std::abs(want)) << what << ": got " << got << ", imucal " << want;
}

class ImucalExample : public ::testing::Test {
 protected:
  void SetUp() override {
    series = read_session();
    ASSERT_EQ(series.size(), 10376u);
    auto s = read_ferraris_section_list(kDir / "example_ferraris_session_list.json", series.size());
    ASSERT_TRUE(s) << s.error().what();
    sections = *s;
  }
  ImuSeries series;
  FerrarisSections sections;
};

TEST_F(ImucalExample, ImucalFormReproducesImucalOutputTo1e9) {
  auto r = calibrate_ferraris(series, sections, example_options());
  ASSERT_TRUE(r) << r.error().what();
  const auto expected = read_expected();
  ASSERT_EQ(expected.size(), 50u);
  for (std::size_t k = 0; k < expected.size(); ++k) {
    const Eigen::Vector3d a = r->info.calibrate_acc(series.accel_counts[k]);
    const Eigen::Vector3d w = r->info.calibrate_gyr(series.gyro_counts[k], a);
    for (int i = 0; i < 3; ++i) {
      expect_rel(w[i], expected[k][static_cast<std::size_t>(1 + i)], kRelTol, "gyr row " + std::to_string(k));
      expect_rel(a[i], expected[k][static_cast<std::size_t>(4 + i)], kRelTol, "acc row " + std::to_string(k));
    }
  }
}

TEST_F(ImucalExample, CanonicalFormReproducesImucalOutputInSi) {
  auto r = calibrate_ferraris(series, sections, example_options());
  ASSERT_TRUE(r) << r.error().what();
  const auto& acc = r->calibration.sensors.at("acc1");
  const auto& gyr = r->calibration.sensors.at("gyr1");
  EXPECT_EQ(gyr.unit, "rad/s");
  auto terms = sensor_terms(gyr);
  ASSERT_TRUE(terms && terms->g_sensitivity);
  const auto expected = read_expected();
  for (std::size_t k = 0; k < expected.size(); ++k) {
    const Eigen::Vector3d a = acc.map.apply(series.accel_counts[k]);
    const Eigen::Vector3d w = gyr.map.apply(series.gyro_counts[k]) + *terms->g_sensitivity * a;
    for (int i = 0; i < 3; ++i) {
      expect_rel(w[i] * 180.0 / std::numbers::pi, expected[k][static_cast<std::size_t>(1 + i)], kRelTol, "gyr");
      expect_rel(a[i], expected[k][static_cast<std::size_t>(4 + i)], kRelTol, "acc");
    }
  }
}

TEST_F(ImucalExample, LabelColumnGivesTheSameCalibration) {
  std::vector<std::string> labels(series.size());
  for (std::size_t i = 0; i < kFerrarisSectionCount; ++i)
    for (const auto& iv : sections[i])
      for (std::size_t k = iv.begin; k < iv.end; ++k) labels[k] = std::string(kFerrarisSectionNames[i]);
  auto s = ferraris_sections_from_labels(labels);
  ASSERT_TRUE(s) << s.error().what();
  auto a = calibrate_ferraris(series, sections, example_options());
  auto b = calibrate_ferraris(series, *s, example_options());
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->info.K_g, b->info.K_g);
  EXPECT_EQ(a->info.R_a, b->info.R_a);
}

TEST_F(ImucalExample, AutomaticSectionsAgreeWithTheAnnotation) {
  std::vector<std::string> report;
  auto s = find_ferraris_sections(series, example_options(), &report);
  ASSERT_TRUE(s) << s.error().what();
  EXPECT_EQ(report.size(), 10u);  // the detector line and one per section
  auto found = calibrate_ferraris(series, *s, example_options());
  auto annotated = calibrate_ferraris(series, sections, example_options());
  ASSERT_TRUE(found && annotated) << (found ? "" : found.error().what());
  // Poses from another stretch of the same hold: noise of the means (≈ 0.01 m/s^2 over
  // 1 g: 1e-3); rotations bounded by other static samples: the gyro scale to 0.5 %.
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(found->info.K_a(i, i), annotated->info.K_a(i, i), 2e-3);
    EXPECT_NEAR(found->info.K_g(i, i), annotated->info.K_g(i, i), 5e-3 * annotated->info.K_g(i, i));
  }
}

TEST_F(ImucalExample, ImucalJsonRoundTripsAndConverts) {
  auto r = calibrate_ferraris(series, sections, example_options());
  ASSERT_TRUE(r);
  const std::string text = format_imucal_json(r->info);
  EXPECT_TRUE(looks_like_imucal_json(text));
  EXPECT_NE(text.find("\"_format_version\": \"2.0.0\""), std::string::npos);
  EXPECT_NE(text.find("\"cal_type\": \"Ferraris\""), std::string::npos);
  // Exactly the keys of imucal's to_json (dataclass fields in order, then cal_type and
  // _format_version; calibration_info.py _to_list_dict): its from_json passes the rest
  // to FerrarisCalibrationInfo(**fields), which refuses any other key.
  std::size_t at = 0, keys = 0;
  for (const char* k : {"acc_unit", "gyr_unit", "from_acc_unit", "from_gyr_unit", "comment", "K_a", "R_a", "b_a", "K_g",
                        "R_g", "K_ga", "b_g", "cal_type", "_format_version"}) {
    const std::size_t p = text.find("\n    \"" + std::string(k) + "\": ");
    ASSERT_NE(p, std::string::npos) << k;
    EXPECT_GT(p, at) << k << " out of imucal's order";
    at = p;
  }
  for (std::size_t p = text.find("\n    \""); p != std::string::npos; p = text.find("\n    \"", p + 1)) ++keys;
  EXPECT_EQ(keys, 14u);
  EXPECT_NE(text.find("\"comment\": null"), std::string::npos);
  auto back = parse_imucal_json(text, "mem");
  ASSERT_TRUE(back) << back.error().what();
  EXPECT_TRUE(back->K_ga.isApprox(r->info.K_ga, 1e-15));
  EXPECT_EQ(back->from_gyr_unit, "deg/s");
  const Calibration c = calibration_from_imucal(*back);
  EXPECT_TRUE(c.sensors.at("gyr1").map.M.isApprox(r->calibration.sensors.at("gyr1").map.M, 1e-14));
  EXPECT_FALSE(c.notes.empty());
  auto form = imucal_form(r->calibration);
  ASSERT_TRUE(form);
  EXPECT_TRUE(form->R_g.isApprox(r->info.R_g, 1e-15));
}

TEST_F(ImucalExample, RefusesARotationFarFrom360) {
  FerrarisOptions o = example_options();
  o.rate_hz = kRateHz / 2;  // every turn integrates to about 720 deg
  auto r = calibrate_ferraris(series, sections, o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("rotation x_rot turns"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("far from the expected 360 deg"), std::string::npos);
}

TEST(FerrarisSectionList, RefusesMissingUnknownAndOutOfRangeSections) {
  const std::string ok_rest =
      R"("x_a":{"start":10,"end":20},"y_p":{"start":20,"end":30},"y_a":{"start":30,"end":40},)"
      R"("z_p":{"start":40,"end":50},"z_a":{"start":50,"end":60},"x_rot":{"start":60,"end":70},)"
      R"("y_rot":{"start":70,"end":80},"z_rot":{"start":80,"end":90})";
  auto ok = parse_ferraris_section_list("{\"x_p\":{\"start\":0,\"end\":10}," + ok_rest + "}", "l.json", 100);
  ASSERT_TRUE(ok) << ok.error().what();
  EXPECT_EQ((*ok)[8][0].begin, 80u);
  auto missing = parse_ferraris_section_list("{" + ok_rest + "}", "l.json", 100);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().message, "l.json: section x_p is missing");
  auto unknown = parse_ferraris_section_list("{\"x_up\":{\"start\":0,\"end\":10}," + ok_rest + "}", "l.json", 100);
  ASSERT_FALSE(unknown);
  EXPECT_EQ(unknown.error().message,
            "l.json: unknown section \"x_up\" (expected x_p, x_a, y_p, y_a, z_p, z_a, x_rot, y_rot, z_rot)");
  auto outside = parse_ferraris_section_list("{\"x_p\":{\"start\":0,\"end\":10}," + ok_rest + "}", "l.json", 85);
  ASSERT_FALSE(outside);
  EXPECT_EQ(outside.error().message, "l.json: section z_rot ends at sample 90, after the recording's 85 samples");
  std::vector<std::string> labels(5, "x_p");
  labels[3] = "X_P";
  auto bad_label = ferraris_sections_from_labels(labels);
  ASSERT_FALSE(bad_label);
  EXPECT_NE(bad_label.error().message.find("unknown section label \"X_P\" at sample 3"), std::string::npos);
}

// The parameters the synthetic sessions are made with, in imucal's form.
struct SyntheticTruth {
  static Eigen::Matrix3d unit_rows(Eigen::Matrix3d m) {
    for (int i = 0; i < 3; ++i) m.row(i).normalize();
    return m;
  }
  Eigen::Matrix3d K_a = Eigen::Vector3d(1.02, 0.97, 1.005).asDiagonal();
  Eigen::Matrix3d R_a = unit_rows((Eigen::Matrix3d() << 1, 0.01, -0.02, 0.005, 1, 0.015, -0.01, 0.02, 1).finished());
  Eigen::Vector3d b_a{0.3, -0.2, 0.5};
  Eigen::Matrix3d K_g = Eigen::Vector3d(0.95, 1.03, 1.01).asDiagonal();
  Eigen::Matrix3d R_g = unit_rows((Eigen::Matrix3d() << 1, -0.01, 0.02, 0.01, 1, -0.005, 0.003, 0.02, 1).finished());
  Eigen::Vector3d b_g{-0.6, 0.35, 0.1};
  Eigen::Matrix3d K_ga = (Eigen::Matrix3d() << 4e-4, -5e-4, 1e-4, 3e-4, 5e-4, 6e-4, 1e-4, -9e-5, 2e-4).finished();
};

// A session built from imucal's model with a known truth: the closed form recovers it
// to rounding (no noise: the equations are exact for this motion).
TEST(FerrarisSynthetic, RecoversKnownParameters) {
  const double g = 9.81, rate = 100.0;
  const SyntheticTruth truth;
  const auto& [K_a, R_a, b_a, K_g, R_g, b_g, K_ga] = truth;

  ImuSeries s;
  FerrarisSections sec;
  auto add = [&](std::size_t section, const Eigen::Vector3d& a, const Eigen::Vector3d& w, std::size_t n) {
    const std::size_t start = s.size();
    for (std::size_t k = 0; k < n; ++k) {
      s.t_s.push_back(static_cast<double>(s.size()) / rate);
      s.accel_counts.push_back(K_a * R_a * a + b_a);
      s.gyro_counts.push_back(K_g * R_g * w + K_ga * a + b_g);
    }
    sec[section].push_back({start, s.size()});
  };
  for (int axis = 0; axis < 3; ++axis) {
    add(static_cast<std::size_t>(2 * axis), g * Eigen::Vector3d::Unit(axis), Eigen::Vector3d::Zero(), 300);
    add(static_cast<std::size_t>(2 * axis + 1), -g * Eigen::Vector3d::Unit(axis), Eigen::Vector3d::Zero(), 300);
  }
  for (int axis = 0; axis < 3; ++axis)  // −360° in 4 s, in the axis' +g pose
    add(static_cast<std::size_t>(6 + axis), g * Eigen::Vector3d::Unit(axis), -90.0 * Eigen::Vector3d::Unit(axis), 400);

  FerrarisOptions o;
  o.rate_hz = rate;
  auto r = calibrate_ferraris(s, sec, o);
  ASSERT_TRUE(r) << r.error().what();
  constexpr double kTol = 1e-12;  // rounding of a few hundred sums of O(10) values
  EXPECT_TRUE(r->info.K_a.isApprox(K_a, kTol));
  EXPECT_TRUE(r->info.R_a.isApprox(R_a, kTol));
  EXPECT_TRUE(r->info.b_a.isApprox(b_a, kTol));
  EXPECT_TRUE(r->info.K_g.isApprox(K_g, kTol));
  EXPECT_TRUE(r->info.R_g.isApprox(R_g, kTol));
  EXPECT_TRUE(r->info.b_g.isApprox(b_g, kTol));
  EXPECT_TRUE(r->info.K_ga.isApprox(K_ga, 1e-9)) << r->info.K_ga;  // a difference of poses / 2g
  EXPECT_TRUE(r->warnings.empty());
  // In our form the gyro of a rotation sample gives back −90 deg/s in rad/s.
  const auto& gyr = r->calibration.sensors.at("gyr1");
  const auto& acc = r->calibration.sensors.at("acc1");
  const std::size_t k = sec[6][0].begin + 5;
  const Eigen::Vector3d a = acc.map.apply(s.accel_counts[k]);
  const Eigen::Vector3d w = gyr.map.apply(s.gyro_counts[k]) + *sensor_terms(gyr)->g_sensitivity * a;
  EXPECT_NEAR(a[0], g, 1e-12);
  EXPECT_NEAR(w[0], -90.0 * std::numbers::pi / 180.0, 1e-12);
  EXPECT_NEAR(w.tail<2>().norm(), 0.0, 1e-12);
}

}  // namespace

namespace {

// A noisy 100 Hz session of imucal's model with a known truth, holds of 60 s joined by
// flips: the detector finds the planted sections and the closed form recovers the truth
// to what the noise allows.
TEST(FerrarisSynthetic, FindsTheSectionsAndRecoversTheTruthUnderNoise) {
  using namespace imucal;
  const double g = 9.81, rate = 100.0, acc_sigma = 0.02, gyr_sigma = 0.05;  // m/s^2, deg/s per sample
  const SyntheticTruth truth;
  const auto& [K_a, R_a, b_a, K_g, R_g, b_g, K_ga] = truth;
  std::mt19937 rng(11);
  std::normal_distribution<double> na(0.0, acc_sigma), ng(0.0, gyr_sigma);
  ImuSeries s;
  FerrarisSections planted;
  auto push = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& w) {
    s.t_s.push_back(static_cast<double>(s.size()) / rate);
    s.accel_counts.push_back(K_a * R_a * a + b_a + Eigen::Vector3d(na(rng), na(rng), na(rng)));
    s.gyro_counts.push_back(K_g * R_g * w + K_ga * a + b_g + Eigen::Vector3d(ng(rng), ng(rng), ng(rng)));
  };
  auto hold = [&](int section, const Eigen::Vector3d& a, double seconds) {
    const std::size_t b = s.size();
    for (int k = 0; k < static_cast<int>(seconds * rate); ++k) push(a, Eigen::Vector3d::Zero());
    if (section >= 0) planted[static_cast<std::size_t>(section)].push_back({b, s.size()});
  };
  auto flip = [&](const Eigen::Vector3d& from, const Eigen::Vector3d& to) {  // 4 s, a physical turn
    const double angle = std::acos(std::clamp(from.normalized().dot(to.normalized()), -1.0, 1.0));
    Eigen::Vector3d axis = from.cross(to);
    axis = axis.norm() < 1e-9 ? from.unitOrthogonal() : axis.normalized();
    for (int k = 0; k < 400; ++k)  // gravity in the sensor turns by +angle: the sensor by −angle
      push(Eigen::AngleAxisd(angle * (k + 0.5) / 400, axis) * from, -axis * angle / 4.0 * 180.0 / std::numbers::pi);
  };
  Eigen::Vector3d last = g * Eigen::Vector3d::UnitZ();
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d up = g * Eigen::Vector3d::Unit(i);
    if (i > 0) flip(last, up);
    hold(2 * i, up, 60);
    const std::size_t b = s.size();
    for (int k = 0; k < 800; ++k) push(up, -45.0 * Eigen::Vector3d::Unit(i));  // −360 deg in 8 s
    planted[static_cast<std::size_t>(6 + i)].push_back({b, s.size()});
    hold(-1, up, 10);
    flip(up, -up);
    hold(2 * i + 1, -up, 60);
    last = -up;
  }
  FerrarisOptions o;
  o.rate_hz = rate;
  auto found = find_ferraris_sections(s, o);
  ASSERT_TRUE(found) << found.error().what();
  for (std::size_t p = 0; p < 6; ++p) {  // inside the planted hold, most of it
    ASSERT_EQ((*found)[p].size(), 1u);
    EXPECT_GE((*found)[p][0].begin, planted[p][0].begin) << kFerrarisSectionNames[p];
    EXPECT_LE((*found)[p][0].end, planted[p][0].end) << kFerrarisSectionNames[p];
    EXPECT_GT((*found)[p][0].size(), 5500u) << kFerrarisSectionNames[p];
  }
  for (std::size_t r = 6; r < 9; ++r) {  // the turn and at most the variance window's 1 s either side
    const auto& f = (*found)[r][0];
    EXPECT_LE(f.begin, planted[r][0].begin) << kFerrarisSectionNames[r];
    EXPECT_GE(f.end, planted[r][0].end) << kFerrarisSectionNames[r];
    EXPECT_LE(f.size(), planted[r][0].size() + 200) << kFerrarisSectionNames[r];
  }
  auto res = calibrate_ferraris(s, *found, o);
  ASSERT_TRUE(res) << res.error().what();
  // Tolerances at about 6 sigma of the noise: a pose mean of ≥ 5500 samples has
  // sigma 0.02/sqrt(5500) = 2.7e-4 m/s^2, so K_a and R_a (a difference of two means over
  // 2g) 2e-5 and b_a 2e-4; a turn sums ≤ 1000 samples of 0.05 deg/s over the rate:
  // 0.016 deg of 360, 4.4e-5, so K_g and R_g 3e-4; b_g a mean of 33000 samples,
  // 0.05/sqrt(33000) = 2.8e-4 deg/s, so 1.7e-3; K_ga two gyro means over 2g:
  // 0.05/sqrt(5500)·sqrt(2)/19.6 = 4.8e-5, so 3e-4.
  const Eigen::Matrix3d dKa = res->info.K_a - K_a, dRa = res->info.R_a - R_a;
  EXPECT_LT(dKa.cwiseAbs().maxCoeff(), 1.2e-4) << dKa;
  EXPECT_LT(dRa.cwiseAbs().maxCoeff(), 1.2e-4) << dRa;
  EXPECT_LT((res->info.b_a - b_a).cwiseAbs().maxCoeff(), 1.2e-3);
  EXPECT_LT((res->info.K_g - K_g).cwiseAbs().maxCoeff(), 3e-4) << res->info.K_g;
  EXPECT_LT((res->info.R_g - R_g).cwiseAbs().maxCoeff(), 3e-4) << res->info.R_g;
  EXPECT_LT((res->info.b_g - b_g).cwiseAbs().maxCoeff(), 1.7e-3) << res->info.b_g.transpose();
  EXPECT_LT((res->info.K_ga - K_ga).cwiseAbs().maxCoeff(), 3e-4) << res->info.K_ga;
}

}  // namespace
