#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <imucal/encoder.hpp>
#include <imucal/encoder_lut.hpp>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

using imucal::EncoderLut;
using imucal::EncoderLutOptions;
using imucal::EncoderModel;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr double kDegPerCount = 360.0 / 4096;

// The acceptance figure of the issue: compensated absolute angle error, RMS.
constexpr double kAcceptanceRmsDeg = 0.05;
// The seed reported 0.15° after its table on the real gimbal; its procedure on the
// same synthetic run must do at least that well.
constexpr double kSeedBoundRmsDeg = 0.15;

// A magnet-misalignment error of ≈ 2° peak over harmonics 1–3 (sensor-defaults.md:
// ≈ ±1.4° once-per-rev when misaligned, ±0.5° twice-per-rev), with 0.06° rms
// transition noise and 4096-count quantisation.
EncoderModel misaligned_encoder() {
  EncoderModel m;
  m.harmonics = {{1, 1.4 / kDegPerRad, 0.3}, {2, 0.5 / kDegPerRad, 1.1}, {3, 0.2 / kDegPerRad, -2.0}};
  m.noise_rms_rad = 0.06 / kDegPerRad;
  return m;
}

struct RunSpec {
  std::uint64_t seed = 1;
  double rate_deg_s = 60;
  double duration_s = 60;
  double sample_hz = 250;
  double ripple_fraction = 0.015;  // rate ripple amplitude / rate
  double ripple_hz = 0.41;         // 2.46 × the rotation frequency at 60 °/s: no harmonic
  double walk_rate_std_deg_s = 0.1;  // Ornstein–Uhlenbeck rate wander…
  double walk_tau_s = 3.0;           // …with this correlation time
  double start_deg = 37.0;
  bool wrap = true;  // readings wrapped to [0, 360) as the servo sends them
};

struct SyntheticRun {
  std::vector<double> t_s, angle_deg, true_deg;
};

// True motion: constant rate + sinusoidal rate ripple + a small random rate wander,
// read through the encoder model.
SyntheticRun make_run(const EncoderModel& enc, const RunSpec& s) {
  std::mt19937_64 rng(s.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double dt = 1.0 / s.sample_hz;
  const auto n = static_cast<std::size_t>(s.duration_s * s.sample_hz);
  const double ripple_amp_deg = s.ripple_fraction * s.rate_deg_s / (2 * kPi * s.ripple_hz);
  SyntheticRun r;
  double walk_rate = 0, walk_angle = 0;
  const double a = std::exp(-dt / s.walk_tau_s);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    const double theta_deg = s.start_deg + s.rate_deg_s * t -
                             ripple_amp_deg * std::cos(2 * kPi * s.ripple_hz * t + 0.7) + walk_angle;
    walk_angle += walk_rate * dt;
    walk_rate = a * walk_rate + s.walk_rate_std_deg_s * std::sqrt(1 - a * a) * gauss(rng);
    const std::int32_t c = enc.read_counts(theta_deg / kDegPerRad, &rng);
    r.t_s.push_back(t);
    r.true_deg.push_back(theta_deg);
    r.angle_deg.push_back(c * kDegPerCount);
  }
  if (!s.wrap) {
    std::vector<double> rad(r.angle_deg.size());
    for (std::size_t i = 0; i < rad.size(); ++i) rad[i] = r.angle_deg[i] / kDegPerRad;
    imucal::detail::unwrap_rad(rad);
    for (std::size_t i = 0; i < rad.size(); ++i) r.angle_deg[i] = rad[i] * kDegPerRad;
  }
  return r;
}

double wrap180(double d) { return d - 360.0 * std::floor((d + 180.0) / 360.0); }

double rms_about_mean(const std::vector<double>& v) {
  const double m = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size()));
}

// Systematic compensated absolute angle error: noise-free readings of a dense grid
// of true angles, corrected, minus the truth, the (unobservable) mean removed. It
// includes the 4096-count quantisation (0.025° rms) but not the transition noise,
// which no table can remove.
double compensated_error_rms_deg(const EncoderModel& enc, const EncoderLut& lut, bool firmware) {
  EncoderModel clean = enc;
  clean.noise_rms_rad = 0;
  std::vector<double> err;
  constexpr int kGrid = 4096 * 8;
  for (int i = 0; i < kGrid; ++i) {
    const double theta_deg = 360.0 * (i + 0.5) / kGrid;
    const std::int32_t c = clean.read_counts(theta_deg / kDegPerRad, nullptr);
    const double corrected = firmware ? lut.correct_counts_firmware(c) * kDegPerCount : lut.correct_counts(c) * kDegPerCount;
    err.push_back(wrap180(corrected - theta_deg));
  }
  return rms_about_mean(err);
}

EncoderLut synthesised_table(double a1_deg, double a2_deg) {
  std::vector<double> e(4096);
  for (int j = 0; j < 4096; ++j) {
    const double phi = 2 * kPi * j / 4096;
    e[static_cast<std::size_t>(j)] = (a1_deg * std::sin(phi + 0.5) + a2_deg * std::cos(2 * phi)) / kDegPerCount;
  }
  return EncoderLut(std::move(e), {"synthetic.csv", "x", "test", ""});
}

std::filesystem::path temp_path(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("encoder_lut_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" + name);
}

// ------------------------------------------------------------------------------
TEST(EncoderLut, IdentityTableLeavesReadingsUnchanged) {
  const EncoderLut lut;
  EXPECT_EQ(lut.counts_per_rev(), 4096);
  EXPECT_TRUE(lut.is_identity());
  EXPECT_DOUBLE_EQ(lut.correct_counts(1234), 1234.0);
  EXPECT_EQ(lut.correct_counts_firmware(-5), -5);
  EXPECT_DOUBLE_EQ(lut.correct_deg(725.3), 725.3);
  EXPECT_DOUBLE_EQ(lut.error_slope(10.0), 0.0);
}

TEST(EncoderLut, CorrectDegInterpolatesBetweenEntriesAndKeepsUnwrappedPart) {
  std::vector<double> e(4096, 0.0);
  e[10] = 2.0;
  e[11] = 4.0;
  e[4095] = -1.0;
  const EncoderLut lut(e);
  // Integer readings return the entry exactly: corrected = reading − e(reading).
  EXPECT_NEAR(lut.correct_deg(10 * kDegPerCount), (10 - 2.0) * kDegPerCount, 1e-12);
  // Half-way between entries 10 and 11: e = 3 counts.
  EXPECT_NEAR(lut.error_deg(10.5 * kDegPerCount), 3.0 * kDegPerCount, 1e-12);
  // Two revolutions further and one back: same error, unwrapped part kept.
  EXPECT_NEAR(lut.correct_deg(720 + 10.5 * kDegPerCount), 720 + 7.5 * kDegPerCount, 1e-9);
  EXPECT_NEAR(lut.correct_deg(-360 + 10.5 * kDegPerCount), -360 + 7.5 * kDegPerCount, 1e-9);
  // Between the last entry and entry 0 (the wrap): e = −0.5 counts.
  EXPECT_NEAR(lut.error_deg(4095.5 * kDegPerCount), -0.5 * kDegPerCount, 1e-12);
  EXPECT_NEAR(lut.error_deg(-0.5 * kDegPerCount), -0.5 * kDegPerCount, 1e-12);
  EXPECT_NEAR(lut.error_slope(10.2 * kDegPerCount), 2.0, 1e-12);
  EXPECT_NEAR(lut.correct_rate_deg_s(10.2 * kDegPerCount, 60.0), 60.0 * (1 - 2.0), 1e-12);
  EXPECT_TRUE(std::isnan(lut.correct_deg(std::numeric_limits<double>::quiet_NaN())));
}

TEST(EncoderLut, CorrectCountsWrapsNegativeAndUnwrappedReadings) {
  std::vector<double> e(4096, 0.0);
  e[5] = 1.6;
  e[4091] = -2.4;
  const EncoderLut lut(e);
  EXPECT_DOUBLE_EQ(lut.correct_counts(5), 5 - 1.6);
  EXPECT_DOUBLE_EQ(lut.correct_counts(4096 * 3 + 5), 4096 * 3 + 5 - 1.6);
  EXPECT_DOUBLE_EQ(lut.correct_counts(-5), -5 + 2.4);  // −5 ≡ 4091
  EXPECT_EQ(lut.correct_counts_firmware(5), 3);        // round(1.6) = 2
  EXPECT_EQ(lut.correct_counts_firmware(-5), -3);      // round(−2.4) = −2
  EXPECT_EQ(lut.quantised_counts()[5], 2);
}

TEST(EncoderLut, RejectsNonFiniteOrOversizedEntries) {
  EXPECT_THROW(EncoderLut(std::vector<double>(4, 0.0)), std::invalid_argument);
  std::vector<double> e(4096, 0.0);
  e[7] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(EncoderLut{e}, std::invalid_argument);
  e[7] = 40000;
  EXPECT_THROW(EncoderLut{e}, std::invalid_argument);
}

TEST(EncoderLut, HarmonicsOfASynthesisedTableMatchItsAmplitudes) {
  const EncoderLut lut = synthesised_table(1.2, 0.4);
  const auto h = lut.harmonics(3);
  ASSERT_EQ(h.size(), 3u);
  EXPECT_NEAR(h[0].amplitude_deg(), 1.2, 1e-9);
  EXPECT_NEAR(h[0].phase_rad(), 0.5, 1e-9);
  EXPECT_NEAR(h[1].amplitude_deg(), 0.4, 1e-9);
  EXPECT_NEAR(h[1].cos_deg, 0.4, 1e-9);
  EXPECT_NEAR(h[2].amplitude_deg(), 0.0, 1e-9);
  EXPECT_THROW((void)lut.harmonics(0), std::invalid_argument);
}

TEST(EncoderLut, Crc16MatchesTheCcittFalseCheckValue) {
  const std::string check = "123456789";
  const std::vector<std::uint8_t> bytes(check.begin(), check.end());
  EXPECT_EQ(imucal::detail::crc16_ccitt(bytes), 0x29B1);
  // Table CRC is over big-endian int16: a table with entry 0 = 1 → bytes 00 01 00 00 …
  std::vector<double> e(8, 0.0);
  e[0] = 1;
  std::vector<std::uint8_t> expect(16, 0);
  expect[1] = 1;
  EXPECT_EQ(EncoderLut(e).crc16(), imucal::detail::crc16_ccitt(expect));
}

TEST(ApplyLutToAngles, CorrectsAColumnAndKeepsNaN) {
  const EncoderLut lut = synthesised_table(1.0, 0.0);
  std::vector<double> col = {0.0, 90.0, std::numeric_limits<double>::quiet_NaN(), 450.0};
  imucal::apply_lut_to_angles(col, lut);
  EXPECT_NEAR(col[0], -std::sin(0.5), 1e-3);
  EXPECT_NEAR(col[1], 90.0 - std::sin(kPi / 2 + 0.5), 1e-3);
  EXPECT_TRUE(std::isnan(col[2]));
  EXPECT_NEAR(col[3], 450.0 - std::sin(kPi / 2 + 0.5), 1e-3);
}

// ------------------------------------------------------------------------------
TEST(EncoderLutCsv, RoundTripIsExact) {
  const EncoderLut lut = synthesised_table(1.37, -0.21);
  const std::string text = imucal::format_lut_csv(lut);
  EXPECT_EQ(text.rfind("# format: encoder-lut/1\n", 0), 0u);
  EXPECT_NE(text.find("\ncount,correction_counts,correction_deg\n"), std::string::npos);
  auto back = imucal::parse_lut_csv(text, "t.csv");
  ASSERT_TRUE(back) << back.error().what();
  ASSERT_EQ(back->counts_per_rev(), 4096);
  for (int i = 0; i < 4096; ++i)
    ASSERT_EQ(back->correction_counts()[static_cast<std::size_t>(i)], lut.correction_counts()[static_cast<std::size_t>(i)]) << i;
  EXPECT_EQ(back->provenance().source_run, "synthetic.csv");
  EXPECT_EQ(back->provenance().axis, "x");
  EXPECT_EQ(back->crc16(), lut.crc16());

  const auto path = temp_path("lut.csv");
  ASSERT_TRUE(imucal::write_lut_csv(path, lut));
  auto from_file = imucal::read_lut_csv(path);
  ASSERT_TRUE(from_file) << from_file.error().what();
  EXPECT_EQ(from_file->crc16(), lut.crc16());
  std::filesystem::remove(path);
}

TEST(EncoderLutCsv, AcceptsCrlfAndNoMetadata) {
  std::string text = "count,correction_counts,correction_deg\r\n";
  for (int i = 0; i < 8; ++i) text += std::to_string(i) + "," + std::to_string(i) + "," + std::to_string(i * 45.0) + "\r\n";
  auto lut = imucal::parse_lut_csv(text, "small.csv", 0);
  ASSERT_TRUE(lut) << lut.error().what();
  EXPECT_EQ(lut->counts_per_rev(), 8);
  EXPECT_DOUBLE_EQ(lut->correction_counts()[3], 3.0);
}

struct CsvCase {
  const char* what;
  std::string text;
  imucal::Errc code;
  std::size_t line;
  const char* message_part;
};

TEST(EncoderLutCsv, ErrorsNameFileAndLine) {
  const std::string good = imucal::format_lut_csv(EncoderLut());
  auto replace_line = [&](int line_1based, const std::string& with) {
    std::istringstream in(good);
    std::string out, l;
    for (int n = 1; std::getline(in, l); ++n) out += (n == line_1based ? with : l) + "\n";
    return out;
  };
  // Lines: 1 format, 2 counts_per_rev, 3 crc16, 4 header, 5 → count 0.
  const std::vector<CsvCase> cases = {
      {"bad header", replace_line(4, "count;correction"), imucal::Errc::parse_error, 4, "expected the header"},
      {"count out of sequence", replace_line(7, "3,0,0"), imucal::Errc::parse_error, 7, "out of sequence"},
      {"not a number", replace_line(6, "1,abc,0"), imucal::Errc::parse_error, 6, "correction_counts 'abc'"},
      {"degree column disagrees", replace_line(6, "1,0,0.5"), imucal::Errc::invalid_data, 6, "disagrees"},
      {"too many fields", replace_line(6, "1,0,0,9"), imucal::Errc::parse_error, 6, "more than 3 fields"},
      {"wrong format", replace_line(1, "# format: encoder-lut/9"), imucal::Errc::unsupported, 1, "not encoder-lut/1"},
      {"crc mismatch", replace_line(6, "1,1,0.087890625"), imucal::Errc::invalid_data, 0, "crc16"},
      {"short table", good.substr(0, good.find("\n100,")), imucal::Errc::invalid_data, 0, "rows but counts_per_rev"},
  };
  for (const auto& c : cases) {
    auto r = imucal::parse_lut_csv(c.text, "tab.csv");
    ASSERT_FALSE(r) << c.what;
    EXPECT_EQ(r.error().code, c.code) << c.what << ": " << r.error().what();
    EXPECT_EQ(r.error().file, "tab.csv") << c.what;
    if (c.line) {
      EXPECT_EQ(r.error().line, c.line) << c.what << ": " << r.error().what();
    }
    EXPECT_NE(r.error().what().find(c.message_part), std::string::npos) << c.what << ": " << r.error().what();
    if (c.line) {
      EXPECT_EQ(r.error().what().rfind("tab.csv:" + std::to_string(c.line), 0), 0u) << r.error().what();
    }
  }
  auto missing = imucal::read_lut_csv(temp_path("does-not-exist.csv"));
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, imucal::Errc::io_error);
}

// ------------------------------------------------------------------------------
TEST(EncoderLutCHeader, RoundTripKeepsTheQuantisedTable) {
  const EncoderLut lut = synthesised_table(1.4, 0.5);
  imucal::LutHeaderOptions opt;
  opt.symbol = "servo_x_encoder_lut";
  const std::string h = imucal::format_lut_c_header(lut, opt);
  EXPECT_NE(h.find("#include <stdint.h>"), std::string::npos);
  EXPECT_NE(h.find("#define SERVO_X_ENCODER_LUT_SIZE 4096"), std::string::npos);
  EXPECT_NE(h.find("static const int16_t servo_x_encoder_lut[SERVO_X_ENCODER_LUT_SIZE] = {"), std::string::npos);
  EXPECT_NE(h.find("Source run: synthetic.csv"), std::string::npos);
  EXPECT_NE(h.find("Estimator: test"), std::string::npos);
  EXPECT_NE(h.find("encoder counts, 4096 per revolution"), std::string::npos);
  char crc[16];
  std::snprintf(crc, sizeof crc, "0x%04Xu", lut.crc16());
  EXPECT_NE(h.find(std::string("#define SERVO_X_ENCODER_LUT_CRC16 ") + crc), std::string::npos);
  EXPECT_EQ(h, imucal::format_lut_c_header(lut, opt)) << "the header must be deterministic (no date)";

  auto back = imucal::parse_lut_c_header(h, "lut.h");
  ASSERT_TRUE(back) << back.error().what();
  for (int i = 0; i < 4096; ++i) {
    ASSERT_EQ(back->quantised_counts()[static_cast<std::size_t>(i)], lut.quantised_counts()[static_cast<std::size_t>(i)]) << i;
    ASSERT_EQ(back->correction_counts()[static_cast<std::size_t>(i)], lut.quantised_counts()[static_cast<std::size_t>(i)]);
  }
  const auto path = temp_path("lut.h");
  ASSERT_TRUE(imucal::write_lut_c_header(path, lut, opt));
  auto from_file = imucal::read_lut_c_header(path);
  ASSERT_TRUE(from_file) << from_file.error().what();
  EXPECT_EQ(from_file->crc16(), lut.crc16());
  std::filesystem::remove(path);
}

TEST(EncoderLutCHeader, CorruptedEntryFailsTheCrcAndNamesTheLine) {
  std::string h = imucal::format_lut_c_header(synthesised_table(1.4, 0.5));
  const std::size_t open = h.find('{');
  const std::size_t first = h.find_first_of("-0123456789", open);
  const std::size_t end = h.find(',', first);
  std::string corrupted = h;
  corrupted.replace(first, end - first, "999");
  auto r = imucal::parse_lut_c_header(corrupted, "lut.h");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, imucal::Errc::invalid_data);
  EXPECT_NE(r.error().message.find("CRC"), std::string::npos) << r.error().what();

  corrupted = h;
  corrupted.replace(first, end - first, "40000");
  r = imucal::parse_lut_c_header(corrupted, "lut.h");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, imucal::Errc::parse_error);
  const auto line = static_cast<std::size_t>(std::count(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(first), '\n')) + 1;
  EXPECT_EQ(r.error().line, line) << r.error().what();

  corrupted = h;
  corrupted.erase(first, end - first + 1);  // one entry fewer
  r = imucal::parse_lut_c_header(corrupted, "lut.h");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("4095 table entries"), std::string::npos) << r.error().what();
}

TEST(EncoderLutCHeader, RejectsASymbolThatIsNoCIdentifier) {
  imucal::LutHeaderOptions opt;
  opt.symbol = "9lut";
  EXPECT_FALSE(opt.validate().empty());
  opt.symbol = "lut-x";
  EXPECT_FALSE(opt.validate().empty());
  EXPECT_THROW((void)imucal::format_lut_c_header(EncoderLut(), opt), std::invalid_argument);
  opt.symbol = "lut_x";
  EXPECT_TRUE(opt.validate().empty());
}

// ------------------------------------------------------------------------------
// Acceptance: 2° error over harmonics 1–3, 1.5 % rate ripple at a non-harmonic
// frequency plus rate wander, 0.06° noise, 4096 counts; 60 °/s for 60 s at 250 Hz.
TEST(FourierEstimator, CompensatedAngleErrorWithinAcceptanceUnderSpeedRipple) {
  const EncoderModel enc = misaligned_encoder();
  const EncoderLut raw;
  const double raw_rms = compensated_error_rms_deg(enc, raw, true);
  EXPECT_GT(raw_rms, 1.0);  // the uncompensated encoder: ≈ 1.06° rms, ≈ 2° peak

  for (std::uint64_t seed : {1u, 2u, 3u}) {
    RunSpec spec;
    spec.seed = seed;
    const SyntheticRun run = make_run(enc, spec);
    auto est = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
    ASSERT_TRUE(est) << est.error().what();
    EXPECT_TRUE(est->converged);
    const double err = compensated_error_rms_deg(enc, est->lut, false);
    const double err_fw = compensated_error_rms_deg(enc, est->lut, true);
    std::printf("seed %llu: fourier compensated error %.4f deg rms (int16 firmware table %.4f), raw %.4f\n",
                static_cast<unsigned long long>(seed), err, err_fw, raw_rms);
    EXPECT_LE(err, kAcceptanceRmsDeg) << "seed " << seed;
    EXPECT_LE(err_fw, kAcceptanceRmsDeg) << "seed " << seed;
  }
}

TEST(FourierEstimator, RecoversTheHarmonicsOfTheError) {
  const EncoderModel enc = misaligned_encoder();
  const SyntheticRun run = make_run(enc, {});
  auto est = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
  ASSERT_TRUE(est) << est.error().what();
  ASSERT_EQ(est->harmonics.size(), 8u);
  // The table is e as a function of the reading; to first order its harmonics are
  // those of the forward model, with cross terms of order a_i·a_j ≈ 0.02° · k.
  constexpr double kCrossTermDeg = 0.05;
  for (const auto& h : enc.harmonics) {
    const auto& got = est->harmonics[static_cast<std::size_t>(h.order - 1)];
    EXPECT_NEAR(got.amplitude_deg(), h.amplitude_rad * kDegPerRad, kCrossTermDeg) << "k = " << h.order;
  }
  for (std::size_t k = 5; k < 8; ++k) EXPECT_LT(est->harmonics[k].amplitude_deg(), 0.01) << "k = " << k + 1;
  // Residual: 0.06° noise ⊕ 0.025° quantisation ⊕ the unmodelled ripple (0.25° rms)
  // ⊕ the part of the rate wander faster than the drift spline (≈ 0.3° rms here).
  EXPECT_GT(est->model_residual_rms_deg, 0.25);
  EXPECT_LT(est->model_residual_rms_deg, 0.6);
  EXPECT_LT(est->robust_sigma_deg, est->model_residual_rms_deg);
}

TEST(SeedEstimator, CompensatedAngleErrorWithinTheSeedsFigure) {
  const EncoderModel enc = misaligned_encoder();
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    RunSpec spec;
    spec.seed = seed;
    const SyntheticRun run = make_run(enc, spec);
    auto est = imucal::estimate_lut_seed(run.t_s, run.angle_deg);
    ASSERT_TRUE(est) << est.error().what();
    const double err = compensated_error_rms_deg(enc, est->lut, true);
    int kept = 0;
    for (const auto& r : est->revolutions) kept += r.kept;
    std::printf("seed %llu: seed-procedure compensated error %.4f deg rms, %d/%zu revolutions kept, %d rounds\n",
                static_cast<unsigned long long>(seed), err, kept, est->revolutions.size(), est->iterations);
    EXPECT_LE(err, kSeedBoundRmsDeg) << "seed " << seed;
    EXPECT_EQ(est->revolutions.size(), 9u);  // 60 s at 60 °/s from 37°: 9 complete revolutions
  }
}

TEST(Estimators, WrappedAndUnwrappedReadingsGiveTheSameTable) {
  const EncoderModel enc = misaligned_encoder();
  RunSpec spec;
  const SyntheticRun wrapped = make_run(enc, spec);
  spec.wrap = false;
  const SyntheticRun unwrapped = make_run(enc, spec);
  ASSERT_GT(unwrapped.angle_deg.back(), 3000.0);
  for (auto estimate : {&imucal::estimate_lut_fourier, &imucal::estimate_lut_seed}) {
    auto a = estimate(wrapped.t_s, wrapped.angle_deg, {}, nullptr);
    auto b = estimate(unwrapped.t_s, unwrapped.angle_deg, {}, nullptr);
    ASSERT_TRUE(a && b);
    for (int j = 0; j < 4096; j += 97)
      EXPECT_NEAR(a->lut.correction_counts()[static_cast<std::size_t>(j)], b->lut.correction_counts()[static_cast<std::size_t>(j)], 1e-6);
  }
}

TEST(Estimators, NegativeRateGivesTheSameAccuracy) {
  const EncoderModel enc = misaligned_encoder();
  RunSpec spec;
  spec.rate_deg_s = -60;
  const SyntheticRun run = make_run(enc, spec);
  auto fourier = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
  auto seed = imucal::estimate_lut_seed(run.t_s, run.angle_deg);
  ASSERT_TRUE(fourier) << fourier.error().what();
  ASSERT_TRUE(seed) << seed.error().what();
  EXPECT_LE(compensated_error_rms_deg(enc, fourier->lut, true), kAcceptanceRmsDeg);
  EXPECT_LE(compensated_error_rms_deg(enc, seed->lut, true), kSeedBoundRmsDeg);
}

// The compensated angle on an independent run (another seed) against its truth,
// sample by sample: what is left is the transition noise and quantisation.
TEST(FourierEstimator, TableFromOneRunCorrectsAnotherToTheNoiseFloor) {
  const EncoderModel enc = misaligned_encoder();
  auto est = imucal::estimate_lut_fourier(make_run(enc, {}).t_s, make_run(enc, {}).angle_deg);
  ASSERT_TRUE(est);
  RunSpec spec;
  spec.seed = 99;
  spec.rate_deg_s = 45;  // another rate: the table must not depend on it
  SyntheticRun other = make_run(enc, spec);
  std::vector<double> corrected = other.angle_deg;
  imucal::apply_lut_to_angles(corrected, est->lut);
  std::vector<double> err_raw, err_corr;
  for (std::size_t i = 0; i < corrected.size(); ++i) {
    err_raw.push_back(wrap180(other.angle_deg[i] - other.true_deg[i]));
    err_corr.push_back(wrap180(corrected[i] - other.true_deg[i]));
  }
  const double floor = std::hypot(0.06, kDegPerCount / std::sqrt(12.0));
  const double corr = rms_about_mean(err_corr);
  std::printf("per-sample error on an independent run: raw %.4f deg, corrected %.4f deg (noise floor %.4f)\n",
              rms_about_mean(err_raw), corr, floor);
  EXPECT_GT(rms_about_mean(err_raw), 1.0);
  EXPECT_LE(corr, std::hypot(floor, kAcceptanceRmsDeg));
}

// Identifiability limit: a speed ripple at exactly the rotation frequency is
// indistinguishable from harmonic 1 of the encoder error and ends up in the table.
TEST(FourierEstimator, RippleAtTheRotationFrequencyAliasesIntoHarmonicOne) {
  const EncoderModel enc = misaligned_encoder();
  RunSpec spec;
  spec.ripple_hz = spec.rate_deg_s / 360.0;
  spec.ripple_fraction = 0.02;  // angle amplitude 0.02·60/(2π/6) ≈ 1.15°
  const SyntheticRun run = make_run(enc, spec);
  auto est = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
  ASSERT_TRUE(est);
  const double err = compensated_error_rms_deg(enc, est->lut, false);
  EXPECT_GT(err, 0.3) << "the ripple should have been absorbed into the table";
}

// Without ripple or wander the Fourier table is exact up to the reading's own
// quantisation (0.0254° rms), while the seed's stays above it: resampling each
// revolution uniformly in time indexes its table by the true angle, not the reading,
// which costs ≈ e·de/dθ (≈ 0.02–0.03° rms for this 2° error).
TEST(Estimators, CleanRunShowsTheSeedsIndexingBias) {
  const EncoderModel enc = misaligned_encoder();
  RunSpec spec;
  spec.ripple_fraction = 0;
  spec.walk_rate_std_deg_s = 0;
  const SyntheticRun run = make_run(enc, spec);
  auto fourier = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
  auto seed = imucal::estimate_lut_seed(run.t_s, run.angle_deg);
  ASSERT_TRUE(fourier && seed);
  const double quantisation = kDegPerCount / std::sqrt(12.0);
  const double f = compensated_error_rms_deg(enc, fourier->lut, false);
  const double s = compensated_error_rms_deg(enc, seed->lut, false);
  std::printf("clean run: fourier %.4f deg, seed %.4f deg, quantisation floor %.4f deg\n", f, s, quantisation);
  EXPECT_LE(f, quantisation + 0.002);
  EXPECT_GE(std::sqrt(s * s - quantisation * quantisation), 0.015);
}

// A ripple between harmonics 1 and 2 (0.27 Hz, 0.53° of angle) leaks into them over
// a 60 s run; the Hann taper suppresses the leakage.
TEST(FourierEstimator, TaperSuppressesLeakageOfNearbyRipple) {
  const EncoderModel enc = misaligned_encoder();
  RunSpec spec;
  spec.ripple_hz = 0.27;
  spec.walk_rate_std_deg_s = 0;
  const SyntheticRun run = make_run(enc, spec);
  EncoderLutOptions plain;
  plain.leakage_taper = false;
  auto tapered = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
  auto untapered = imucal::estimate_lut_fourier(run.t_s, run.angle_deg, plain);
  auto seed = imucal::estimate_lut_seed(run.t_s, run.angle_deg);
  ASSERT_TRUE(tapered && untapered && seed);
  const double a = compensated_error_rms_deg(enc, tapered->lut, false);
  const double b = compensated_error_rms_deg(enc, untapered->lut, false);
  std::printf("ripple at 0.27 Hz: fourier with taper %.4f deg, without %.4f deg, seed %.4f deg\n", a, b,
              compensated_error_rms_deg(enc, seed->lut, false));
  EXPECT_LE(a, 0.03);
  EXPECT_LT(a, b);
}

TEST(SeedEstimator, DisturbedRevolutionIsDroppedByTheMatchRule) {
  const EncoderModel enc = misaligned_encoder();
  SyntheticRun run = make_run(enc, {});
  // A 4° bump, Gaussian over ≈ 1 s, in the middle of revolution 4 (e.g. a cable snag).
  for (std::size_t i = 0; i < run.t_s.size(); ++i)
    run.angle_deg[i] += 4.0 * std::exp(-0.5 * std::pow((run.t_s[i] - 32.0) / 0.5, 2));
  auto est = imucal::estimate_lut_seed(run.t_s, run.angle_deg);
  ASSERT_TRUE(est) << est.error().what();
  int dropped = 0;
  for (const auto& r : est->revolutions) {
    if (r.kept) {
      EXPECT_GE(r.match_percent, 80.0) << "revolution " << r.index;
      EXPECT_EQ(r.dropped_in_iteration, 0);
    } else {
      ++dropped;
      EXPECT_GE(r.dropped_in_iteration, 1);
      EXPECT_LE(r.start_s, 32.0);
      EXPECT_GE(r.start_s + r.duration_s, 32.0);
    }
  }
  EXPECT_EQ(dropped, 1);
  EXPECT_GE(est->iterations, 2);
  EXPECT_LE(compensated_error_rms_deg(enc, est->lut, true), kSeedBoundRmsDeg);
}

TEST(Estimators, RefuseRunsThatCannotDefineATable) {
  const EncoderModel enc = misaligned_encoder();
  RunSpec spec;
  spec.duration_s = 15;  // 2.5 revolutions at 60 °/s
  const SyntheticRun short_run = make_run(enc, spec);
  for (auto estimate : {&imucal::estimate_lut_fourier, &imucal::estimate_lut_seed}) {
    auto r = estimate(short_run.t_s, short_run.angle_deg, {}, nullptr);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, imucal::Errc::invalid_data);
    EXPECT_NE(r.error().message.find("revolutions"), std::string::npos) << r.error().message;
  }

  SyntheticRun varying = make_run(enc, {});
  for (std::size_t i = 0; i < varying.t_s.size(); ++i) varying.t_s[i] *= 1.0 + varying.t_s[i] / 60.0;
  auto r = imucal::estimate_lut_fourier(varying.t_s, varying.angle_deg);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("rate is not constant"), std::string::npos) << r.error().message;

  SyntheticRun gap = make_run(enc, {});
  for (std::size_t i = 5000; i < gap.t_s.size(); ++i) gap.t_s[i] += 4.0;  // 240° unseen
  r = imucal::estimate_lut_fourier(gap.t_s, gap.angle_deg);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("gap"), std::string::npos) << r.error().message;

  SyntheticRun backwards = make_run(enc, {});
  std::swap(backwards.t_s[10], backwards.t_s[11]);
  r = imucal::estimate_lut_seed(backwards.t_s, backwards.angle_deg);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("not strictly increasing at sample 11"), std::string::npos) << r.error().message;

  spec = {};
  spec.rate_deg_s = 3000;  // 30 samples per revolution
  const SyntheticRun fast = make_run(enc, spec);
  r = imucal::estimate_lut_fourier(fast.t_s, fast.angle_deg);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("samples per revolution"), std::string::npos) << r.error().message;
}

TEST(Estimators, NaNRowsAreSkipped) {
  const EncoderModel enc = misaligned_encoder();
  SyntheticRun run = make_run(enc, {});
  for (std::size_t i = 100; i < run.angle_deg.size(); i += 211) run.angle_deg[i] = std::numeric_limits<double>::quiet_NaN();
  auto est = imucal::estimate_lut_fourier(run.t_s, run.angle_deg);
  ASSERT_TRUE(est) << est.error().what();
  EXPECT_LE(compensated_error_rms_deg(enc, est->lut, true), kAcceptanceRmsDeg);
}

TEST(Estimators, ContractViolationsThrow) {
  const std::vector<double> t(100, 0.0), a(99, 0.0);
  EXPECT_THROW((void)imucal::estimate_lut_fourier(t, a), std::invalid_argument);
  EncoderLutOptions o;
  o.harmonics = 0;
  EXPECT_NE(o.validate().find("harmonics"), std::string::npos);
  const std::vector<double> b(100, 0.0);
  EXPECT_THROW((void)imucal::estimate_lut_seed(t, b, o), std::invalid_argument);
  o = {};
  o.drift_knot_spacing_rev = 0.5;
  EXPECT_FALSE(o.validate().empty());
  EXPECT_TRUE(EncoderLutOptions{}.validate().empty());
}

TEST(EncoderLutSummary, PrintsRawSeedAndFourierSideBySide) {
  const EncoderModel enc = misaligned_encoder();
  const SyntheticRun run = make_run(enc, {});
  std::vector<imucal::EncoderLutEstimate> est;
  est.push_back(*imucal::estimate_lut_seed(run.t_s, run.angle_deg));
  est.push_back(*imucal::estimate_lut_fourier(run.t_s, run.angle_deg));
  auto s = imucal::summarize_encoder_luts(run.t_s, run.angle_deg, est);
  ASSERT_TRUE(s) << s.error().what();
  ASSERT_EQ(s->columns.size(), 3u);
  EXPECT_EQ(s->columns[0].label, "raw");
  EXPECT_EQ(s->columns[1].label, "seed");
  EXPECT_EQ(s->columns[2].label, "fourier");
  EXPECT_NEAR(s->mean_rate_deg_s, 60.0, 0.05);
  EXPECT_NEAR(s->revolutions, 10.0, 0.01);
  // Raw: the 1.06° rms periodic error is all there.
  EXPECT_NEAR(s->columns[0].periodic_rms_deg, 1.06, 0.05);
  EXPECT_LT(s->columns[2].periodic_rms_deg, 0.02);
  EXPECT_LT(s->columns[1].periodic_rms_deg, 0.1);
  EXPECT_LT(s->columns[2].residual_rms_deg, s->columns[0].residual_rms_deg / 3);
  EXPECT_EQ(s->columns[1].revolutions_total, 9);
  const std::string brief = s->brief();
  EXPECT_NE(brief.find("raw"), std::string::npos);
  EXPECT_NE(brief.find("fourier"), std::string::npos);
  EXPECT_NE(brief.find("periodic rms [deg]"), std::string::npos);
  const std::string full = s->full();
  EXPECT_NE(full.find("seed revolutions"), std::string::npos);
  EXPECT_NE(full.find("fourier fit"), std::string::npos);
  std::printf("%s", full.c_str());

  const std::string stats = imucal::format_revolution_stats_csv(s->revolutions_seed);
  EXPECT_EQ(stats.rfind("index,start_s,duration_s,kept,dropped_in_iteration,match_percent,rms_deg\n", 0), 0u);
  EXPECT_EQ(std::count(stats.begin(), stats.end(), '\n'), 10);

  auto eval = imucal::evaluate_lut(run.t_s, run.angle_deg, &est[1].lut, "fourier.csv");
  ASSERT_TRUE(eval);
  EXPECT_NEAR(eval->periodic_rms_deg, s->columns[2].periodic_rms_deg, 1e-12);
}

TEST(EstimatorNames, RoundTrip) {
  for (auto e : {imucal::LutEstimator::seed, imucal::LutEstimator::fourier})
    EXPECT_EQ(imucal::parse_lut_estimator(imucal::to_string(e)), e);
  EXPECT_FALSE(imucal::parse_lut_estimator("both"));
}

}  // namespace
