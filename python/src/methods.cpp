// The other calibration methods: static multi-position (no gimbal), noise (Allan
// deviation), the magnetometer on the gimbal.

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <string>
#include <vector>

#include <imucal/allan.hpp>
#include <imucal/imu_series.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/static_calibration.hpp>

#include "common.hpp"

namespace gimbalcal_py {

namespace {

py::array_t<double> array_of(const std::vector<double>& v) {
  return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
}

std::vector<Eigen::Vector3d> vectors_of(const py::handle& h, const char* what) {
  auto a = py::array_t<double, py::array::forcecast>::ensure(h);
  if (!a || a.ndim() != 2 || a.shape(1) != 3) throw py::value_error(std::string(what) + ": expected an N x 3 array");
  auto r = a.unchecked<2>();
  std::vector<Eigen::Vector3d> out(static_cast<std::size_t>(a.shape(0)));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) out[static_cast<std::size_t>(i)] = {r(i, 0), r(i, 1), r(i, 2)};
  return out;
}

py::array_t<double> array_of(const std::vector<Eigen::Vector3d>& v) {
  py::array_t<double> out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(v.size()), 3});
  auto w = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < v.size(); ++i)
    for (int j = 0; j < 3; ++j) w(static_cast<py::ssize_t>(i), j) = v[i][j];
  return out;
}

const Setters<imucal::AllanOptions>& allan_setters() {
  static const Setters<imucal::AllanOptions> s = {
      {"points_per_decade", [](auto& o, py::handle v) { o.points_per_decade = py::cast<int>(v); }},
      {"max_tau_fraction", [](auto& o, py::handle v) { o.max_tau_fraction = py::cast<double>(v); }},
      {"fit_quantisation", [](auto& o, py::handle v) { o.fit_quantisation = py::cast<bool>(v); }},
  };
  return s;
}

}  // namespace

void bind_methods(py::module_& m) {
  // ------------------------------------------------------------------ static
  py::class_<imucal::StaticCalibrationSummary>(m, "StaticCalibrationSummary")
      .def_property_readonly(
          "termination",
          [](const imucal::StaticCalibrationSummary& s) { return std::string(imucal::to_string(s.termination)); })
      .def_readonly("message", &imucal::StaticCalibrationSummary::message)
      .def_readonly("warnings", &imucal::StaticCalibrationSummary::warnings)
      .def_property_readonly("usable", &imucal::StaticCalibrationSummary::usable)
      .def_readonly("samples", &imucal::StaticCalibrationSummary::samples)
      .def_readonly("rate_hz", &imucal::StaticCalibrationSummary::rate_hz)
      .def_readonly("init_rest_s", &imucal::StaticCalibrationSummary::init_rest_s)
      .def_readonly("threshold_factor", &imucal::StaticCalibrationSummary::threshold_factor)
      .def_property_readonly("poses", [](const imucal::StaticCalibrationSummary& s) { return s.poses.size(); })
      .def_readonly("accel_rms_m_s2", &imucal::StaticCalibrationSummary::accel_rms_m_s2)
      .def_readonly("gyro_fitted", &imucal::StaticCalibrationSummary::gyro_fitted)
      .def_readonly("gyro_rms_rad", &imucal::StaticCalibrationSummary::gyro_rms_rad)
      .def_readonly("options_used", &imucal::StaticCalibrationSummary::options_used)
      .def("brief", &imucal::StaticCalibrationSummary::brief)
      .def("full", &imucal::StaticCalibrationSummary::full);

  static const Setters<imucal::StaticCalibrationOptions> st = {
      {"gravity_m_s2", [](auto& o, py::handle v) { o.gravity_m_s2 = py::cast<double>(v); }},
      {"detector",
       [](auto& o, py::handle v) {
         static const Setters<imucal::StaticDetectorOptions> d = {
             {"window_s", [](auto& x, py::handle w) { x.window_s = py::cast<double>(w); }},
             {"init_rest_s", [](auto& x, py::handle w) { x.init_rest_s = py::cast<double>(w); }},
             {"threshold_factors",
              [](auto& x, py::handle w) { x.threshold_factors = py::cast<std::vector<double>>(w); }},
             {"min_pose_s", [](auto& x, py::handle w) { x.min_pose_s = py::cast<double>(w); }},
         };
         apply_options(o.detector, d, v, "detector");
       }},
      {"gyro_bias",
       [](auto& o, py::handle v) {
         const auto t = py::cast<std::string>(v);
         const auto p = imucal::parse_gyro_bias(t);
         if (!p) throw py::value_error("gyro_bias must be initial_rest or estimate, got '" + t + "'");
         o.gyro_bias = *p;
       }},
      {"min_poses", [](auto& o, py::handle v) { o.min_poses = py::cast<std::size_t>(v); }},
      {"samples_per_pose", [](auto& o, py::handle v) { o.samples_per_pose = py::cast<std::size_t>(v); }},
      {"fit_gyro", [](auto& o, py::handle v) { o.fit_gyro = py::cast<bool>(v); }},
      {"gyro_scale_guess", [](auto& o, py::handle v) { o.gyro_scale_guess = py::cast<double>(v); }},
      {"accel_name", [](auto& o, py::handle v) { o.accel_name = py::cast<std::string>(v); }},
      {"gyro_name", [](auto& o, py::handle v) { o.gyro_name = py::cast<std::string>(v); }},
      {"max_iterations", [](auto& o, py::handle v) { o.max_iterations = py::cast<int>(v); }},
  };
  m.def(
      "_static_calibration",
      [](const std::vector<double>& t_s, py::handle accel, py::handle gyro, py::kwargs kw) {
        imucal::StaticCalibrationOptions o;
        apply_options(o, st, kw, "static_calibration");
        check_valid(o.validate());
        imucal::ImuSeries series;
        series.t_s = t_s;
        series.accel_counts = vectors_of(accel, "accel");
        if (!gyro.is_none()) series.gyro_counts = vectors_of(gyro, "gyro");
        if (series.accel_counts.size() != t_s.size() || (!gyro.is_none() && series.gyro_counts.size() != t_s.size()))
          throw py::value_error("t_s, accel and gyro must have the same number of samples");
        imucal::Result<imucal::StaticCalibrationResult> r;
        {
          py::gil_scoped_release unlocked;
          r = imucal::calibrate_static(series, o);
        }
        auto res = unwrap(std::move(r));
        py::object summary = py::cast(std::move(res.summary));
        py::object cal = py::cast(std::move(res.calibration));
        cal.attr("summary") = summary;
        return cal;
      },
      py::arg("t_s"), py::arg("accel"), py::arg("gyro"));
  auto series_tuple = [](imucal::ImuSeries&& s) {
    return py::make_tuple(array_of(s.t_s), array_of(s.accel_counts),
                          s.gyro_counts.empty() ? py::object(py::none()) : py::object(array_of(s.gyro_counts)));
  };
  m.def(
      "_read_imu_table",
      [series_tuple](const std::string& path, py::object columns, double time_scale_s) {
        imucal::TableColumns c;
        c.time_scale_s = time_scale_s;
        if (!columns.is_none()) {
          const auto v = py::cast<std::vector<int>>(columns);
          if (v.size() != 4 && v.size() != 7)
            throw py::value_error("columns: expected t,x,y,z[,x,y,z] (4 or 7 indices)");
          c.time = v[0];
          for (int i = 0; i < 3; ++i) c.accel[i] = v[1 + i];
          for (int i = 0; i < 3; ++i) c.gyro[i] = v.size() == 7 ? v[4 + i] : -1;
        }
        check_valid(c.validate());
        return series_tuple(unwrap(imucal::read_imu_table(path, c)));
      },
      py::arg("path"), py::arg("columns") = py::none(), py::arg("time_scale_s") = 1.0);
  m.def(
      "_imu_series_from_log",
      [series_tuple](py::handle log, const std::string& accel, const std::string& gyro) {
        return series_tuple(unwrap(imucal::imu_series_from_log(native_log(log), accel, gyro)));
      },
      py::arg("log"), py::arg("accel"), py::arg("gyro"));

  // ------------------------------------------------------------------ noise
  py::class_<imucal::AllanCurve>(m, "AllanCurve", "Overlapping Allan deviation at log-spaced tau")
      .def_property_readonly(
          "tau_s", [](const imucal::AllanCurve& c) { return array_of(c.tau_s); }, "tau, s")
      .def_property_readonly(
          "adev", [](const imucal::AllanCurve& c) { return array_of(c.adev); }, "Allan deviation, in the samples' unit")
      .def_property_readonly(
          "rel_err", [](const imucal::AllanCurve& c) { return array_of(c.rel_err); }, "1-sigma relative error of adev");
  py::class_<imucal::NoiseTerm>(m, "NoiseTerm", "A fitted term with its 95 % interval")
      .def_readonly("value", &imucal::NoiseTerm::value)
      .def_readonly("ci95_low", &imucal::NoiseTerm::ci95_low)
      .def_readonly("ci95_high", &imucal::NoiseTerm::ci95_high)
      .def("__repr__", [](const imucal::NoiseTerm& t) {
        return "NoiseTerm(" + std::to_string(t.value) + ", 95% [" + std::to_string(t.ci95_low) + ", " +
               std::to_string(t.ci95_high) + "])";
      });
  py::class_<imucal::NoiseTerms>(m, "NoiseTerms")
      .def_readonly("quantisation", &imucal::NoiseTerms::quantisation, "Q, unit*s")
      .def_readonly("white", &imucal::NoiseTerms::white, "N, unit/sqrt(Hz)")
      .def_readonly("bias_instability", &imucal::NoiseTerms::bias_instability, "B, unit")
      .def_readonly("random_walk", &imucal::NoiseTerms::random_walk, "K, unit/sqrt(s)")
      .def_readonly("fit_rms_rel", &imucal::NoiseTerms::fit_rms_rel)
      .def("adev", &imucal::NoiseTerms::adev, py::arg("tau_s"), "ADEV of the fitted model at tau");
  py::class_<imucal::AxisNoise>(m, "AxisNoise")
      .def_readonly("curve", &imucal::AxisNoise::curve)
      .def_readonly("terms", &imucal::AxisNoise::terms)
      .def_readonly("mean", &imucal::AxisNoise::mean, "the static mean (bias), unit");
  py::class_<imucal::NoiseCharacterisation>(m, "NoiseCharacterisation")
      .def_readwrite("sensor", &imucal::NoiseCharacterisation::sensor)
      .def_readwrite("unit", &imucal::NoiseCharacterisation::unit)
      .def_readonly("rate_hz", &imucal::NoiseCharacterisation::rate_hz)
      .def_readonly("duration_s", &imucal::NoiseCharacterisation::duration_s)
      .def_readonly("samples", &imucal::NoiseCharacterisation::samples)
      .def_readonly("axes", &imucal::NoiseCharacterisation::axes)
      .def("json", &imucal::NoiseCharacterisation::json, py::arg("with_curves") = true,
           "the calibration file's `noise` entry (JSON text)")
      .def("brief", &imucal::NoiseCharacterisation::brief)
      .def("full", &imucal::NoiseCharacterisation::full);
  m.def(
      "allan_deviation",
      [](const std::vector<double>& samples, double rate_hz, py::kwargs kw) {
        imucal::AllanOptions o;
        apply_options(o, allan_setters(), kw, "allan_deviation");
        check_valid(o.validate());
        py::gil_scoped_release unlocked;
        return imucal::allan_deviation(samples, rate_hz, o);
      },
      py::arg("samples"), py::arg("rate_hz"),
      "Overlapping Allan deviation of evenly spaced samples at rate_hz (Hz) at log-spaced tau; options "
      "points_per_decade (10), max_tau_fraction (0.1), fit_quantisation (True).");
  m.def(
      "fit_noise_terms",
      [](const imucal::AllanCurve& c, py::kwargs kw) {
        imucal::AllanOptions o;
        apply_options(o, allan_setters(), kw, "fit_noise_terms");
        check_valid(o.validate());
        return imucal::fit_noise_terms(c, o);
      },
      py::arg("curve"),
      "Q (unit*s), N (unit/sqrt(Hz)), B (unit), K (unit/sqrt(s)) fitted to an AllanCurve, with 95 % intervals.");
  m.def(
      "noise",
      [](py::handle samples, double rate_hz, const std::string& sensor, const std::string& unit, py::kwargs kw) {
        imucal::AllanOptions o;
        apply_options(o, allan_setters(), kw, "noise");
        check_valid(o.validate());
        const auto v = vectors_of(samples, "samples");
        imucal::NoiseCharacterisation n;
        {
          py::gil_scoped_release unlocked;
          n = imucal::characterise_noise(v, rate_hz, o);
        }
        n.sensor = sensor;
        n.unit = unit;
        return n;
      },
      py::arg("samples"), py::arg("rate_hz"), py::arg("sensor") = "", py::arg("unit") = "counts");
  m.def(
      "synthetic_noise",
      [](double white, double bias_instability, double random_walk, double bias, double rate_hz, std::size_t n,
         std::uint64_t seed) {
        return array_of(imucal::synthetic_noise({white, bias_instability, random_walk, bias}, rate_hz, n, seed));
      },
      py::kw_only(), py::arg("white") = 0.0, py::arg("bias_instability") = 0.0, py::arg("random_walk") = 0.0,
      py::arg("bias") = 0.0, py::arg("rate_hz"), py::arg("n"), py::arg("seed") = 1,
      "n samples at rate_hz of static noise with white density `white` (unit/sqrt(Hz)), bias instability "
      "(unit), bias random walk (unit/sqrt(s)) and a constant bias: for tests and examples.");

  // ------------------------------------------------------------------ magnetometer
  py::class_<imucal::MagFitSummary>(m, "MagFitSummary")
      .def_property_readonly(
          "termination", [](const imucal::MagFitSummary& s) { return std::string(imucal::to_string(s.termination)); })
      .def_readonly("message", &imucal::MagFitSummary::message)
      .def_readonly("warnings", &imucal::MagFitSummary::warnings)
      .def_property_readonly("usable", &imucal::MagFitSummary::usable)
      .def_readonly("samples", &imucal::MagFitSummary::samples)
      .def_readonly("field_base", &imucal::MagFitSummary::field_base, "m_W in the result's unit")
      .def_readonly("field_base_stddev", &imucal::MagFitSummary::field_base_stddev)
      .def_readonly("field_dip_rad", &imucal::MagFitSummary::field_dip_rad)
      .def_readonly("field_heading_rad", &imucal::MagFitSummary::field_heading_rad)
      .def_readonly("residual_rms", &imucal::MagFitSummary::residual_rms)
      .def_readonly("observability", &imucal::MagFitSummary::observability)
      .def_readonly("unit", &imucal::MagFitSummary::unit)
      .def("brief", &imucal::MagFitSummary::brief)
      .def("full", &imucal::MagFitSummary::full);
  py::class_<imucal::MagFitResult>(m, "MagFitResult")
      .def_readonly("calibration", &imucal::MagFitResult::calibration, "the SensorCalibration (kind mag)")
      .def_readonly("field_base", &imucal::MagFitResult::field_base, "m_W in the base frame W")
      .def_readonly("summary", &imucal::MagFitResult::summary);
  static const Setters<imucal::MagFitOptions> mag = {
      {"sensor", [](auto& o, py::handle v) { o.sensor = py::cast<std::string>(v); }},
      {"field_uT", [](auto& o, py::handle v) { o.field_uT = py::cast<std::optional<double>>(v); }},
      {"right_handed", [](auto& o, py::handle v) { o.right_handed = py::cast<bool>(v); }},
      {"reference", [](auto& o, py::handle v) { reference_options(o.reference, v); }},
      {"drop_repeated_imu_samples", [](auto& o, py::handle v) { o.drop_repeated_imu_samples = py::cast<bool>(v); }},
      {"exclude_saturated", [](auto& o, py::handle v) { o.exclude_saturated = py::cast<bool>(v); }},
      {"trim_start_s", [](auto& o, py::handle v) { o.trim_start_s = py::cast<double>(v); }},
      {"trim_end_s", [](auto& o, py::handle v) { o.trim_end_s = py::cast<double>(v); }},
  };
  m.def(
      "fit_magnetometer",
      [](py::handle log, py::kwargs kw) {
        imucal::MagFitOptions o;
        apply_options(o, mag, kw, "fit_magnetometer");
        check_valid(o.validate());
        const auto native = native_log(log);
        imucal::Result<imucal::MagFitResult> r;
        {
          py::gil_scoped_release unlocked;
          r = imucal::fit_magnetometer(native, o);
        }
        return unwrap(std::move(r));
      },
      py::arg("log"));
}

}  // namespace gimbalcal_py
