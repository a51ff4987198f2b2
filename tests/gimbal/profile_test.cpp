#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <gimbal/profile.hpp>

namespace gimbal {
namespace {

constexpr double kEps = 1e-12;

imucal::Error parse_error(std::string_view text) {
  auto r = parse_profile(text, "p.txt");
  EXPECT_FALSE(r.has_value()) << "parsed a bad file:\n" << text;
  if (r) return {};
  EXPECT_EQ(r.error().code, imucal::Errc::parse_error);
  EXPECT_EQ(r.error().file, "p.txt");
  return r.error();
}

void expect_error(std::string_view text, std::size_t line, std::string_view fragment) {
  const auto e = parse_error(text);
  EXPECT_EQ(e.line, line) << e.what();
  EXPECT_NE(e.message.find(fragment), std::string::npos) << "message: " << e.message << "\nwanted: " << fragment;
}

TEST(ProfileParser, ReadsTheSpecPeriodicExample) {
  const auto p = parse_profile(
      "PERIODIC\n# index  x_mode  x_value  y_mode  y_value  time_s\n"
      "1        rate    80       rate    100      60\n2        angle   0        angle   0        5\n"
      "3        none    -        none    -        2\n",
      "p.txt");
  ASSERT_TRUE(p) << p.error().what();
  EXPECT_EQ(p->kind, ProfileKind::periodic);
  ASSERT_EQ(p->rows.size(), 3u);
  EXPECT_EQ(p->rows[0].command.x.mode, ControlMode::rate);
  EXPECT_NEAR(p->rows[0].command.x.value, 80 * kDegToRad, kEps);
  EXPECT_NEAR(p->rows[0].command.y.value, 100 * kDegToRad, kEps);
  EXPECT_EQ(p->rows[0].line, 3u);
  EXPECT_EQ(p->rows[1].command.y.mode, ControlMode::angle);
  EXPECT_EQ(p->rows[2].command.x.mode, ControlMode::none);
  EXPECT_DOUBLE_EQ(p->duration_s(), 67.0);
  EXPECT_EQ(p->repeat, 1);
}

TEST(ProfileParser, ReadsRepeatTabsCommentsAndCrlf) {
  const auto p = parse_profile("# lead comment\r\n\r\nPERIODIC  # the ID\r\nrepeat 3\r\n1\trate\t-80\tnone\t-\t1.5\r\n", "p");
  ASSERT_TRUE(p) << p.error().what();
  EXPECT_EQ(p->repeat, 3);
  EXPECT_NEAR(p->rows[0].command.x.value, -80 * kDegToRad, kEps);
  EXPECT_DOUBLE_EQ(p->duration_s(), 4.5);
}

TEST(ProfileParser, ReadsSequentialFilesWithRate) {
  const auto a = parse_profile("SEQ_ANGLE\nrate_hz 100\n1 0.0 0.0\n2 0.1 -0.2\n", "a");
  ASSERT_TRUE(a) << a.error().what();
  EXPECT_EQ(a->kind, ProfileKind::seq_angle);
  EXPECT_DOUBLE_EQ(a->rate_hz, 100.0);
  ASSERT_EQ(a->samples.size(), 2u);
  EXPECT_NEAR(a->samples[1][1], -0.2 * kDegToRad, kEps);
  EXPECT_EQ(a->sample_lines[1], 4u);
  EXPECT_DOUBLE_EQ(a->duration_s(), 0.02);
  const auto r = parse_profile("SEQ_RATE\n1 10 20\n", "r");
  ASSERT_TRUE(r);
  EXPECT_DOUBLE_EQ(r->rate_hz, 250.0);
  EXPECT_NEAR(r->samples[0][0], 10 * kDegToRad, kEps);
}

TEST(ProfileParser, RefusesWrongKind) {
  expect_error("# c\nSEQ_ANGEL\n1 0 0\n", 2, "wrong kind of file");
  expect_error("1 rate 80 rate 100 60\n", 1, "wrong kind of file");
  expect_error("PERIODIC extra\n", 1, "the ID line holds only the ID");
}

TEST(ProfileParser, SkipsAByteOrderMark) {
  const auto p = parse_profile("\xEF\xBB\xBFPERIODIC\n1 rate 80 rate 100 60\n", "bom.txt");
  ASSERT_TRUE(p) << p.error().what();
  EXPECT_EQ(p->kind, ProfileKind::periodic);
  EXPECT_DOUBLE_EQ(p->duration_s(), 60.0);
}

TEST(ProfileParser, NamesInvisibleCharactersInMessages) {
  // A BOM in the middle of a file (two files pasted together) and a no-break space
  // typed instead of a space: the message says what is there.
  expect_error("# c\n\xEF\xBB\xBFPERIODIC\n1 rate 80 rate 100 60\n", 2, "got \"<U+FEFF>PERIODIC\"");
  expect_error("PERIODIC\n1 rate 80\xC2\xA0rate 100 60\n", 2, "<U+00A0>");
  expect_error("PERIODIC\n1 rate 8\x01 rate 100 60\n", 2, "got \"8<U+0001>\"");
}

TEST(ProfileParser, RefusesEmptyFilesAndFilesWithoutRows) {
  expect_error("# only a comment\n\n", 0, "empty file");
  expect_error("PERIODIC\nrepeat 2\n# nothing\n", 1, "no data rows");
}

TEST(ProfileParser, RefusesBadSettings) {
  expect_error("SEQ_RATE\nrepeat 2\n1 0 0\n", 2, "repeat is only for PERIODIC");
  expect_error("PERIODIC\nrate_hz 100\n", 2, "rate_hz is only for SEQ_ANGLE and SEQ_RATE");
  expect_error("PERIODIC\nrepeat 0\n1 none - none - 1\n", 2, "repeat: expected an integer from 1");
  expect_error("PERIODIC\nrepeat 2.5\n1 none - none - 1\n", 2, "repeat: expected an integer");
  expect_error("PERIODIC\nrepeat 2\nrepeat 3\n", 3, "a second repeat line");
  expect_error("PERIODIC\nrepeat\n", 2, "repeat takes one value");
  expect_error("PERIODIC\n1 none - none - 1\nrepeat 2\n", 3, "must come right after the ID");
  expect_error("SEQ_ANGLE\nrate_hz 500\n1 0 0\n", 2, "rate_hz: expected a number in (0, 250]");
  expect_error("SEQ_ANGLE\nrate_hz -1\n1 0 0\n", 2, "rate_hz: expected a number");
  expect_error("SEQ_ANGLE\nrate_hz nan\n1 0 0\n", 2, "rate_hz: expected a number");
}

TEST(ProfileParser, RefusesBadRows) {
  expect_error("PERIODIC\n1 rate 80 rate 100\n", 2, "expected 6 fields (index x_mode x_value y_mode y_value time_s), got 5");
  expect_error("SEQ_ANGLE\n1 0\n", 2, "expected 3 fields (index x_angle_deg y_angle_deg), got 2");
  expect_error("SEQ_RATE\n1 0 0 0\n", 2, "expected 3 fields (index x_rate_dps y_rate_dps), got 4");
  expect_error("PERIODIC\none rate 80 rate 100 60\n", 2, "index: expected an integer, got \"one\"");
  expect_error("PERIODIC\n0 rate 80 rate 100 60\n", 2, "index: expected 1 (indices start at 1 and increase by 1), got 0");
  expect_error("PERIODIC\n1 rate 80 rate 100 60\n3 rate 80 rate 100 60\n", 3, "index: expected 2");
  expect_error("SEQ_RATE\n1 0 0\n1 0 0\n", 3, "index: expected 2");
  expect_error("PERIODIC\n1 pwm 80 rate 100 60\n", 2, "x_mode: expected rate, angle or none, got \"pwm\"");
  expect_error("PERIODIC\n1 rate 80 Rate 100 60\n", 2, "y_mode: expected rate, angle or none");
  expect_error("PERIODIC\n1 rate abc rate 100 60\n", 2, "x_value: expected a number, got \"abc\"");
  expect_error("PERIODIC\n1 rate 80 rate inf 60\n", 2, "y_value: must be finite, got inf");
  expect_error("PERIODIC\n1 rate nan rate 1 60\n", 2, "x_value: must be finite");
  expect_error("PERIODIC\n1 rate - rate 100 60\n", 2, "x_value: \"-\" is only allowed with mode none");
  expect_error("PERIODIC\n1 none 5 rate 100 60\n", 2, "x_value: mode none takes \"-\", got \"5\"");
  expect_error("PERIODIC\n1 rate 80 rate 100 0\n", 2, "time_s: must be finite and > 0, got 0");
  expect_error("PERIODIC\n1 rate 80 rate 100 -1\n", 2, "time_s: must be finite and > 0");
  expect_error("PERIODIC\n1 rate 80 rate 100 x\n", 2, "time_s: expected a number, got \"x\"");
  expect_error("SEQ_ANGLE\n1 a 0\n", 2, "x_angle_deg: expected a number");
  expect_error("SEQ_RATE\n1 0 1e999\n", 2, "y_rate_dps: expected a number");
  expect_error("SEQ_RATE\n1 0 -inf\n", 2, "y_rate_dps: must be finite");
}

TEST(ProfileParser, EnforcesRateLimits) {
  expect_error("PERIODIC\n1 rate 361 rate 100 60\n", 2, "x_value: rate 361 deg/s exceeds the limit of 360 deg/s");
  expect_error("SEQ_RATE\n1 0 -400\n", 2, "y_rate_dps: rate -400 deg/s exceeds the limit of 360 deg/s");
  EXPECT_TRUE(parse_profile("PERIODIC\n1 rate 360 rate -360 1\n", "p"));
  // The slip rings (100 rpm = 600 deg/s) bind when the configured limit is higher.
  ProfileParseOptions o;
  o.limits.max_rate_rad_s = 1000 * kDegToRad;
  EXPECT_TRUE(parse_profile("PERIODIC\n1 rate 600 none - 1\n", "p", o));
  const auto e = parse_profile("PERIODIC\n1 rate 601 none - 1\n", "p", o);
  ASSERT_FALSE(e);
  EXPECT_NE(e.error().message.find("limit of 600 deg/s"), std::string::npos) << e.error().message;
}

TEST(ProfileParser, EnforcesTheRateImpliedBySequentialAngles) {
  // 1.44 deg per tick at 250 Hz = 360 deg/s: allowed; 2 deg per tick = 500 deg/s: not.
  EXPECT_TRUE(parse_profile("SEQ_ANGLE\n1 0 0\n2 1.44 0\n", "a"));
  expect_error("SEQ_ANGLE\n1 0 0\n2 0 1\n3 0 3\n", 4, "y_angle_deg: the step from the previous row means 500 deg/s");
  // The step is taken the shortest way round: 359 → 0 is 1 degree.
  EXPECT_TRUE(parse_profile("SEQ_ANGLE\n1 359 0\n2 0 0\n", "a"));
}

TEST(ProfileParser, EnforcesAngleLimitsWhenConfigured) {
  ProfileParseOptions o;
  o.limits.max_abs_angle_rad = 90 * kDegToRad;
  const auto e = parse_profile("PERIODIC\n1 angle 91 none - 1\n", "p", o);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().line, 2u);
  EXPECT_NE(e.error().message.find("x_value: angle 91 deg exceeds the limit of 90 deg"), std::string::npos);
}

TEST(ProfileParser, RejectsInvalidOptions) {
  ProfileParseOptions o;
  o.limits.max_rate_rad_s = -1;
  EXPECT_THROW((void)parse_profile("PERIODIC\n", "p", o), std::invalid_argument);
}

TEST(ProfileParser, ReadProfileNamesMissingFile) {
  const auto r = read_profile("/nonexistent/dir/p.txt");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, imucal::Errc::io_error);
  EXPECT_EQ(r.error().file, "/nonexistent/dir/p.txt");
}

TEST(ProfileParser, SurvivesArbitraryBytes) {
  std::string s = "PERIODIC\n";
  for (int i = 0; i < 256; ++i) s += static_cast<char>(i);
  EXPECT_FALSE(parse_profile(s, "junk"));
  EXPECT_FALSE(parse_profile(std::string_view("\0\0\n", 3), "junk"));
}

TEST(Trajectory, PeriodicRowsLastTheirTicksAndRepeat) {
  auto p = parse_profile("PERIODIC\nrepeat 2\n1 rate 10 none - 0.1\n2 angle 5 angle -5 0.02\n", "p");
  ASSERT_TRUE(p);
  const Trajectory tr(*p);
  EXPECT_EQ(tr.total_ticks(), 2 * (25 + 5));
  EXPECT_DOUBLE_EQ(tr.duration_s(), 0.24);
  const auto s0 = tr.at(0), s24 = tr.at(24), s25 = tr.at(25), s30 = tr.at(30), s59 = tr.at(59);
  ASSERT_TRUE(s0 && s24 && s25 && s30 && s59);
  EXPECT_EQ(s0->row, 1u);
  EXPECT_EQ(s0->line, 3u);
  EXPECT_NEAR(s0->command.x.value, 10 * kDegToRad, kEps);
  EXPECT_EQ(s24->row, 1u);
  EXPECT_EQ(s25->row, 2u);
  EXPECT_EQ(s25->command.y, ServoCommand::angle(-5 * kDegToRad));
  EXPECT_EQ(s30->row, 1u);
  EXPECT_EQ(s30->pass, 2);
  EXPECT_EQ(s59->row, 2u);
  EXPECT_FALSE(tr.at(60));
  EXPECT_FALSE(tr.at(-1));
}

TEST(Trajectory, SequentialRowsAreHeldNotInterpolated) {
  auto p = parse_profile("SEQ_ANGLE\nrate_hz 100\n1 0 0\n2 1 0\n3 2 0\n", "a");
  ASSERT_TRUE(p);
  const Trajectory tr(*p);
  // 3 rows at 100 Hz = 30 ms = 7.5 ticks → 8 ticks; rows change at ticks 0, 2.5, 5.
  EXPECT_EQ(tr.total_ticks(), 8);
  const double want[] = {0, 0, 0, 1, 1, 2, 2, 2};
  for (int k = 0; k < 8; ++k) {
    const auto s = tr.at(k);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->command.x.mode, ControlMode::angle);
    EXPECT_NEAR(s->command.x.value, want[k] * kDegToRad, kEps) << "tick " << k;
  }
  auto r = parse_profile("SEQ_RATE\n1 5 6\n2 7 8\n", "r");
  ASSERT_TRUE(r);
  const Trajectory tr250(*r);
  EXPECT_EQ(tr250.total_ticks(), 2);
  EXPECT_EQ(tr250.at(1)->command.y, ServoCommand::rate(8 * kDegToRad));
  EXPECT_EQ(tr250.at(1)->line, 3u);
}

TEST(Chirp, FirstPeriodIsTwoSecondsLongerAndPeriodsShrinkLinearly) {
  ChirpOptions o;
  o.drive_x = false;
  o.drive_y = true;
  o.mode = ControlMode::angle;
  o.min_value = 350 * kDegToRad / 10;  // the seed's 350…450 in tenths
  o.max_value = 450 * kDegToRad / 10;
  o.period_start_s = 1.0;
  o.period_end_s = 0.1;
  o.duration_s = 10.0;
  o.repeats = 3;
  const Profile p = make_chirp(o);
  ASSERT_GE(p.rows.size(), 4u);
  EXPECT_EQ(p.repeat, 3);
  EXPECT_NEAR(p.rows[0].duration_s, 0.5 + kChirpSettleExtraS, 1e-12);
  EXPECT_NEAR(p.rows[1].duration_s, 0.5, 1e-12);
  EXPECT_EQ(p.rows[0].command.y, ServoCommand::angle(o.min_value));
  EXPECT_EQ(p.rows[1].command.y, ServoCommand::angle(o.max_value));
  EXPECT_EQ(p.rows[0].command.x.mode, ControlMode::none);
  // The second period starts at t = 1 s: 1 − 0.9·(1/10) = 0.91 s.
  EXPECT_NEAR(p.rows[2].duration_s, 0.455, 1e-12);
  // Each pass is the wave plus the settling time; halves never grow.
  EXPECT_NEAR(p.duration_s(), 3 * (10.0 + kChirpSettleExtraS), 1e-9);
  for (std::size_t i = 3; i < p.rows.size(); ++i) EXPECT_LE(p.rows[i].duration_s, p.rows[i - 2].duration_s + 1e-12);
  EXPECT_NEAR(p.rows.back().duration_s, 0.05, 0.03);
}

TEST(Chirp, RefusesBadOptions) {
  ChirpOptions o;
  o.min_value = 1;
  o.max_value = 0;
  EXPECT_TRUE(o.validate());
  EXPECT_THROW(make_chirp(o), std::invalid_argument);
  o.max_value = 2;
  EXPECT_FALSE(o.validate());
  o.mode = ControlMode::rate;
  o.max_value = 400 * kDegToRad;
  EXPECT_NE(o.validate().value_or("").find("exceeds the limit"), std::string::npos);
}

}  // namespace
}  // namespace gimbal
