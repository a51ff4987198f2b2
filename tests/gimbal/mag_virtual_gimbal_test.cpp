// Issue "magnetometer calibration", acceptance on the virtual gimbal: a run recorded
// in-process (VirtualGimbal → telemetry frames → TelemetryAssembler → Recorder → CSV)
// is fitted by fit_calibration(), which calibrates gyros, accelerometers and the
// magnetometer in one go; hard/soft iron and alignment are checked against
// VirtualGimbal::truth() and the heading on a held-out recording of static poses.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <span>
#include <vector>

#include <gimbal/clock.hpp>
#include <gimbal/frame_codec.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/recorder.hpp>
#include <gimbal/telemetry.hpp>
#include <gimbal/virtual_gimbal.hpp>
#include <imucal/fit.hpp>
#include <imucal/kinematics.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/rotation.hpp>
#include <imucal/run_log.hpp>
#include <imucal/sensor_model.hpp>

namespace {

using namespace gimbal;
constexpr double kRadToDeg = imucal::kRadToDeg;

constexpr std::int64_t kMs = 1'000'000;

struct Step {
  double duration_s;
  ServoReference x, y;
};
ServoReference rate(double deg_s) { return {ControlMode::rate, static_cast<std::int32_t>(std::lround(deg_s * 1000))}; }
ServoReference angle(double deg) {
  double d = std::fmod(deg, 360.0);
  if (d < 0) d += 360.0;
  return {ControlMode::angle, static_cast<std::int32_t>(std::lround(d * 1000))};
}

// Drives the gimbal through `steps` in lockstep on one thread (fake clock) and
// records what a host would: the log as gimbal-ctl writes it.
class Bench {
 public:
  explicit Bench(VirtualGimbalOptions o) {
    o.clock = &clock_;
    o.reference_timeout_ms = 0;  // one Reference per step of seconds: no watchdog here
    MemoryPipeOptions p;
    p.clock = &clock_;
    pipe_ = make_memory_pipe(p);
    gimbal_ = std::make_unique<VirtualGimbal>(std::move(o));
  }
  imucal::RunLog record(const std::vector<Step>& steps, const std::filesystem::path& csv) {
    RecorderOptions ro;
    ro.csv_path = csv;
    ro.overwrite = true;  // a scratch file a crashed earlier run may have left
    ro.created = "2024-01-01T00:00:00Z";
    auto rec = Recorder::open(ro);
    EXPECT_TRUE(rec) << rec.error().what();
    TelemetryAssembler assembler;
    std::vector<TelemetrySample> samples;
    for (const auto& s : steps) {
      FrameBuffer b;
      const std::size_t n = encoder_.encode(Reference{1, s.x, s.y}, b);
      EXPECT_TRUE(pipe_.host->write(std::span<const std::uint8_t>(b.data(), n), clock_.now_ns()));
      // Serve in 40 ms slices so the host reads as a real one would.
      for (std::int64_t left = std::llround(s.duration_s * 1e3); left > 0; left -= 40) {
        EXPECT_TRUE(gimbal_->serve_for(*pipe_.device, std::min<std::int64_t>(left, 40) * kMs));
        drain(assembler);
        assembler.take(samples);
        if (!samples.empty()) {
          EXPECT_TRUE((*rec)->add(samples));
          samples.clear();
        }
      }
    }
    assembler.finish();
    assembler.take(samples);
    EXPECT_TRUE((*rec)->add(samples));
    EXPECT_TRUE((*rec)->close());
    auto log = imucal::read_run_log(csv);
    EXPECT_TRUE(log) << log.error().what();
    return std::move(*log);
  }
  imucal::Calibration truth() const { return gimbal_->truth(); }

 private:
  void drain(TelemetryAssembler& a) {
    std::array<std::uint8_t, 4096> buf{};
    for (;;) {
      auto r = pipe_.host->read(buf, clock_.now_ns());
      if (!r || *r == 0) break;
      decoder_.feed(std::span<const std::uint8_t>(buf.data(), *r), [&](const FrameView& f) {
        auto m = decode_message(f);
        if (!m) return;
        if (const auto* s = std::get_if<ServoTelemetry>(&*m)) a.feed(*s);
        if (const auto* i = std::get_if<ImuData>(&*m)) a.feed(*i);
      });
    }
  }
  FakeClock clock_;
  MemoryPipe pipe_;
  std::unique_ptr<VirtualGimbal> gimbal_;
  FrameEncoder encoder_;
  FrameDecoder decoder_;
};

// Both axes turn, reverse and change level (the multi-rate idea, 36 s).
std::vector<Step> calibration_steps() {
  std::vector<Step> s;
  s.push_back({1.0, angle(0), angle(0)});
  const double rates[][2] = {{100, 80}, {-60, 120}, {140, -40}, {-120, -90}, {60, 140}, {-100, 60}};
  for (int rep = 0; rep < 2; ++rep)
    for (const auto& r : rates) s.push_back({3.0, rate(r[0]), rate(r[1])});
  return s;
}

// Held out: 16 static poses, 2.5 s each (the first second is settling).
std::vector<Step> pose_steps() {
  std::vector<Step> s;
  for (int i = 0; i < 16; ++i) s.push_back({2.5, angle(i * 67.5 + 10), angle(i * 112.5 - 30)});
  return s;
}

// Rotation taking the base's up vector (kinematics.hpp) to +z: levels W.
Eigen::Matrix3d levelling(const Eigen::Vector2d& tilt) {
  const Eigen::Vector3d up = imucal::up_base<double>(tilt);
  return Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

double heading_deg(const Eigen::Vector3d& v_level) { return std::atan2(v_level.y(), v_level.x()) * kRadToDeg; }

}  // namespace

TEST(MagnetometerOnVirtualGimbal, RecoversIronAndAlignmentAndHoldsHeadingOnAHeldOutRun) {
  VirtualGimbalOptions o = VirtualGimbalOptions::defaults(4);
  o.base_tilt_rad = Eigen::Vector2d(4e-3, -6e-3);
  o.field_base_uT = Eigen::Vector3d(19.5, 1.8, -44.6);
  Bench bench(o);
  const auto dir = std::filesystem::temp_directory_path() / ("imucal-mag-vg-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  std::filesystem::create_directories(dir);
  const imucal::RunLog run = bench.record(calibration_steps(), dir / "fit.csv");
  const imucal::RunLog held = bench.record(pose_steps(), dir / "poses.csv");
  const imucal::Calibration truth = bench.truth();
  std::filesystem::remove_all(dir);

  imucal::FitOptions fo;
  fo.field_uT = o.field_base_uT.norm();
  fo.trim_start_s = 1.0;
  const auto fit = imucal::fit_calibration(run, fo);
  ASSERT_TRUE(fit) << fit.error().what();
  ASSERT_TRUE(fit->summary.usable()) << fit->summary.message;
  ASSERT_TRUE(fit->calibration.sensors.contains("comp")) << fit->summary.full();
  ASSERT_TRUE(fit->calibration.sensors.contains("gyr1"));  // one JSON: all sensors
  ASSERT_TRUE(fit->summary.magnetometer);
  const imucal::SensorCalibration& comp = fit->calibration.sensors.at("comp");
  const imucal::SensorCalibration& comp_true = truth.sensors.at("comp");
  EXPECT_EQ(comp.unit, "uT");

  const imucal::AffineError err = imucal::compare(comp.map, comp_true.map);
  const double hard_iron_uT = (comp.map.b - comp_true.map.b).norm();
  const Eigen::Vector3d field_err = fit->summary.magnetometer->field_base - o.field_base_uT;

  // Held-out heading: each pose's mean calibrated field re-expressed in W with the
  // encoder angles, levelled with the known tilt, against the true field levelled alike.
  const Eigen::Matrix3d level = levelling(o.base_tilt_rad);
  const double true_heading = heading_deg(level * o.field_base_uT);
  const auto& t = held.at("t");
  const auto& ax = held.at("x_angle_meas");
  const auto& ay = held.at("y_angle_meas");
  const auto& mx = held.at("comp_x");
  const auto& my = held.at("comp_y");
  const auto& mz = held.at("comp_z");
  std::vector<double> pose_err;
  double sample_ss = 0;
  std::size_t samples = 0;
  for (int pose = 0; pose < 16; ++pose) {
    const double from = pose * 2.5 + 1.0, to = (pose + 1) * 2.5 - 0.05;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (std::size_t i = 0; i < held.rows(); ++i) {
      if (t[i] < from || t[i] > to) continue;
      const Eigen::Vector3d raw(mx[i], my[i], mz[i]);
      const Eigen::Vector3d x = comp.map.M * raw + comp.map.b;
      const Eigen::Matrix3d C = imucal::C_inner_base(ax[i] * imucal::kDegToRad, ay[i] * imucal::kDegToRad);
      const Eigen::Vector3d w = C.transpose() * x;
      sum += w;
      ++n;
      const double e = std::remainder(heading_deg(level * w) - true_heading, 360.0);
      sample_ss += e * e;
      ++samples;
    }
    ASSERT_GT(n, 200);
    pose_err.push_back(std::remainder(heading_deg(level * (sum / n)) - true_heading, 360.0));
  }
  double ss = 0;
  for (double e : pose_err) ss += e * e;
  const double pose_rms = std::sqrt(ss / static_cast<double>(pose_err.size()));
  const double sample_rms = std::sqrt(sample_ss / static_cast<double>(samples));

  std::cout << "comp vs truth: scale " << err.max_scale_ppm() << " ppm, misalignment " << err.max_misalign_rad() * 1e3
            << " mrad, hard iron " << hard_iron_uT << " uT, field " << field_err.norm() << " uT; held-out heading "
            << pose_rms << " deg rms over 16 poses (" << sample_rms << " deg rms per sample)\n";
  // Limits: the manual check of the previous session (447 ppm, 1.24 mrad) with margin;
  // the gimbal's 0.15° (2.6 mrad) encoder error is left in the angles, and the
  // magnetometer's σ is 0.2 µT on a ≈ 20 µT horizontal field.
  EXPECT_LT(err.max_scale_ppm(), 1000.0);
  EXPECT_LT(err.max_misalign_rad(), 1.5e-3);
  EXPECT_LT(hard_iron_uT, 0.1);
  EXPECT_LT(field_err.norm(), 0.2);
  EXPECT_LE(pose_rms, 0.5);  // acceptance
}
