// The fit's optional sensor terms: layout, regressors, sums, temperatures, report.

#include "terms.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>

#include <imucal/kinematics.hpp>

#include "engine.hpp"

namespace imucal::detail {

namespace {

// A term whose 1σ exceeds these is reported as poorly determined.
constexpr double kMaxGsensStd = 5e-4;           // rad/s per m/s² (0.28 °/s/g)
constexpr double kMaxSizeEffectStd = 1e-2;      // m
constexpr double kMaxGyroOffsetDrift = 1e-2;    // rad/s over the half range
constexpr double kMaxAccelOffsetDrift = 0.1;    // m/s²
constexpr double kMaxScaleDrift = 1e-2;         // relative, over the half range
constexpr double kMinTemperatureStd = 0.2;      // °C: below, a temperature model cannot be fitted
constexpr double kMinTemperatureSpan = 2.0;     // °C: below, its coefficients are reported unidentified
constexpr char kAxis[] = {'x', 'y', 'z'};

}  // namespace

void TermAcc::reset(int ne) {
  H.setZero(ne, ne);
  S.setZero(6, ne);
  for (auto& z : Z) z.setZero(4, ne);
  r.setZero(ne);
}

void TermAcc::add(int i, const TermRows& t, double w, const Eigen::Vector4d& z, const double* sv, int ns, double rhs) {
  const int n = t.n[i];
  const int* idx = t.idx[i];
  const double* v = t.v[i];
  for (int a = 0; a < n; ++a) {
    const double wa = w * v[a];
    const int ia = idx[a];
    r[ia] += wa * rhs;
    for (int b = 0; b < n; ++b) H(ia, idx[b]) += wa * v[b];
    Z[i].col(ia) += wa * z;
    for (int q = 0; q < ns; ++q) S(q, ia) += wa * sv[q];
  }
}

void TermAcc::scatter(const TermBlock& tb, int m0, const int* sidx, int ns, Eigen::MatrixXd& N,
                      Eigen::VectorXd& R) const {
  const int xe = tb.xe, ne = tb.ne;
  N.block(xe, xe, ne, ne) += H;
  R.segment(xe, ne) += r;
  for (int i = 0; i < 3; ++i) {
    const int m[4] = {m0 + 3 * i, m0 + 3 * i + 1, m0 + 3 * i + 2, m0 + 9 + i};
    for (int q = 0; q < 4; ++q)
      for (int a = 0; a < ne; ++a) {
        N(m[q], xe + a) += Z[i](q, a);
        N(xe + a, m[q]) += Z[i](q, a);
      }
  }
  for (int q = 0; q < ns; ++q) {
    if (sidx[q] < 0) continue;
    for (int a = 0; a < ne; ++a) {
      N(sidx[q], xe + a) += S(q, a);
      N(xe + a, sidx[q]) += S(q, a);
    }
  }
}

void configure_terms(TermBlock& tb, const std::string& name, bool accel, std::size_t sensor,
                     const std::vector<LogSamples>& logs, const TermOptions& o) {
  tb = TermBlock{};
  int n = 0;
  if (!accel && o.gyro_g_sensitivity) tb.eg = n, n += 9, tb.g_position = o.g_sensitivity_position_m;
  if (accel && o.size_effect) tb.es = n, n += 6;
  if (o.temperature) {
    tb.et = n;
    tb.temp_degree = o.temperature_degree;
    tb.temp_matrix = o.temperature_matrix;
    tb.temp_column = o.temperature_column.empty() ? std::string(default_temperature_column(name)) : o.temperature_column;
    n += tb.temp_degree * tb.per_degree();
    double sum = 0, sq = 0, count = 0;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& ls : logs) {
      if (sensor >= ls.temperature_c.size()) continue;
      for (std::size_t j = 0; j < ls.k.size(); ++j) {
        const double t = ls.temperature_c[sensor][j];
        if (!std::isfinite(ls.y[sensor][j][0]) || !std::isfinite(t)) continue;
        sum += t, sq += t * t, count += 1;
        lo = std::min(lo, t), hi = std::max(hi, t);
      }
    }
    const double mean = count > 0 ? sum / count : 0.0;
    tb.temp_ref_c = std::isnan(o.temperature_reference_c) ? std::round(mean * 10.0) / 10.0 : o.temperature_reference_c;
    tb.temp_min_c = lo, tb.temp_max_c = hi;
    tb.temp_std_c = count > 1 ? std::sqrt(std::max(sq / count - mean * mean, 0.0)) : 0.0;
  }
  tb.ne = n;
  tb.p.setZero(n);
}

void term_rows(const TermBlock& tb, bool /*accel*/, const ReferenceAt& ref, const Eigen::Vector3d& y, double temp_c,
               TermRows& out) {
  out.n[0] = out.n[1] = out.n[2] = 0;
  out.value.setZero();
  out.d_tau.setZero();
  const Eigen::VectorXd& p = tb.p;
  const auto push = [&](int i, int local, double v) {
    out.idx[i][out.n[i]] = local;
    out.v[i][out.n[i]++] = v;
    out.value[i] += v * p[local];
  };
  if (tb.eg >= 0) {
    // ω = M·y + b + G·f: f the reference specific force at the chosen point.
    const Eigen::Vector3d f = ref.K * tb.g_position + ref.g_up;
    const Eigen::Vector3d df = specific_force_rate(ref, tb.g_position);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) push(i, tb.eg + 3 * i + j, f[j]);
      out.d_tau[i] += p.segment<3>(tb.eg + 3 * i).dot(df);
    }
  }
  if (tb.es >= 0) {
    // Axis i (y, z) senses the specific force at r + δ_i: e_i gains −(K·δ_i)_i.
    for (int i = 1; i < 3; ++i) {
      const int o = tb.es + 3 * (i - 1);
      for (int j = 0; j < 3; ++j) push(i, o + j, -ref.K(i, j));
      const Eigen::Vector3d d = p.segment<3>(o);
      out.d_tau[i] -= (specific_force_rate(ref, d) - ref.d_g_up)[i];
    }
  }
  if (tb.et >= 0) {
    const double dt = temp_c - tb.temp_ref_c;
    double pw = 1.0;
    const int nm = tb.temp_matrix ? 9 : 3;
    for (int d = 0; d < tb.temp_degree; ++d) {
      pw *= dt;
      const int base = tb.et + d * tb.per_degree();
      for (int i = 0; i < 3; ++i) {
        if (tb.temp_matrix)
          for (int j = 0; j < 3; ++j) push(i, base + 3 * i + j, pw * y[j]);
        else
          push(i, base + i, pw * y[i]);
        push(i, base + nm + i, pw);
      }
    }
  }
}

Result<std::vector<double>> smoothed_temperature(const RunLog& log, const Motion& m, const std::string& column,
                                                 double smoothing_s) {
  const auto* col = log.find(column);
  if (!col) return fail(Errc::invalid_data, "the log has no temperature column '" + column + "'");
  const std::size_t n = m.size();
  std::vector<double> raw(n), out(n, std::numeric_limits<double>::quiet_NaN());
  for (std::size_t k = 0; k < n; ++k) raw[k] = (*col)[m.row[k]];
  // Centred moving average by two pointers over the rows' times.
  const double half = 0.5 * smoothing_s;
  std::size_t lo = 0, hi = 0;
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t k = 0; k < n; ++k) {
    while (hi < n && m.t_s[hi] <= m.t_s[k] + half) {
      if (std::isfinite(raw[hi])) sum += raw[hi], ++count;
      ++hi;
    }
    while (lo < hi && m.t_s[lo] < m.t_s[k] - half) {
      if (std::isfinite(raw[lo])) sum -= raw[lo], --count;
      ++lo;
    }
    if (count) out[k] = sum / static_cast<double>(count);
  }
  return out;
}

Result<void> attach_temperatures(const RunLog& log, LogSamples& ls, const std::vector<std::string>& sensors,
                                 const TermOptions& o) {
  ls.temperature_c.assign(sensors.size(), {});
  for (std::size_t s = 0; s < sensors.size(); ++s) {
    const std::string column =
        o.temperature_column.empty() ? std::string(default_temperature_column(sensors[s])) : o.temperature_column;
    auto t = smoothed_temperature(log, ls.motion, column, o.temperature_smoothing_s);
    if (!t) return std::unexpected(t.error());
    auto& out = ls.temperature_c[s];
    out.resize(ls.k.size());
    for (std::size_t j = 0; j < ls.k.size(); ++j) {
      out[j] = (*t)[ls.k[j]];
      if (!std::isfinite(out[j]) && std::isfinite(ls.y[s][j][0])) {
        ls.y[s][j].setConstant(std::numeric_limits<double>::quiet_NaN());
        --ls.count[s];
      }
    }
  }
  return {};
}

Result<void> check_temperature_spread(const std::vector<LogSamples>& logs, const std::vector<std::string>& sensors,
                                      const TermOptions& o) {
  for (std::size_t s = 0; s < sensors.size(); ++s) {
    TermBlock tb;
    configure_terms(tb, sensors[s], false, s, logs, o);
    if (!(tb.temp_std_c >= kMinTemperatureStd))
      return fail(Errc::invalid_data,
                  fmt::format("{}: its temperature varies by only {:.2f} degC (std): a temperature model needs logs "
                              "recorded at several temperatures",
                              sensors[s], tb.temp_std_c));
  }
  return {};
}

void report_terms(const Block& b, const RunOutput& ro, const AffineModel& map, SensorTerms& terms,
                  SensorTerms& sd, std::vector<std::string>& unidentified, std::vector<std::string>& warnings) {
  const TermBlock& tb = b.terms;
  if (tb.ne == 0) return;
  const bool have_cov = ro.cov_x.size() > 0;
  const auto sdx = [&](int local) {
    return have_cov ? std::sqrt(std::max(ro.cov_x(tb.xe + local, tb.xe + local), 0.0)) : 0.0;
  };
  const auto mark = [&](const std::string& name, std::string warning) {
    if (std::find(unidentified.begin(), unidentified.end(), name) != unidentified.end()) return;
    unidentified.push_back(name);
    warnings.push_back(std::move(warning));
  };
  const Eigen::VectorXd& p = tb.p;
  if (tb.eg >= 0) {
    Eigen::Matrix3d G, Gs;
    for (int i = 0; i < 9; ++i) G(i / 3, i % 3) = p[tb.eg + i], Gs(i / 3, i % 3) = sdx(tb.eg + i);
    terms.g_sensitivity = G;
    terms.g_sensitivity_position_m = tb.g_position;
    sd.g_sensitivity = Gs;
    if (have_cov && Gs.maxCoeff() > kMaxGsensStd)
      mark("g_sensitivity", fmt::format("{}: g-sensitivity poorly determined (1 sigma up to {:.3f} deg/s/g)", b.name,
                                        Gs.maxCoeff() * kRadToDeg * kStandardGravity));
  }
  if (tb.es >= 0) {
    Eigen::Matrix3d D = Eigen::Matrix3d::Zero(), Ds = Eigen::Matrix3d::Zero();
    for (int i = 1; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        D(i, j) = p[tb.es + 3 * (i - 1) + j];
        Ds(i, j) = sdx(tb.es + 3 * (i - 1) + j);
      }
    terms.size_effect_m = D;
    sd.size_effect_m = Ds;
    for (int i = 1; i < 3; ++i)
      if (have_cov && Ds.row(i).maxCoeff() > kMaxSizeEffectStd)
        mark(fmt::format("size_effect_{}", kAxis[i]),
             fmt::format("{}: size effect of axis {} poorly determined (1 sigma up to {:.1f} mm)", b.name, kAxis[i],
                         Ds.row(i).maxCoeff() * 1e3));
  }
  if (tb.et >= 0) {
    TemperatureModel t, ts;
    t.column = ts.column = tb.temp_column;
    t.reference_c = ts.reference_c = tb.temp_ref_c;
    t.min_c = ts.min_c = tb.temp_min_c;
    t.max_c = ts.max_c = tb.temp_max_c;
    t.full_matrix = ts.full_matrix = tb.temp_matrix;
    const int nm = tb.temp_matrix ? 9 : 3;
    for (int d = 0; d < tb.temp_degree; ++d) {
      const int base = tb.et + d * tb.per_degree();
      Eigen::Matrix3d M = Eigen::Matrix3d::Zero(), Ms = Eigen::Matrix3d::Zero();
      Eigen::Vector3d o, os;
      for (int i = 0; i < 3; ++i) {
        if (tb.temp_matrix)
          for (int j = 0; j < 3; ++j) M(i, j) = p[base + 3 * i + j], Ms(i, j) = sdx(base + 3 * i + j);
        else
          M(i, i) = p[base + i], Ms(i, i) = sdx(base + i);
        o[i] = p[base + nm + i];
        os[i] = sdx(base + nm + i);
      }
      t.matrix.push_back(M), ts.matrix.push_back(Ms);
      t.offset.push_back(o), ts.offset.push_back(os);
    }
    const double span = tb.temp_max_c - tb.temp_min_c;
    if (span < kMinTemperatureSpan) {
      mark("temperature", fmt::format("{}: temperature coefficients not determined: the temperature spans only "
                                      "{:.1f} degC; record logs at several temperatures",
                                      b.name, span));
    } else if (have_cov) {
      // The drift a 1σ coefficient error makes over half the fitted range.
      const double half = 0.5 * span;
      const double max_off = b.accel ? kMaxAccelOffsetDrift : kMaxGyroOffsetDrift;
      for (int i = 0; i < 3; ++i) {
        double off = 0, scale = 0, h = 1;
        for (int d = 0; d < tb.temp_degree; ++d) {
          h *= half;
          off += ts.offset[d][i] * h;
          scale += ts.matrix[d].row(i).norm() * h / std::max(map.M.row(i).norm(), 1e-300);
        }
        if (off > max_off)
          mark(fmt::format("temperature_offset_{}", kAxis[i]),
               fmt::format("{}: temperature coefficient of the offset of axis {} poorly determined", b.name, kAxis[i]));
        if (scale > kMaxScaleDrift)
          mark(fmt::format("temperature_scale_{}", kAxis[i]),
               fmt::format("{}: temperature coefficient of the scale of axis {} poorly determined", b.name, kAxis[i]));
      }
    }
    terms.temperature = std::move(t);
    sd.temperature = std::move(ts);
  }
}

std::string terms_table(const FitSummary& sum) {
  std::string s;
  for (const auto& [name, r] : sum.sensors) {
    const SensorTerms& t = r.terms;
    const SensorTerms& sd = r.terms_stddev;
    const auto unid = [&](const std::string& p) {
      return std::find(r.unidentified.begin(), r.unidentified.end(), p) != r.unidentified.end();
    };
    if (t.g_sensitivity) {
      // In deg/s per g with the datasheet's sign: S = −G is what the gyro reads too much
      // per g (reading = true + S·f). The JSON's g_sensitivity is the correction G.
      const double k = -kRadToDeg * kStandardGravity;
      s += fmt::format(
          "{} g-sensitivity S [deg/s/g] +-1 sigma, datasheet sign: reading = true + S*f, f at ({:+.1f}, "
          "{:+.1f}, {:+.1f}) mm (JSON g_sensitivity is the correction G = -S){}\n",
          name, t.g_sensitivity_position_m[0] * 1e3, t.g_sensitivity_position_m[1] * 1e3,
          t.g_sensitivity_position_m[2] * 1e3, unid("g_sensitivity") ? ": unidentified" : "");
      for (int i = 0; i < 3; ++i)
        s += fmt::format("  {}: {:+.4f}±{:.4f}  {:+.4f}±{:.4f}  {:+.4f}±{:.4f}\n", kAxis[i],
                         (*t.g_sensitivity)(i, 0) * k, (*sd.g_sensitivity)(i, 0) * -k, (*t.g_sensitivity)(i, 1) * k,
                         (*sd.g_sensitivity)(i, 1) * -k, (*t.g_sensitivity)(i, 2) * k, (*sd.g_sensitivity)(i, 2) * -k);
    }
    if (t.size_effect_m) {
      s += fmt::format("{} size effect: axis position relative to the x axis [mm] +-1 sigma\n", name);
      for (int i = 1; i < 3; ++i) {
        const bool bad = unid(fmt::format("size_effect_{}", kAxis[i]));
        s += fmt::format("  {}: {}\n", kAxis[i],
                         bad ? std::string("unidentified")
                             : fmt::format("{:+.2f}±{:.2f}  {:+.2f}±{:.2f}  {:+.2f}±{:.2f}",
                                           (*t.size_effect_m)(i, 0) * 1e3, (*sd.size_effect_m)(i, 0) * 1e3,
                                           (*t.size_effect_m)(i, 1) * 1e3, (*sd.size_effect_m)(i, 1) * 1e3,
                                           (*t.size_effect_m)(i, 2) * 1e3, (*sd.size_effect_m)(i, 2) * 1e3));
      }
    }
    if (t.temperature) {
      const TemperatureModel& tm = *t.temperature;
      const TemperatureModel& ts = *sd.temperature;
      const auto cal = sum.calibration.sensors.find(name);
      const Eigen::Matrix3d M = cal != sum.calibration.sensors.end() ? cal->second.map.M : Eigen::Matrix3d::Identity();
      s += fmt::format("{} temperature ({}, T_ref {:.1f} degC, fitted {:.1f} to {:.1f} degC, {}){}\n", name, tm.column,
                       tm.reference_c, tm.min_c, tm.max_c, tm.full_matrix ? "whole matrix" : "scales",
                       unid("temperature") ? ": unidentified" : "");
      for (int d = 0; d < tm.degree(); ++d)
        for (int i = 0; i < 3; ++i) {
          // Scale as the relative change of the row (ppm/°C^d), offset in SI/°C^d.
          const double row = std::max(M.row(i).norm(), 1e-300);
          const double sc = tm.matrix[d].row(i).dot(M.row(i)) / (row * row) * 1e6;
          const double sc_sd = ts.matrix[d].row(i).norm() / row * 1e6;
          s += fmt::format("  dT^{} {}: scale {:+.1f}±{:.1f} ppm/degC^{}, offset {:+.4e}±{:.1e} {}/degC^{}\n", d + 1,
                           kAxis[i], sc, sc_sd, d + 1, tm.offset[d][i], ts.offset[d][i],
                           cal != sum.calibration.sensors.end() ? cal->second.unit : "", d + 1);
        }
    }
  }
  return s;
}

}  // namespace imucal::detail
