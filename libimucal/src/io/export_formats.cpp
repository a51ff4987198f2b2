// Exports to Kalibr, OpenVINS, PX4, ArduPilot and CSV (docs/exports.md has the equations).

#include <imucal/export_formats.hpp>

#include <fmt/format.h>

#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <imucal/sensor_terms.hpp>
#include <nlohmann/json.hpp>
#include <numbers>
#include <stdexcept>
#include <tuple>

#include "number_text.hpp"

namespace imucal {

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kGauss_uT = 100.0;       // 1 G = 100 µT (PX4 magnetometer unit)
constexpr double kMilliGauss_uT = 0.1;    // 1 mG = 0.1 µT (ArduPilot compass unit)

std::string num(double v) {
  std::string s;
  if (!detail::append_number(s, v, "nan")) s = v > 0 ? "inf" : "-inf";
  return s;
}

// YAML readers (OpenCV's FileStorage for OpenVINS) type "1" as an integer; keep reals real.
std::string real(double v) {
  std::string s = num(v == 0 ? 0.0 : v);  // no "-0.0" in the triangular zeros
  if (s.find_first_of(".eni") == std::string::npos) s += ".0";
  return s;
}

std::string row3(const Eigen::Matrix3d& m, int r) {
  return fmt::format("[{}, {}, {}]", real(m(r, 0)), real(m(r, 1)), real(m(r, 2)));
}

std::string yaml_matrix(std::string_view key, const Eigen::Matrix3d& m, std::string_view indent) {
  std::string s = fmt::format("{}{}:\n", indent, key);
  for (int r = 0; r < 3; ++r) s += fmt::format("{}  - {}\n", indent, row3(m, r));
  return s;
}

// atan2 of sin and cos: acos of the trace alone has a floor of ≈ 1e-6 deg (√ε), which
// named a "mounting rotation 0.000 deg" for a symmetric (rotation-free) matrix.
double rotation_angle_deg(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * v.norm(), 0.5 * (R.trace() - 1.0)) / kDegToRad;
}

std::string vec_text(const Eigen::Vector3d& v, double factor, int digits) {
  return fmt::format("[{:.{}f}, {:.{}f}, {:.{}f}]", v.x() * factor, digits, v.y() * factor, digits,
                     v.z() * factor, digits);
}

// Selected sensor of a kind: the requested one, else the first preferred name present, else
// the first sensor of that kind.
Result<std::string> pick(const Calibration& c, SensorKind kind, const std::string& wanted,
                         std::initializer_list<std::string_view> preferred, bool required) {
  if (!wanted.empty()) {
    const auto it = c.sensors.find(wanted);
    if (it == c.sensors.end()) return fail(Errc::invalid_data, fmt::format("the calibration has no sensor '{}'", wanted));
    if (it->second.kind != kind)
      return fail(Errc::invalid_data, fmt::format("'{}' is not a {}", wanted, to_string(kind)));
    return wanted;
  }
  for (auto p : preferred)
    if (auto it = c.sensors.find(std::string(p)); it != c.sensors.end() && it->second.kind == kind) return it->first;
  for (const auto& [name, s] : c.sensors)
    if (s.kind == kind) return name;
  if (required) return fail(Errc::invalid_data, fmt::format("the calibration has no {}", to_string(kind)));
  return std::string();
}

Result<double> input_scale(const ExportOptions& o, const std::string& sensor) {
  if (auto it = o.input_scale.find(sensor); it != o.input_scale.end()) return it->second;
  if (auto k = datasheet_input_scale(sensor)) return *k;
  return fail(Errc::invalid_data,
              fmt::format("no input scale for '{}': give the SI-per-count scale its driver applies", sensor));
}

// The `noise` block (docs/noise.md) of one sensor, per axis of the target frame T:
// SI values in S are rotated (x_T = C·x_S), count values go through the represented map.
struct AxisNoise {
  Eigen::Vector3d density, random_walk;
  double rate_hz = 0;
};

std::optional<AxisNoise> noise_of(const Calibration& c, const std::string& sensor, const Eigen::Matrix3d& to_target) {
  const auto it = c.extra.find("noise");
  if (it == c.extra.end()) return std::nullopt;
  try {
    const auto block = nlohmann::json::parse(it->second);
    if (!block.contains(sensor)) return std::nullopt;
    const auto& n = block.at(sensor);
    const auto vec = [&](const char* key) {
      const auto& v = n.at(key).at("value");
      return Eigen::Vector3d(v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>());
    };
    AxisNoise a;
    const Eigen::Matrix3d squared = to_target.cwiseAbs2();
    a.density = (squared * vec("noise_density").cwiseAbs2()).cwiseSqrt();
    a.random_walk = (squared * vec("bias_random_walk").cwiseAbs2()).cwiseSqrt();
    a.rate_hz = n.value("rate_hz", 0.0);
    return a;
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

SensorCalibration represented_sensor(const SensorCalibration& s, const Eigen::Matrix3d& M, const Eigen::Vector3d& b) {
  SensorCalibration r;
  r.kind = s.kind;
  r.unit = s.unit;
  r.model = "affine";
  r.map.M = M;
  r.map.b = b;
  return r;
}

// ---------------------------------------------------------------------------------
// Kalibr and OpenVINS: one IMU (an accelerometer and a gyroscope) in the frame I of
// the accelerometer's triangular axes; forward models u_a = T_a·x_I, u_g = T_w·R_IG·x_I.
struct ImuIntrinsics {
  std::string accel, gyro;
  double k_a = 1, k_g = 1;
  Eigen::Matrix3d C = Eigen::Matrix3d::Identity();  // x_I = C·x_S
  Eigen::Matrix3d T_a = Eigen::Matrix3d::Identity(), T_w = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R_IG = Eigen::Matrix3d::Identity();  // Kalibr C_gyro_i, OpenVINS R_IMUtoGYRO
  // Kalibr's A (rad/s per m/s², measured-side: ω_m = … + A·C_gyro_i·a_i), from our G.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  std::optional<AxisNoise> noise_a, noise_g;
};

Result<ImuIntrinsics> imu_intrinsics(const Calibration& c, const ExportOptions& o, ExportResult& out) {
  ImuIntrinsics in;
  auto a = pick(c, SensorKind::accel, o.accel, {"acc1"}, false);
  if (!a) return std::unexpected(a.error());
  auto g = pick(c, SensorKind::gyro, o.gyro, {"gyr2"}, false);
  if (!g) return std::unexpected(g.error());
  if (a->empty() && g->empty()) return fail(Errc::invalid_data, "the calibration has neither an accelerometer nor a gyroscope");
  in.accel = *a;
  in.gyro = *g;
  if (!in.accel.empty()) {
    const auto& s = c.sensors.at(in.accel);
    auto k = input_scale(o, in.accel);
    if (!k) return std::unexpected(k.error());
    in.k_a = *k;
    if (!(std::abs(s.map.M.determinant()) > 0)) return fail(Errc::invalid_data, in.accel + ": singular matrix");
    if (s.map.M.determinant() < 0)
      return fail(Errc::unsupported, in.accel + ": mirrored axes (det M < 0) have no proper rotation into a Kalibr frame");
    const auto lq = lq_decompose(in.k_a * s.map.M.inverse());
    in.T_a = lq.lower;
    in.C = lq.orthogonal;
    out.represented.sensors[in.accel] = represented_sensor(s, in.C * s.map.M, Eigen::Vector3d::Zero());
    out.not_representable.push_back(fmt::format(
        "{}: offset {} {} is not exported (Kalibr/OpenVINS estimate biases online); as a start value the "
        "measurement-side bias is {} {}",
        in.accel, vec_text(s.map.b, 1, 4), s.unit, vec_text(-in.k_a * s.map.M.inverse() * s.map.b, 1, 4), s.unit));
    if (s.lever_arm_m)
      out.not_representable.push_back(fmt::format(
          "{}: lever arm {} mm (the position on the gimbal) is not exported", in.accel, vec_text(*s.lever_arm_m, 1e3, 1)));
  } else {
    out.not_representable.push_back("no accelerometer: Ta is the identity");
  }
  if (!in.gyro.empty()) {
    const auto& s = c.sensors.at(in.gyro);
    auto k = input_scale(o, in.gyro);
    if (!k) return std::unexpected(k.error());
    in.k_g = *k;
    if (!(std::abs(s.map.M.determinant()) > 0)) return fail(Errc::invalid_data, in.gyro + ": singular matrix");
    if (s.map.M.determinant() < 0)
      return fail(Errc::unsupported, in.gyro + ": mirrored axes (det M < 0) have no proper rotation into a Kalibr frame");
    const auto lq = lq_decompose(in.k_g * s.map.M.inverse() * in.C.transpose());
    in.T_w = lq.lower;
    in.R_IG = lq.orthogonal;
    out.represented.sensors[in.gyro] = represented_sensor(s, in.C * s.map.M, Eigen::Vector3d::Zero());
    out.not_representable.push_back(fmt::format(
        "{}: offset {} {} is not exported (Kalibr/OpenVINS estimate biases online); as a start value the "
        "measurement-side bias is {} {}",
        in.gyro, vec_text(s.map.b, 1, 5), s.unit, vec_text(-in.k_g * s.map.M.inverse() * s.map.b, 1, 5), s.unit));
    // Our G is the correction (ω = M·y + b + G·f); Kalibr's A is the measured-side
    // sensitivity: u = k·y = k·M⁻¹·(ω − b − G·f), so A·C_gyro_i = −k·M⁻¹·G·Cᵀ.
    auto terms = sensor_terms(s, "sensors." + in.gyro);
    if (!terms) return std::unexpected(terms.error());
    if (terms->g_sensitivity) {
      in.A = -in.k_g * s.map.M.inverse() * *terms->g_sensitivity * in.C.transpose() * in.R_IG.transpose();
      const Eigen::Vector3d p = terms->g_sensitivity_position_m;
      const Eigen::Vector3d imu = !in.accel.empty() && c.sensors.at(in.accel).lever_arm_m
                                      ? *c.sensors.at(in.accel).lever_arm_m
                                      : Eigen::Vector3d::Zero();
      if ((p - imu).norm() > 1e-6)
        out.not_representable.push_back(fmt::format(
            "{}: g-sensitivity was fitted on the specific force at {} mm; Kalibr applies A to the specific force "
            "at the IMU ({} mm)",
            in.gyro, vec_text(p, 1e3, 1), vec_text(imu, 1e3, 1)));
    }
  } else {
    out.not_representable.push_back("no gyroscope: Tw and R_IMUtoGYRO are the identity");
  }
  for (const auto& name : {in.accel, in.gyro}) {
    if (name.empty()) continue;
    out.frame_rotation[name] = in.C;
    if (const double tau = c.sensors.at(name).time_offset_s; tau != 0)
      out.not_representable.push_back(fmt::format(
          "{}: time offset {:.3f} ms against the gimbal's encoders is not exported (time_offset is against a camera)",
          name, tau * 1e3));
  }
  if (!in.accel.empty()) in.noise_a = noise_of(c, in.accel, in.C);
  if (!in.gyro.empty()) in.noise_g = noise_of(c, in.gyro, in.C);
  // A noise block in counts goes through the map instead of the rotation.
  const auto counts_noise = [&](const std::string& name, std::optional<AxisNoise>& n) {
    if (!n || name.empty()) return;
    const auto block = nlohmann::json::parse(c.extra.at("noise"));
    if (block.at(name).value("unit", std::string()) == "counts")
      n = noise_of(c, name, out.represented.sensors.at(name).map.M);
  };
  counts_noise(in.accel, in.noise_a);
  counts_noise(in.gyro, in.noise_g);
  for (const auto& [name, n] : {std::pair{in.accel, &in.noise_a}, std::pair{in.gyro, &in.noise_g}}) {
    if (name.empty()) continue;
    if (!*n)
      out.not_representable.push_back(fmt::format(
          "{}: no `noise` block: the noise densities and random walks are left out (run `imucal-fit noise` "
          "with --calibration and export its output)",
          name));
    else if ((*n)->density.maxCoeff() > 1.05 * (*n)->density.minCoeff())
      out.not_representable.push_back(
          fmt::format("{}: per-axis noise densities {} reduced to the largest (the format has one per sensor)", name,
                      vec_text((*n)->density, 1, 6)));
  }
  return in;
}

double update_rate(const ImuIntrinsics& in, const ExportOptions& o) {
  if (o.update_rate_hz > 0) return o.update_rate_hz;
  for (const auto& n : {in.noise_a, in.noise_g})
    if (n && n->rate_hz > 0) return n->rate_hz;
  return 250.0;
}

std::string noise_lines(const ImuIntrinsics& in, std::string_view indent) {
  std::string s;
  const auto line = [&](const std::optional<AxisNoise>& n, std::string_view key, bool walk, std::string_view unit) {
    if (n)
      s += fmt::format("{}{}: {}  # {}\n", indent, key, real(walk ? n->random_walk.maxCoeff() : n->density.maxCoeff()), unit);
    else
      s += fmt::format("{}# {}: unknown ({}): no noise block in the calibration\n", indent, key, unit);
  };
  line(in.noise_a, "accelerometer_noise_density", false, "m/s^2/sqrt(Hz)");
  line(in.noise_a, "accelerometer_random_walk", true, "m/s^3/sqrt(Hz)");
  line(in.noise_g, "gyroscope_noise_density", false, "rad/s/sqrt(Hz)");
  line(in.noise_g, "gyroscope_random_walk", true, "rad/s^2/sqrt(Hz)");
  return s;
}

std::string header_comment(const ImuIntrinsics& in, std::string_view what) {
  return fmt::format(
      "# {} written by imucal-fit export from an imucal-calibration/1 file.\n"
      "# accelerometer: {} (driver scale k = {} m/s^2 per count), gyroscope: {} (k = {} rad/s per count).\n"
      "# Frame I: the accelerometer's triangular axes, x_I = C x_S with C =\n"
      "#   {}\n#   {}\n#   {}\n",
      what, in.accel.empty() ? "none" : in.accel, num(in.k_a), in.gyro.empty() ? "none" : in.gyro, num(in.k_g),
      row3(in.C, 0), row3(in.C, 1), row3(in.C, 2));
}

Result<ExportResult> export_kalibr(const Calibration& c, const ExportOptions& o) {
  ExportResult out;
  auto in = imu_intrinsics(c, o, out);
  if (!in) return std::unexpected(in.error());
  std::string s = header_comment(*in, "Kalibr IMU configuration (imu.yaml) with scale-misalignment intrinsics");
  s += "imu0:\n";
  s += fmt::format("  rostopic: {}\n  update_rate: {}\n", o.rostopic, real(update_rate(*in, o)));
  s += noise_lines(*in, "  ");
  s += "  time_offset: 0.0\n  model: scale-misalignment\n";
  s += "  accelerometers:\n" + yaml_matrix("M", in->T_a, "    ");
  s += "  gyroscopes:\n" + yaml_matrix("M", in->T_w, "    ") + yaml_matrix("A", in->A, "    ") +
       yaml_matrix("C_gyro_i", in->R_IG, "    ");
  s += "  T_i_b:\n";
  for (int r = 0; r < 4; ++r)
    s += fmt::format("    - [{}, {}, {}, {}]\n", r == 0 ? "1.0" : "0.0", r == 1 ? "1.0" : "0.0", r == 2 ? "1.0" : "0.0",
                     r == 3 ? "1.0" : "0.0");
  out.text = std::move(s);
  out.represented.gravity_m_s2 = c.gravity_m_s2;
  return out;
}

Result<ExportResult> export_openvins(const Calibration& c, const ExportOptions& o) {
  ExportResult out;
  auto in = imu_intrinsics(c, o, out);
  if (!in) return std::unexpected(in.error());
  std::string s = "%YAML:1.0\n";
  s += header_comment(*in, "OpenVINS kalibr_imu_chain.yaml (imu_model kalibr: Dw = inv(Tw), Da = inv(Ta) lower-triangular)");
  s += "imu0:\n  T_i_b:\n";
  for (int r = 0; r < 4; ++r)
    s += fmt::format("    - [{}, {}, {}, {}]\n", r == 0 ? "1.0" : "0.0", r == 1 ? "1.0" : "0.0", r == 2 ? "1.0" : "0.0",
                     r == 3 ? "1.0" : "0.0");
  s += noise_lines(*in, "  ");
  s += fmt::format("  rostopic: {}\n  time_offset: 0.0\n  update_rate: {}\n  model: \"kalibr\"\n", o.rostopic,
                   real(update_rate(*in, o)));
  s += yaml_matrix("Tw", in->T_w, "  ") + yaml_matrix("R_IMUtoGYRO", in->R_IG, "  ") +
       yaml_matrix("Ta", in->T_a, "  ") + yaml_matrix("R_IMUtoACC", Eigen::Matrix3d::Identity(), "  ") +
       yaml_matrix("Tg", in->A * in->R_IG, "  ");
  out.text = std::move(s);
  out.represented.gravity_m_s2 = c.gravity_m_s2;
  return out;
}

// ---------------------------------------------------------------------------------
// Autopilots: per sensor x_B = Uᵀ·x_S = P·y + Uᵀ·b (polar split), u = k·y.
struct AutopilotSensor {
  std::string name;
  double k = 1;
  PolarDecomposition polar;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();  // Uᵀ·b
};

Result<std::vector<AutopilotSensor>> autopilot_sensors(const Calibration& c, const ExportOptions& o, ExportResult& out) {
  std::vector<AutopilotSensor> v;
  for (auto [kind, wanted, pref] : {std::tuple{SensorKind::accel, &o.accel, "acc1"}, std::tuple{SensorKind::gyro, &o.gyro, "gyr2"},
                                    std::tuple{SensorKind::mag, &o.mag, "comp"}}) {
    auto name = pick(c, kind, *wanted, {pref}, false);
    if (!name) return std::unexpected(name.error());
    if (name->empty()) continue;
    const auto& s = c.sensors.at(*name);
    auto k = input_scale(o, *name);
    if (!k) return std::unexpected(k.error());
    if (!(std::abs(s.map.M.determinant()) > 0)) return fail(Errc::invalid_data, *name + ": singular matrix");
    AutopilotSensor a{*name, *k, polar_decompose(s.map.M), {}};
    a.c = a.polar.rotation.transpose() * s.map.b;
    out.frame_rotation[*name] = a.polar.rotation.transpose();
    const double angle = rotation_angle_deg(a.polar.rotation);
    if (s.map.M.determinant() < 0)
      out.not_representable.push_back(*name + ": mirrored axes (det M < 0): the sensor frame is left-handed");
    else if (angle > 1e-9)
      out.not_representable.push_back(fmt::format(
          "{}: mounting rotation {:.3f} deg of the sensor's axes against S is not exported (the autopilot's board "
          "orientation holds it)",
          *name, angle));
    if (s.lever_arm_m)
      out.not_representable.push_back(fmt::format("{}: lever arm {} mm (the position on the gimbal) is not exported",
                                                  *name, vec_text(*s.lever_arm_m, 1e3, 1)));
    if (s.time_offset_s != 0)
      out.not_representable.push_back(
          fmt::format("{}: time offset {:.3f} ms is not exported", *name, s.time_offset_s * 1e3));
    if (kind != SensorKind::mag) {
      const Eigen::Matrix3d& P = a.polar.symmetric;
      double worst = 0;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          if (i != j) worst = std::max(worst, std::abs(P(i, j)) / std::sqrt(P(i, i) * P(j, j)));
      if (worst > 1e-12)
        out.not_representable.push_back(fmt::format(
            "{}: axis non-orthogonality up to {:.3f} mrad (off-diagonal of the symmetric part) is not representable: "
            "only per-axis scales",
            *name, worst * 1e3));
      if (kind == SensorKind::gyro) {
        const Eigen::Vector3d ppm = (P.diagonal() / a.k).array() - 1.0;
        if (ppm.cwiseAbs().maxCoeff() > 1e-12)
          out.not_representable.push_back(fmt::format(
              "{}: scale errors {} ppm against the driver's k are not representable (no gyroscope scale parameter)",
              *name, vec_text(ppm, 1e6, 0)));
      }
    } else if (s.unit != "uT") {
      out.not_representable.push_back(fmt::format(
          "{}: the calibration's unit is '{}', not uT (no field strength): the soft-iron matrix is written scaled to "
          "determinant 1, keeping the driver's scale k; the offsets (the hard iron) are in the driver's uT",
          *name, s.unit));
    }
    v.push_back(std::move(a));
  }
  if (v.empty()) return fail(Errc::invalid_data, "the calibration has no accelerometer, gyroscope or magnetometer");
  return v;
}

// The autopilot's parameters of one sensor, in the autopilot's units, and what they compute.
struct AutopilotParams {
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();     // accel: per-axis; mag: diagonal
  Eigen::Vector3d offdiag = Eigen::Vector3d::Zero();   // mag: (xy, xz, yz)
};

// PX4: accel x = S∘(u − o); gyro x = u − o; mag x = S_sym·(u − o), u in gauss.
// ArduPilot: accel and gyro as PX4; compass x = S_sym·(u + o), u in milligauss.
AutopilotParams autopilot_params(const Calibration& c, const AutopilotSensor& a, ExportTarget t) {
  const SensorKind kind = c.sensors.at(a.name).kind;
  const Eigen::Matrix3d& P = a.polar.symmetric;
  AutopilotParams p;
  if (kind == SensorKind::accel) {
    p.scale = P.diagonal() / a.k;
    p.offset = -a.c.cwiseQuotient(p.scale);
  } else if (kind == SensorKind::gyro) {
    p.offset = -a.c;
  } else {
    Eigen::Matrix3d S = P / a.k;
    const Eigen::Vector3d o_uT = -S.inverse() * a.c;  // x = S·(u − o) in µT
    // Normalised (|x| = 1, no field strength): S would be ≈ 1/|field| and the autopilot's
    // field-strength checks fail; det S = 1 keeps the driver's scale. o does not change.
    if (c.sensors.at(a.name).unit != "uT") S /= std::cbrt(S.determinant());
    p.scale = S.diagonal();
    p.offdiag = {S(0, 1), S(0, 2), S(1, 2)};
    p.offset = t == ExportTarget::px4 ? Eigen::Vector3d(o_uT / kGauss_uT) : Eigen::Vector3d(-o_uT / kMilliGauss_uT);
  }
  return p;
}

// What the parameters compute, from raw counts, in the calibration's units.
SensorCalibration autopilot_represented(const SensorCalibration& s, double k, const AutopilotParams& p, ExportTarget t) {
  Eigen::Matrix3d M;
  Eigen::Vector3d b;
  if (s.kind == SensorKind::accel) {
    M = k * p.scale.asDiagonal().toDenseMatrix();
    b = -p.scale.cwiseProduct(p.offset);
  } else if (s.kind == SensorKind::gyro) {
    M = k * Eigen::Matrix3d::Identity();
    b = -p.offset;
  } else {
    Eigen::Matrix3d S;
    S << p.scale.x(), p.offdiag.x(), p.offdiag.y(), p.offdiag.x(), p.scale.y(), p.offdiag.z(), p.offdiag.y(),
        p.offdiag.z(), p.scale.z();
    const Eigen::Vector3d o_uT = t == ExportTarget::px4 ? Eigen::Vector3d(p.offset * kGauss_uT)
                                                          : Eigen::Vector3d(-p.offset * kMilliGauss_uT);
    M = k * S;
    b = -S * o_uT;
    SensorCalibration r = represented_sensor(s, M, b);
    r.unit = "uT";  // what the driver computes, also for a normalised calibration (scaled, see above)
    return r;
  }
  return represented_sensor(s, M, b);
}

std::string px4_name(SensorKind kind, int instance, std::string_view field, char axis) {
  const char* base = kind == SensorKind::accel ? "ACC" : kind == SensorKind::gyro ? "GYRO" : "MAG";
  return fmt::format("CAL_{}{}_{}{}", base, instance, axis, field);
}

std::string ardupilot_name(SensorKind kind, int instance, std::string_view field, char axis) {
  const std::string n = instance == 0 ? "" : std::to_string(instance + 1);
  if (kind == SensorKind::accel) return fmt::format("INS_ACC{}{}_{}", n, field, axis);
  if (kind == SensorKind::gyro) return fmt::format("INS_GYR{}OFFS_{}", n, axis);
  return fmt::format("COMPASS_{}{}_{}", field, n, axis);
}

Result<ExportResult> export_autopilot(const Calibration& c, ExportTarget t, const ExportOptions& o) {
  ExportResult out;
  auto sensors = autopilot_sensors(c, o, out);
  if (!sensors) return std::unexpected(sensors.error());
  const bool px4 = t == ExportTarget::px4;
  std::string s;
  if (px4)
    s = "# Onboard parameters (QGroundControl .params) written by imucal-fit export.\n"
        "# Set CAL_*_ID to the device id of each sensor before loading; the autopilot stores float32.\n"
        "#\n# Vehicle-Id Component-Id Name Value Type\n";
  else
    s = "# ArduPilot parameter file (NAME,VALUE) written by imucal-fit export.\n"
        "# The autopilot stores float32; set INS_ACC*_ID / COMPASS_DEV_ID to the sensors' ids.\n";
  const auto param = [&](const std::string& name, double v) {
    s += px4 ? fmt::format("1\t1\t{}\t{}\t9\n", name, num(v)) : fmt::format("{},{}\n", name, num(v));
  };
  for (const auto& a : *sensors) {
    const auto& sc = c.sensors.at(a.name);
    const auto p = autopilot_params(c, a, t);
    s += fmt::format("# {}: {} ({}), driver scale k = {} {} per count\n", a.name, to_string(sc.kind), sc.unit, num(a.k),
                     sc.unit);
    for (int i = 0; i < 3; ++i) {
      const char axis = "XYZ"[i];
      if (px4) {
        param(px4_name(sc.kind, o.instance, "OFF", axis), p.offset[i]);
        if (sc.kind != SensorKind::gyro) param(px4_name(sc.kind, o.instance, "SCALE", axis), p.scale[i]);
      } else if (sc.kind == SensorKind::accel) {
        param(ardupilot_name(sc.kind, o.instance, "OFFS", axis), p.offset[i]);
        param(ardupilot_name(sc.kind, o.instance, "SCAL", axis), p.scale[i]);
      } else if (sc.kind == SensorKind::gyro) {
        param(ardupilot_name(sc.kind, o.instance, "", axis), p.offset[i]);
      } else {
        param(ardupilot_name(sc.kind, o.instance, "OFS", axis), p.offset[i]);
        param(ardupilot_name(sc.kind, o.instance, "DIA", axis), p.scale[i]);
      }
    }
    if (sc.kind == SensorKind::mag)
      for (int i = 0; i < 3; ++i) {
        const char axis = "XYZ"[i];
        if (px4)
          param(fmt::format("CAL_MAG{}_{}ODIAG", o.instance, axis), p.offdiag[i]);
        else
          param(ardupilot_name(sc.kind, o.instance, "ODI", axis), p.offdiag[i]);
      }
    out.represented.sensors[a.name] = autopilot_represented(sc, a.k, p, t);
  }
  out.text = std::move(s);
  out.represented.gravity_m_s2 = c.gravity_m_s2;
  return out;
}

// ---------------------------------------------------------------------------------
constexpr const char* kCsvFormat = "imucal-calibration-csv/1";
constexpr const char* kCsvHeader =
    "sensor,kind,unit,model,m11,m12,m13,m21,m22,m23,m31,m32,m33,b1,b2,b3,"
    "lever_arm_x_m,lever_arm_y_m,lever_arm_z_m,time_offset_s";

Result<ExportResult> export_csv(const Calibration& c) {
  ExportResult out;
  std::string s = fmt::format("# format: {}\n# gravity_m_s2: {}\n# base_tilt_rad: {},{}\n{}\n", kCsvFormat,
                              num(c.gravity_m_s2), num(c.base_tilt_rad.x()), num(c.base_tilt_rad.y()), kCsvHeader);
  out.represented.gravity_m_s2 = c.gravity_m_s2;
  out.represented.base_tilt_rad = c.base_tilt_rad;
  for (const auto& [name, sc] : c.sensors) {
    s += fmt::format("{},{},{},{}", name, to_string(sc.kind), sc.unit, sc.model);
    for (int i = 0; i < 9; ++i) s += "," + num(sc.map.M(i / 3, i % 3));
    for (int i = 0; i < 3; ++i) s += "," + num(sc.map.b[i]);
    for (int i = 0; i < 3; ++i) s += "," + (sc.lever_arm_m ? num((*sc.lever_arm_m)[i]) : std::string());
    s += "," + num(sc.time_offset_s) + "\n";
    SensorCalibration r = represented_sensor(sc, sc.map.M, sc.map.b);
    r.model = sc.model;
    r.lever_arm_m = sc.lever_arm_m;
    r.time_offset_s = sc.time_offset_s;
    out.represented.sensors[name] = std::move(r);
    out.frame_rotation[name] = Eigen::Matrix3d::Identity();
  }
  out.text = std::move(s);
  return out;
}

// ---------------------------------------------------------------------------------
// Parsers.

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::optional<double> to_double(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '"' && s.back() == '"' && s.size() >= 2) s = s.substr(1, s.size() - 2);
  double v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

struct Lines {
  std::vector<std::string_view> lines;
  explicit Lines(std::string_view text) {
    std::size_t pos = 0;
    while (pos <= text.size()) {
      const auto end = text.find('\n', pos);
      lines.push_back(text.substr(pos, end == std::string_view::npos ? std::string_view::npos : end - pos));
      if (end == std::string_view::npos) break;
      pos = end + 1;
    }
  }
};

// The YAML subset these exports use: nested `key:` maps by indentation, `key: scalar`,
// and matrices as `- [a, b, c]` rows under a key. Keys are flattened with '/'.
struct FlatYaml {
  std::map<std::string, std::string> scalars;
  std::map<std::string, std::vector<std::vector<double>>> matrices;
};

Result<FlatYaml> parse_yaml(std::string_view text, std::string_view name) {
  FlatYaml y;
  std::vector<std::pair<std::size_t, std::string>> stack;  // indent, key
  const Lines lines(text);
  for (std::size_t i = 0; i < lines.lines.size(); ++i) {
    std::string_view line = lines.lines[i];
    if (const auto hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    if (trim(line).empty() || line.starts_with('%')) continue;
    const std::size_t indent = line.find_first_not_of(' ');
    const std::string_view body = trim(line);
    if (body.starts_with('-')) {
      if (stack.empty()) return fail(Errc::parse_error, "a list row outside a key", std::string(name), i + 1);
      std::string_view row = trim(body.substr(1));
      if (!row.starts_with('[') || !row.ends_with(']'))
        return fail(Errc::parse_error, "expected a row '- [a, b, c]'", std::string(name), i + 1);
      row = row.substr(1, row.size() - 2);
      std::vector<double> values;
      while (!row.empty()) {
        const auto comma = row.find(',');
        auto v = to_double(row.substr(0, comma));
        if (!v) return fail(Errc::parse_error, "not a number in a matrix row", std::string(name), i + 1);
        values.push_back(*v);
        if (comma == std::string_view::npos) break;
        row = row.substr(comma + 1);
      }
      std::string path;
      for (const auto& [ind, key] : stack) path += (path.empty() ? "" : "/") + key;
      y.matrices[path].push_back(std::move(values));
      continue;
    }
    const auto colon = body.find(':');
    if (colon == std::string_view::npos) return fail(Errc::parse_error, "expected 'key: value'", std::string(name), i + 1);
    while (!stack.empty() && stack.back().first >= indent) stack.pop_back();
    const std::string key(trim(body.substr(0, colon)));
    const std::string_view value = trim(body.substr(colon + 1));
    std::string path;
    for (const auto& [ind, k] : stack) path += k + "/";
    path += key;
    if (value.empty())
      stack.emplace_back(indent, key);
    else
      y.scalars[path] = std::string(value);
  }
  return y;
}

Result<Eigen::Matrix3d> matrix3(const FlatYaml& y, const std::string& key, std::string_view name) {
  const auto it = y.matrices.find(key);
  if (it == y.matrices.end() || it->second.size() != 3)
    return fail(Errc::parse_error, fmt::format("'{}' is missing or not 3 rows", key), std::string(name));
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    if (it->second[r].size() != 3) return fail(Errc::parse_error, fmt::format("'{}' row {} has not 3 values", key, r + 1), std::string(name));
    for (int col = 0; col < 3; ++col) m(r, col) = it->second[r][col];
  }
  return m;
}

Result<Calibration> parse_imu_yaml(std::string_view text, ExportTarget t, const ExportOptions& o, std::string_view name) {
  auto y = parse_yaml(text, name);
  if (!y) return std::unexpected(y.error());
  const bool kalibr = t == ExportTarget::kalibr;
  auto Ta = matrix3(*y, kalibr ? "imu0/accelerometers/M" : "imu0/Ta", name);
  auto Tw = matrix3(*y, kalibr ? "imu0/gyroscopes/M" : "imu0/Tw", name);
  auto R = matrix3(*y, kalibr ? "imu0/gyroscopes/C_gyro_i" : "imu0/R_IMUtoGYRO", name);
  if (!Ta) return std::unexpected(Ta.error());
  if (!Tw) return std::unexpected(Tw.error());
  if (!R) return std::unexpected(R.error());
  if (!kalibr) {
    auto Ra = matrix3(*y, "imu0/R_IMUtoACC", name);
    if (!Ra) return std::unexpected(Ra.error());
    // The accelerometer's rotation into I: a_m = Ta·R_IMUtoACC·a_I.
    *Ta = *Ta * *Ra;
  }
  Calibration c;
  const auto add = [&](const std::string& sensor, SensorKind kind, const Eigen::Matrix3d& M) -> Result<void> {
    if (sensor.empty()) return {};
    auto k = input_scale(o, sensor);
    if (!k) return std::unexpected(k.error());
    SensorCalibration s;
    s.kind = kind;
    s.unit = std::string(si_unit(kind));
    s.map.M = *k * M;
    s.map.b.setZero();
    c.sensors[sensor] = s;
    return {};
  };
  // The sensor names come from the options (the file has none); the defaults are the writer's.
  const std::string accel = o.accel.empty() ? "acc1" : o.accel;
  const std::string gyro = o.gyro.empty() ? "gyr2" : o.gyro;
  if (auto r = add(accel, SensorKind::accel, Ta->inverse()); !r) return std::unexpected(r.error());
  // u_g = Tw·R·x_I → x_I = Rᵀ·Tw⁻¹·u_g
  if (auto r = add(gyro, SensorKind::gyro, R->transpose() * Tw->inverse()); !r) return std::unexpected(r.error());
  return c;
}

Result<Calibration> parse_autopilot(std::string_view text, ExportTarget t, const ExportOptions& o, std::string_view name) {
  const bool px4 = t == ExportTarget::px4;
  std::map<std::string, double> params;
  const Lines lines(text);
  for (std::size_t i = 0; i < lines.lines.size(); ++i) {
    const std::string_view line = trim(lines.lines[i]);
    if (line.empty() || line.starts_with('#')) continue;
    std::vector<std::string_view> f;
    std::string_view rest = line;
    const char sep = px4 ? '\t' : ',';
    while (true) {
      const auto p = rest.find(sep);
      f.push_back(trim(rest.substr(0, p)));
      if (p == std::string_view::npos) break;
      rest = rest.substr(p + 1);
    }
    const std::size_t name_at = px4 ? 2 : 0;
    if (f.size() < name_at + 2) return fail(Errc::parse_error, "too few fields", std::string(name), i + 1);
    auto v = to_double(f[name_at + 1]);
    if (!v) return fail(Errc::parse_error, "the value is not a number", std::string(name), i + 1);
    params[std::string(f[name_at])] = *v;
  }
  const auto get = [&](const std::string& key) -> Result<double> {
    const auto it = params.find(key);
    if (it == params.end()) return fail(Errc::parse_error, "missing parameter " + key, std::string(name));
    return it->second;
  };
  Calibration c;
  for (auto [kind, sensor] : {std::pair{SensorKind::accel, o.accel.empty() ? std::string("acc1") : o.accel},
                              std::pair{SensorKind::gyro, o.gyro.empty() ? std::string("gyr2") : o.gyro},
                              std::pair{SensorKind::mag, o.mag.empty() ? std::string("comp") : o.mag}}) {
    const std::string probe = px4 ? px4_name(kind, o.instance, "OFF", 'X')
                                  : ardupilot_name(kind, o.instance, kind == SensorKind::accel ? "OFFS"
                                                                     : kind == SensorKind::gyro ? ""
                                                                                                : "OFS",
                                                   'X');
    if (!params.contains(probe)) continue;
    AutopilotParams p;
    for (int i = 0; i < 3; ++i) {
      const char axis = "XYZ"[i];
      Result<double> off = px4 ? get(px4_name(kind, o.instance, "OFF", axis))
                               : get(ardupilot_name(kind, o.instance,
                                                    kind == SensorKind::accel ? "OFFS" : kind == SensorKind::gyro ? "" : "OFS",
                                                    axis));
      if (!off) return std::unexpected(off.error());
      p.offset[i] = *off;
      if (kind != SensorKind::gyro) {
        auto sc = px4 ? get(px4_name(kind, o.instance, "SCALE", axis))
                      : get(ardupilot_name(kind, o.instance, kind == SensorKind::accel ? "SCAL" : "DIA", axis));
        if (!sc) return std::unexpected(sc.error());
        p.scale[i] = *sc;
      }
      if (kind == SensorKind::mag) {
        auto od = px4 ? get(fmt::format("CAL_MAG{}_{}ODIAG", o.instance, axis)) : get(ardupilot_name(kind, o.instance, "ODI", axis));
        if (!od) return std::unexpected(od.error());
        p.offdiag[i] = *od;
      }
    }
    auto k = input_scale(o, sensor);
    if (!k) return std::unexpected(k.error());
    SensorCalibration s;
    s.kind = kind;
    s.unit = std::string(si_unit(kind));
    c.sensors[sensor] = autopilot_represented(s, *k, p, t);
  }
  if (c.sensors.empty()) return fail(Errc::parse_error, "no calibration parameters of instance " + std::to_string(o.instance), std::string(name));
  return c;
}

Result<Calibration> parse_csv(std::string_view text, std::string_view name) {
  Calibration c;
  bool header = false, format = false;
  const Lines lines(text);
  for (std::size_t i = 0; i < lines.lines.size(); ++i) {
    const std::string_view line = trim(lines.lines[i]);
    const auto err = [&](std::string what) { return fail(Errc::parse_error, std::move(what), std::string(name), i + 1); };
    if (line.empty()) continue;
    if (line.starts_with('#')) {
      const std::string_view meta = trim(line.substr(1));
      const auto colon = meta.find(':');
      if (colon == std::string_view::npos) continue;
      const std::string_view key = trim(meta.substr(0, colon)), value = trim(meta.substr(colon + 1));
      if (key == "format") {
        if (value != kCsvFormat) return err(fmt::format("format '{}' is not {}", value, kCsvFormat));
        format = true;
      } else if (key == "gravity_m_s2") {
        auto g = to_double(value);
        if (!g) return err("gravity_m_s2 is not a number");
        c.gravity_m_s2 = *g;
      } else if (key == "base_tilt_rad") {
        const auto comma = value.find(',');
        auto a = to_double(value.substr(0, comma));
        auto b = comma == std::string_view::npos ? std::nullopt : to_double(value.substr(comma + 1));
        if (!a || !b) return err("base_tilt_rad is not two numbers");
        c.base_tilt_rad = {*a, *b};
      }
      continue;
    }
    if (!header) {
      if (line != kCsvHeader) return err("unexpected header");
      header = true;
      continue;
    }
    std::vector<std::string_view> f;
    std::string_view rest = line;
    while (true) {
      const auto p = rest.find(',');
      f.push_back(rest.substr(0, p));
      if (p == std::string_view::npos) break;
      rest = rest.substr(p + 1);
    }
    if (f.size() != 20) return err(fmt::format("{} fields, expected 20", f.size()));
    SensorCalibration s;
    const auto kind = parse_sensor_kind(f[1]);
    if (!kind) return err(fmt::format("unknown kind '{}'", f[1]));
    s.kind = *kind;
    s.unit = std::string(f[2]);
    s.model = std::string(f[3]);
    std::array<double, 20> v{};
    for (std::size_t j = 4; j < 20; ++j) {
      if (j >= 16 && j <= 18 && f[j].empty()) continue;
      auto d = to_double(f[j]);
      if (!d) return err(fmt::format("field {} is not a number", j + 1));
      v[j] = *d;
    }
    for (int j = 0; j < 9; ++j) s.map.M(j / 3, j % 3) = v[4 + j];
    s.map.b = {v[13], v[14], v[15]};
    if (!f[16].empty() || !f[17].empty() || !f[18].empty()) s.lever_arm_m = Eigen::Vector3d(v[16], v[17], v[18]);
    s.time_offset_s = v[19];
    c.sensors[std::string(f[0])] = std::move(s);
  }
  if (!format) return fail(Errc::parse_error, fmt::format("no '# format: {}' line", kCsvFormat), std::string(name));
  return c;
}

}  // namespace

std::string_view to_string(ExportTarget t) noexcept {
  switch (t) {
    case ExportTarget::kalibr: return "kalibr";
    case ExportTarget::openvins: return "openvins";
    case ExportTarget::px4: return "px4";
    case ExportTarget::ardupilot: return "ardupilot";
    case ExportTarget::csv: return "csv";
  }
  return "?";
}

std::optional<ExportTarget> parse_export_target(std::string_view s) noexcept {
  for (auto t : {ExportTarget::kalibr, ExportTarget::openvins, ExportTarget::px4, ExportTarget::ardupilot, ExportTarget::csv})
    if (s == to_string(t)) return t;
  return std::nullopt;
}

std::optional<double> datasheet_input_scale(std::string_view sensor) noexcept {
  constexpr double g = 9.80665;
  if (sensor == "gyr1") return 8.75e-3 * kDegToRad;
  if (sensor == "gyr2") return kDegToRad / 131.0;
  if (sensor == "acc1") return g / 8192.0;
  if (sensor == "acc2") return 1.95e-3 * g / 16.0;
  if (sensor == "comp") return 1.0 / 10.9;
  return std::nullopt;
}

std::string ExportOptions::validate() const {
  for (const auto& [name, k] : input_scale)
    if (!(k > 0) || !std::isfinite(k)) return fmt::format("input scale of '{}' must be > 0", name);
  if (instance < 0 || instance > 2) return "instance must be 0, 1 or 2";
  if (!(update_rate_hz >= 0) || !std::isfinite(update_rate_hz)) return "update rate must be >= 0";
  if (rostopic.empty() || rostopic.find_first_of(" \t\n#:") != std::string::npos) return "rostopic must be a plain topic name";
  return {};
}

PolarDecomposition polar_decompose(const Eigen::Matrix3d& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& W = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  PolarDecomposition p;
  p.rotation = W * V.transpose();
  p.symmetric = V * svd.singularValues().asDiagonal() * V.transpose();
  p.symmetric = 0.5 * (p.symmetric + p.symmetric.transpose()).eval();
  return p;
}

LqDecomposition lq_decompose(const Eigen::Matrix3d& A) {
  // A = L·Q  ⇔  Aᵀ = Qᵀ·Lᵀ, a QR decomposition of Aᵀ.
  const Eigen::HouseholderQR<Eigen::Matrix3d> qr(A.transpose());
  Eigen::Matrix3d Q = qr.householderQ();
  Eigen::Matrix3d R = qr.matrixQR().triangularView<Eigen::Upper>();
  for (int i = 0; i < 3; ++i)
    if (R(i, i) < 0) {
      R.row(i) *= -1.0;
      Q.col(i) *= -1.0;
    }
  return {R.transpose(), Q.transpose()};
}

Result<ExportResult> export_calibration(const Calibration& c, ExportTarget target, const ExportOptions& options) {
  if (const auto why = options.validate(); !why.empty()) throw std::invalid_argument("ExportOptions: " + why);
  switch (target) {
    case ExportTarget::kalibr: return export_kalibr(c, options);
    case ExportTarget::openvins: return export_openvins(c, options);
    case ExportTarget::px4:
    case ExportTarget::ardupilot: return export_autopilot(c, target, options);
    case ExportTarget::csv: return export_csv(c);
  }
  return fail(Errc::unsupported, "unknown export target");
}

Result<Calibration> parse_export(std::string_view text, ExportTarget target, const ExportOptions& options,
                                 std::string_view name) {
  switch (target) {
    case ExportTarget::kalibr:
    case ExportTarget::openvins: return parse_imu_yaml(text, target, options, name);
    case ExportTarget::px4:
    case ExportTarget::ardupilot: return parse_autopilot(text, target, options, name);
    case ExportTarget::csv: return parse_csv(text, name);
  }
  return fail(Errc::unsupported, "unknown export target");
}

}  // namespace imucal
