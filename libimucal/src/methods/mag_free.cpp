// Magnetometer without a gimbal: ellipsoid fit, ML refinement, accelerometer
// alignment and dip (mag_free.hpp, docs/magnetometer-free.md).

#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <imucal/kinematics.hpp>
#include <imucal/mag_free.hpp>
#include <numbers>
#include <nlohmann/json.hpp>

#include "json_text.hpp"
#include "least_squares.hpp"

namespace imucal {

namespace {

constexpr std::size_t kMinSamples = 50;
constexpr double kMinSpreadRatio = 1e-3;  // smallest/largest variance of the samples
constexpr std::size_t kMaxAlignSamples = 10000;
constexpr double kMaxDipResidualRad = 2.0 * kDegToRad;  // rms of âᵀRx̂ + sin δ

Eigen::Matrix3d symmetric_from(const Eigen::VectorXd& p) {
  Eigen::Matrix3d M;
  M << p[0], p[1], p[2], p[1], p[3], p[4], p[2], p[4], p[5];
  return M;
}

Eigen::Matrix3d sqrt_spd(const Eigen::Matrix3d& A) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> e(A);
  return e.eigenvectors() * e.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() * e.eigenvectors().transpose();
}

struct Start {
  Eigen::Matrix3d M;  // unit sphere: |M(u − o)| = 1
  Eigen::Vector3d o;
  std::string kind;
};

// Algebraic quadric fit in normalised coordinates u; the sphere when not an ellipsoid.
std::optional<Start> algebraic_start(const std::vector<Eigen::Vector3d>& u) {
  // Scatter matrices as one product each (GEMM): the rows are the regressors.
  Eigen::Matrix<double, 10, Eigen::Dynamic> Phi(10, static_cast<Eigen::Index>(u.size()));
  Eigen::VectorXd sq(static_cast<Eigen::Index>(u.size()));
  for (std::size_t i = 0; i < u.size(); ++i) {
    const Eigen::Vector3d& v = u[i];
    Phi.col(static_cast<Eigen::Index>(i)) << v.x() * v.x(), v.y() * v.y(), v.z() * v.z(), 2 * v.x() * v.y(),
        2 * v.x() * v.z(), 2 * v.y() * v.z(), 2 * v.x(), 2 * v.y(), 2 * v.z(), 1.0;
    sq[static_cast<Eigen::Index>(i)] = v.squaredNorm();
  }
  const Eigen::Matrix<double, 10, 10> S = Phi * Phi.transpose();
  const Eigen::Matrix4d Ss = S.bottomRightCorner<4, 4>();  // rows 2u and 1
  const Eigen::Vector4d gs = -(Phi.bottomRows<4>() * sq);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 10, 10>> eig(S);
  if (eig.info() == Eigen::Success) {
    const Eigen::Matrix<double, 10, 1> th = eig.eigenvectors().col(0);
    Eigen::Matrix3d A;
    A << th[0], th[3], th[4], th[3], th[1], th[5], th[4], th[5], th[2];
    const Eigen::Vector3d g = th.segment<3>(6);
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(A);
    if (lu.isInvertible()) {
      const Eigen::Vector3d o = -lu.solve(g);
      const double k = o.dot(A * o) - th[9];
      const Eigen::Matrix3d Ak = A / k;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> ea(Ak);
      if (std::isfinite(k) && k != 0 && ea.eigenvalues().minCoeff() > 0 &&
          ea.eigenvalues().maxCoeff() < 100 * ea.eigenvalues().minCoeff())
        return Start{sqrt_spd(Ak), o, "ellipsoid"};
    }
  }
  // Sphere: |u|² + 2gᵀu + d = 0, linear in (g, d).
  const Eigen::LDLT<Eigen::Matrix4d> ls(Ss);
  if (ls.info() != Eigen::Success) return std::nullopt;
  const Eigen::Vector4d gd = ls.solve(gs);
  const Eigen::Vector3d c = -gd.head<3>();
  const double r2 = c.squaredNorm() - gd[3];
  if (!(r2 > 0) || !std::isfinite(r2)) return std::nullopt;
  return Start{Eigen::Matrix3d::Identity() / std::sqrt(r2), c, "sphere"};
}

// Sampson distance of u to the ellipsoid |M(u − o)| = 1 and its gradient in p.
// p: 6 of M (symmetric_from), 3 of o.
detail::ResidualFunction ellipsoid_residuals(const std::vector<Eigen::Vector3d>& u) {
  return [&u](const Eigen::VectorXd& p, Eigen::VectorXd& r, Eigen::MatrixXd* J) {
    const Eigen::Matrix3d M = symmetric_from(p.head<6>());
    const Eigen::Vector3d o = p.tail<3>();
    if (Eigen::LLT<Eigen::Matrix3d>(M).info() != Eigen::Success) return false;  // positive definite only
    r.resize(static_cast<Eigen::Index>(u.size()));
    if (J) J->resize(r.size(), 9);
    // For the symmetric basis E_j (j < 6, pair (a, b)): xᵀ·E_j·y = x_a·y_b + x_b·y_a (a ≠ b)
    // or x_a·y_a. With z = M·v, w = M·z, q = M·w, qq = M·q (M symmetric):
    //   ∂n = zᵀ·E_j·v / n,  ∂|w| = (wᵀ·E_j·z + qᵀ·E_j·v) / |w|        (M entries)
    //   ∂n = −w_k / n,      ∂|w| = −qq_k / |w|                          (o_k)
    constexpr int pa[6] = {0, 0, 0, 1, 1, 2}, pb[6] = {0, 1, 2, 1, 2, 2};
    const auto bil = [&](const Eigen::Vector3d& x, const Eigen::Vector3d& y, int j) {
      const int a = pa[j], b = pb[j];
      return a == b ? x[a] * y[a] : x[a] * y[b] + x[b] * y[a];
    };
    for (std::size_t i = 0; i < u.size(); ++i) {
      const Eigen::Vector3d v = u[i] - o;
      const Eigen::Vector3d z = M * v;
      const Eigen::Vector3d w = M * z;
      const double n = z.norm(), nw = w.norm();
      if (!(n > 0) || !(nw > 0)) return false;
      const double ri = (n - 1.0) * n / nw;
      const auto k = static_cast<Eigen::Index>(i);
      r[k] = ri;
      if (!J) continue;
      const Eigen::Vector3d q = M * w, qq = M * q;
      const double cn = (2 * n - 1.0) / (n * nw), cw = ri / (nw * nw);
      for (int j = 0; j < 6; ++j) (*J)(k, j) = cn * bil(z, v, j) - cw * (bil(w, z, j) + bil(q, v, j));
      for (int c = 0; c < 3; ++c) (*J)(k, 6 + c) = -cn * w[c] + cw * qq[c];
    }
    return true;
  };
}

// Up-vector alignment: e_i = âᵢᵀ·exp([φ]×)·R0·x̂ᵢ + s,  s = sin δ; p = (φ, s).
detail::ResidualFunction dip_residuals(const std::vector<Eigen::Vector3d>& up, const std::vector<Eigen::Vector3d>& xh,
                                       const Eigen::Matrix3d& R0) {
  return [&up, &xh, R0](const Eigen::VectorXd& p, Eigen::VectorXd& r, Eigen::MatrixXd* J) {
    const Eigen::Vector3d phi = p.head<3>();
    const double a = phi.norm();
    const Eigen::Matrix3d R =
        (a > 0 ? Eigen::AngleAxisd(a, phi / a).toRotationMatrix() : Eigen::Matrix3d::Identity()) * R0;
    r.resize(static_cast<Eigen::Index>(up.size()));
    if (J) J->resize(r.size(), 4);
    for (std::size_t i = 0; i < up.size(); ++i) {
      const Eigen::Vector3d v = R * xh[i];
      const auto k = static_cast<Eigen::Index>(i);
      r[k] = up[i].dot(v) + p[3];
      if (J) {
        J->block<1, 3>(k, 0) = v.cross(up[i]).transpose();
        (*J)(k, 3) = 1.0;
      }
    }
    return true;
  };
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& B) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

SphereCoverage sphere_coverage(std::span<const Eigen::Vector3d> directions, int bands) {
  SphereCoverage c;
  if (bands < 1) bands = 1;
  c.cells = bands * bands;
  std::vector<char> hit(static_cast<std::size_t>(c.cells), 0);
  for (const auto& d : directions) {
    const double n = d.norm();
    if (!(n > 0) || !std::isfinite(n)) continue;
    const Eigen::Vector3d e = d / n;
    const int zb = std::clamp(static_cast<int>(std::floor((e.z() + 1.0) / 2.0 * bands)), 0, bands - 1);
    const double az = std::atan2(e.y(), e.x()) + kPi;  // 0..2π
    const int ab = std::clamp(static_cast<int>(std::floor(az / (2 * kPi) * bands)), 0, bands - 1);
    hit[static_cast<std::size_t>(zb * bands + ab)] = 1;
  }
  // Per axis direction: the cells whose centre is nearest to it.
  int group_cells[6] = {}, group_hit[6] = {};
  for (int zb = 0; zb < bands; ++zb)
    for (int ab = 0; ab < bands; ++ab) {
      const double z = -1.0 + (2.0 * zb + 1.0) / bands, rho = std::sqrt(std::max(0.0, 1 - z * z));
      const double az = (2.0 * ab + 1.0) / bands * kPi - kPi;
      const Eigen::Vector3d e(rho * std::cos(az), rho * std::sin(az), z);
      Eigen::Index axis = 0;
      e.cwiseAbs().maxCoeff(&axis);
      const int g = static_cast<int>(2 * axis + (e[axis] < 0 ? 1 : 0));
      const bool h = hit[static_cast<std::size_t>(zb * bands + ab)] != 0;
      ++group_cells[g];
      group_hit[g] += h ? 1 : 0;
      c.hit += h ? 1 : 0;
    }
  c.fraction = static_cast<double>(c.hit) / c.cells;
  const char* names[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
  for (int g = 0; g < 6; ++g)
    if (group_cells[g] > 0 && 2 * group_hit[g] < group_cells[g]) c.missing.emplace_back(names[g]);
  return c;
}

std::string MagFreeOptions::validate() const {
  if (field_uT && (!(*field_uT > 0) || !std::isfinite(*field_uT))) return "the field strength must be > 0 uT";
  if (!(coverage_warn >= 0 && coverage_warn <= 1)) return "the coverage threshold must be in [0, 1]";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  return {};
}

Result<MagFreeResult> fit_magnetometer_free(std::span<const Eigen::Vector3d> mag, std::span<const Eigen::Vector3d> accel,
                                            const MagFreeOptions& o) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("fit_magnetometer_free: " + err);
  if (!accel.empty() && accel.size() != mag.size())
    throw std::invalid_argument("fit_magnetometer_free: accel and mag sizes differ");
  std::vector<std::size_t> k;
  k.reserve(mag.size());
  for (std::size_t i = 0; i < mag.size(); ++i)
    if (mag[i].allFinite()) k.push_back(i);
  if (k.size() < kMinSamples)
    return fail(Errc::invalid_data, fmt::format("too few magnetometer samples ({}, need {})", k.size(), kMinSamples));
  const auto N = static_cast<double>(k.size());
  const double F = o.field_uT.value_or(1.0);

  // Normalised coordinates: centred on the mean, scaled by the rms distance from it.
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (auto i : k) c += mag[i];
  c /= N;
  double s2 = 0;
  for (auto i : k) s2 += (mag[i] - c).squaredNorm();
  const double s = std::sqrt(s2 / N);
  if (!(s > 0) || !std::isfinite(s))
    return fail(Errc::invalid_data, "the magnetometer readings do not vary (is the sensor connected and turned?)");
  std::vector<Eigen::Vector3d> u(k.size());
  for (std::size_t j = 0; j < k.size(); ++j) u[j] = (mag[k[j]] - c) / s;

  // Samples in a plane (turned about one axis only) or on a line leave the ellipsoid
  // undetermined along the normal: refused rather than fitted to noise.
  {
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& v : u) cov.noalias() += v * v.transpose();
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov / N).eigenvalues();
    if (ev[0] < kMinSpreadRatio * ev[2])
      return fail(Errc::invalid_data,
                  fmt::format("the samples lie in a plane or on a line (spread {:.2g} of the widest direction): the "
                              "sensor was turned about one axis only; turn it about the other axes too",
                              std::sqrt(std::max(ev[0], 0.0) / ev[2])));
  }
  const auto start = algebraic_start(u);
  if (!start)
    return fail(Errc::invalid_data, "the magnetometer readings fit neither an ellipsoid nor a sphere (turn the sensor)");
  Eigen::VectorXd p(9);
  p << start->M(0, 0), start->M(0, 1), start->M(0, 2), start->M(1, 1), start->M(1, 2), start->M(2, 2), start->o;
  const auto lm = detail::levenberg_marquardt(ellipsoid_residuals(u), p, o.max_iterations, 1e-12);

  MagFreeResult out;
  out.unit = o.field_uT ? "uT" : "normalised";
  out.samples = k.size();
  out.start = start->kind;
  out.iterations = lm.iterations;
  if (lm.failed) return fail(Errc::invalid_data, "the algebraic start is not an ellipsoid");
  const Eigen::Matrix3d Mu = symmetric_from(lm.x.head<6>());
  const Eigen::Vector3d ou = lm.x.tail<3>();
  out.soft_iron = Mu * (F / s);
  out.hard_iron_raw = c + s * ou;
  out.radius_raw = s / std::cbrt(Mu.determinant());
  const double dof = N - 9;
  const double sigma2_u = 2 * lm.cost / dof;
  out.residual_rms_raw = std::sqrt(sigma2_u) * s;
  Eigen::Matrix<double, 9, 1> sd = Eigen::Matrix<double, 9, 1>::Constant(std::nan(""));
  const Eigen::LDLT<Eigen::MatrixXd> jtj(lm.JtJ);
  if (jtj.info() == Eigen::Success) {
    const Eigen::MatrixXd cov = sigma2_u * jtj.solve(Eigen::MatrixXd::Identity(9, 9));
    sd = cov.diagonal().cwiseMax(0.0).cwiseSqrt();
  }
  out.soft_iron_stddev = symmetric_from(sd.head<6>()) * (F / s);
  out.hard_iron_raw_stddev = sd.tail<3>() * s;

  // Calibrated samples, coverage, residual per axis in the unit.
  std::vector<Eigen::Vector3d> x(k.size());
  Eigen::Vector3d ss = Eigen::Vector3d::Zero(), sa = Eigen::Vector3d::Zero();
  for (std::size_t j = 0; j < k.size(); ++j) {
    x[j] = out.soft_iron * (mag[k[j]] - out.hard_iron_raw);
    const Eigen::Vector3d e = x[j] - F * x[j].normalized();
    ss += e.cwiseAbs2();
    sa += e.cwiseAbs();
  }
  out.coverage = sphere_coverage(x);
  if (out.coverage.fraction < o.coverage_warn)
    out.warnings.push_back(fmt::format(
        "the samples cover {:.0f} % of the sphere ({} of {} cells), below {:.0f} %: hard and soft iron are poorly "
        "determined; missing field directions in the sensor's axes: {} (turn the sensor so that these axes point "
        "along the field: north and, in the northern hemisphere, down)",
        100 * out.coverage.fraction, out.coverage.hit, out.coverage.cells, 100 * o.coverage_warn,
        out.coverage.missing.empty() ? std::string("none in particular") : join(out.coverage.missing)));
  if (!lm.converged) out.warnings.push_back(fmt::format("the refinement stopped after {} iterations", lm.iterations));
  if (!o.field_uT && out.radius_raw > 15 && out.radius_raw < 80)
    out.warnings.push_back(fmt::format(
        "the raw field radius is {:.1f}: if the file is in uT, pass the local field strength (--field-ut) for a "
        "calibration in uT",
        out.radius_raw));

  Eigen::Matrix3d M = out.soft_iron;
  std::string frame = "magnetometer (symmetric soft iron: the rotation to the vehicle is not observable without "
                      "accelerometer samples)";
  // Alignment to the accelerometer and the dip.
  if (o.use_accel && !accel.empty()) {
    std::vector<double> norms;
    for (auto i : k)
      if (accel[i].allFinite()) norms.push_back(accel[i].norm());
    double med = 0;
    if (!norms.empty()) {
      std::nth_element(norms.begin(), norms.begin() + static_cast<std::ptrdiff_t>(norms.size() / 2), norms.end());
      med = norms[norms.size() / 2];
    }
    // At most kMaxAlignSamples, evenly spread: 4 unknowns, whose statistical sigma
    // (≈ 0.01° at 10 000 samples) is far below the accelerometer's own errors.
    std::vector<Eigen::Vector3d> up, xh;
    const std::size_t stride = (k.size() + kMaxAlignSamples - 1) / kMaxAlignSamples;
    up.reserve(k.size() / stride + 1);
    xh.reserve(k.size() / stride + 1);
    for (std::size_t j = 0; j < k.size(); j += stride) {
      const Eigen::Vector3d& a = accel[k[j]];
      const double n = a.norm();
      if (!a.allFinite() || !(med > 0) || std::abs(n - med) > 0.05 * med) continue;  // still-ish samples only
      up.push_back(a / n);
      xh.push_back(x[j].normalized());
    }
    if (up.size() < kMinSamples) {
      out.warnings.push_back(fmt::format(
          "only {} accelerometer samples within 5 % of the median |a| (need {}): no alignment estimated", up.size(),
          kMinSamples));
    } else {
      // Linear start: âᵀ·B·x̂ − c = 0 for B = λR, c = −λ·sin δ.
      Eigen::Matrix<double, 10, Eigen::Dynamic> Phi(10, static_cast<Eigen::Index>(up.size()));
      for (std::size_t j = 0; j < up.size(); ++j) {
        const auto col = static_cast<Eigen::Index>(j);
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) Phi(3 * a + b, col) = up[j][a] * xh[j][b];
        Phi(9, col) = -1.0;
      }
      const Eigen::Matrix<double, 10, 10> S = Phi * Phi.transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 10, 10>> eig(S);
      Eigen::Matrix<double, 10, 1> th = eig.eigenvectors().col(0);
      Eigen::Matrix3d B;
      B << th[0], th[1], th[2], th[3], th[4], th[5], th[6], th[7], th[8];
      if (B.determinant() < 0) {
        B = -B;
        th = -th;
      }
      const Eigen::Matrix3d R0 = nearest_rotation(B);
      const double lambda = Eigen::JacobiSVD<Eigen::Matrix3d>(B).singularValues().mean();
      Eigen::VectorXd q = Eigen::VectorXd::Zero(4);
      q[3] = std::clamp(-th[9] / lambda, -1.0, 1.0);  // âᵀRx̂ = c/λ = −sin δ
      // The Jacobian (v × â) is exact at φ = 0 only; away from it it differs from the
      // exact one by an invertible 3×3 factor, which leaves the stationary point the same.
      const detail::LmResult a1 = detail::levenberg_marquardt(dip_residuals(up, xh, R0), q, 50, 1e-12);
      const double ang = a1.x.head<3>().norm();
      out.mag_to_accel =
          (ang > 0 ? Eigen::AngleAxisd(ang, a1.x.head<3>() / ang).toRotationMatrix() : Eigen::Matrix3d::Identity()) *
          R0;
      const double sin_dip = std::clamp(a1.x[3], -1.0, 1.0);
      out.dip_rad = std::asin(sin_dip);
      // Covariance of small angles about the solution and sin δ: JᵀJ at φ = 0 there.
      Eigen::Matrix4d JtJ = Eigen::Matrix4d::Zero();
      for (std::size_t j = 0; j < up.size(); ++j) {
        Eigen::Vector4d g;
        g << (out.mag_to_accel * xh[j]).cross(up[j]), 1.0;
        JtJ.selfadjointView<Eigen::Upper>().rankUpdate(g);
      }
      JtJ = JtJ.selfadjointView<Eigen::Upper>();
      const double sig2 = 2 * a1.cost / (static_cast<double>(up.size()) - 4);
      out.dip_residual_rms_rad = std::sqrt(sig2);
      const Eigen::LDLT<Eigen::Matrix4d> jj(JtJ);
      if (jj.info() == Eigen::Success) {
        const Eigen::Vector4d sdq = (sig2 * jj.solve(Eigen::Matrix4d::Identity())).diagonal().cwiseMax(0.0).cwiseSqrt();
        out.mag_to_accel_stddev_rad = sdq.head<3>();
        out.dip_stddev_rad = sdq[3] / std::max(std::cos(out.dip_rad), 1e-9);
      }
      out.aligned = true;
      M = out.mag_to_accel * out.soft_iron;
      frame = "accelerometer (rotation from the constant angle between gravity and the field)";
      if (out.dip_residual_rms_rad > kMaxDipResidualRad)
        out.warnings.push_back(fmt::format(
            "the angle between gravity and the field varies by {:.2f} deg rms (a still sensor in a homogeneous field: "
            "about 0.1 deg): the accelerometer samples include motion, the field is not homogeneous, or the "
            "magnetometer's axes are mirrored; the rotation and the dip are unreliable",
            out.dip_residual_rms_rad * kRadToDeg));
      // A mirrored magnetometer (det D < 0) fits as well: with P the mirror, the
      // rotation −R·P maps it with the dip's sign reversed and the field reversed.
      if (out.dip_rad < 0)
        out.warnings.push_back(fmt::format(
            "the field points up (dip {:.2f} deg): right in the southern hemisphere; in the northern one the "
            "magnetometer's axes are mirrored (an axis wired the other way round) and the calibrated field is "
            "reversed",
            out.dip_rad * kRadToDeg));
      const Eigen::Vector3d sda = out.mag_to_accel_stddev_rad;
      if (sda.maxCoeff() > 0.5 * kPi / 180)
        out.warnings.push_back(fmt::format(
            "the magnetometer-to-accelerometer rotation is poorly determined (1 sigma up to {:.2f} deg): turn the "
            "sensor about more axes",
            sda.maxCoeff() * 180 / kPi));
    }
  }

  SensorCalibration& cal = out.calibration;
  cal.kind = SensorKind::mag;
  cal.unit = out.unit;
  cal.model = "ellipsoid";
  cal.map.M = M;
  cal.map.b = -M * out.hard_iron_raw;
  cal.samples = k.size();
  cal.residual.rms = (ss / N).cwiseSqrt();
  cal.residual.mean_abs = sa / N;
  nlohmann::ordered_json jsd;
  jsd["soft_iron"] = detail::matrix_json(out.soft_iron_stddev);
  jsd["hard_iron_raw"] = detail::vector_json(out.hard_iron_raw_stddev);
  if (out.aligned) {
    jsd["mag_to_accel_rad"] = detail::vector_json(out.mag_to_accel_stddev_rad);
    jsd["dip_rad"] = out.dip_stddev_rad;
  }
  cal.extra["stddev"] = jsd.dump();
  cal.extra["soft_iron"] = detail::matrix_json(out.soft_iron).dump();
  cal.extra["hard_iron_raw"] = detail::vector_json(out.hard_iron_raw).dump();
  cal.extra["field_norm"] = nlohmann::ordered_json(F).dump();
  cal.extra["frame"] = nlohmann::ordered_json(frame).dump();
  nlohmann::ordered_json jc;
  jc["fraction"] = out.coverage.fraction;
  jc["cells"] = out.coverage.cells;
  jc["missing"] = out.coverage.missing;
  cal.extra["coverage"] = jc.dump();
  if (out.aligned) {
    cal.extra["mag_to_accel"] = detail::matrix_json(out.mag_to_accel).dump();
    cal.extra["field_dip_rad"] = nlohmann::ordered_json(out.dip_rad).dump();
  }
  out.termination = lm.converged ? Termination::converged : Termination::max_iterations;
  out.message = fmt::format("{} start, {} iterations", out.start, out.iterations);
  if (o.log) o.log(out.brief());
  return out;
}

std::string MagFreeResult::brief() const {
  std::string s = fmt::format(
      "magnetometer (free): {} ({} samples, {}); hard iron ({:.3f}, {:.3f}, {:.3f}) raw +- ({:.2g}, {:.2g}, {:.2g}); "
      "residual rms {:.4g} raw; coverage {:.0f} %",
      to_string(termination), samples, message, hard_iron_raw.x(), hard_iron_raw.y(), hard_iron_raw.z(),
      hard_iron_raw_stddev.x(), hard_iron_raw_stddev.y(), hard_iron_raw_stddev.z(), residual_rms_raw,
      100 * coverage.fraction);
  if (aligned) s += fmt::format("; dip {:.2f} +- {:.2f} deg", dip_rad * 180 / kPi, dip_stddev_rad * 180 / kPi);
  return s;
}

std::string MagFreeResult::full() const {
  std::string s = brief() + "\n\n";
  s += fmt::format("comp ({}): calibrated = M·(raw − o), M = R·S (S symmetric soft iron{})\n", unit,
                   aligned ? ", R magnetometer → accelerometer" : ", R = I");
  for (int i = 0; i < 3; ++i)
    s += fmt::format("  S[{}] = {:14.7e} {:14.7e} {:14.7e}  +- {:9.2e} {:9.2e} {:9.2e}   o = {:10.4f} +- {:.3g}\n", i,
                     soft_iron(i, 0), soft_iron(i, 1), soft_iron(i, 2), soft_iron_stddev(i, 0), soft_iron_stddev(i, 1),
                     soft_iron_stddev(i, 2), hard_iron_raw[i], hard_iron_raw_stddev[i]);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> e(soft_iron);
  s += fmt::format("  ellipsoid radius {:.4g} raw (geometric mean), axis ratio {:.4f}; residual rms {:.4g} raw\n",
                   radius_raw, e.eigenvalues().maxCoeff() / e.eigenvalues().minCoeff(), residual_rms_raw);
  s += fmt::format("  coverage {:.0f} % ({} of {} equal-area cells); directions missing: {}\n", 100 * coverage.fraction,
                   coverage.hit, coverage.cells, coverage.missing.empty() ? std::string("none") : join(coverage.missing));
  if (aligned) {
    const Eigen::AngleAxisd aa(mag_to_accel);
    s += fmt::format(
        "  magnetometer → accelerometer: {:.3f} deg about ({:.3f}, {:.3f}, {:.3f}), 1 sigma ({:.3f}, {:.3f}, "
        "{:.3f}) deg; dip {:.3f} +- {:.3f} deg; angle residual rms {:.3f} deg\n",
        aa.angle() * 180 / kPi, aa.axis().x(), aa.axis().y(), aa.axis().z(), mag_to_accel_stddev_rad.x() * 180 / kPi,
        mag_to_accel_stddev_rad.y() * 180 / kPi, mag_to_accel_stddev_rad.z() * 180 / kPi, dip_rad * 180 / kPi,
        dip_stddev_rad * 180 / kPi, dip_residual_rms_rad * 180 / kPi);
  } else {
    s += "  no accelerometer samples: the rotation of the magnetometer against the vehicle is not observable; the "
         "calibration is into the magnetometer's own axes\n";
  }
  return s;
}

}  // namespace imucal
