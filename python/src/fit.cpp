// The gimbal fit (imucal::fit_calibration, as imucal-fit runs it) and the synthetic generator.

#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <imucal/fit.hpp>
#include <imucal/mag_fit.hpp>
#include <imucal/synthetic.hpp>
#include <imucal/time_base.hpp>

#include "common.hpp"

namespace gimbalcal_py {

namespace {

using imucal::FitOptions;

template <class T>
auto field(T FitOptions::*member) {
  return [member](FitOptions& o, py::handle v) { o.*member = py::cast<T>(v); };
}

const Setters<FitOptions>& fit_setters() {
  static const Setters<FitOptions> s = {
      {"sensors", field(&FitOptions::sensors)},
      {"model",
       [](FitOptions& o, py::handle v) {
         const auto t = py::cast<std::string>(v);
         const auto p = imucal::parse_fit_model(t);
         if (!p) throw py::value_error("model must be affine, seed1, seed2 or best, got '" + t + "'");
         o.model = *p;
       }},
      {"gravity_m_s2", field(&FitOptions::gravity_m_s2)},
      {"fit_base_tilt", field(&FitOptions::fit_base_tilt)},
      {"fit_time_offset", field(&FitOptions::fit_time_offset)},
      {"time_offset_s", field(&FitOptions::time_offset_s)},
      {"time_offset_bound_s", field(&FitOptions::time_offset_bound_s)},
      {"loss",
       [](FitOptions& o, py::handle v) {
         const auto t = py::cast<std::string>(v);
         const auto p = imucal::parse_robust_loss(t);
         if (!p) throw py::value_error("loss must be none, huber or cauchy, got '" + t + "'");
         o.loss = *p;
       }},
      {"loss_scale", field(&FitOptions::loss_scale)},
      {"reference", [](FitOptions& o, py::handle v) { reference_options(o.reference, v); }},
      {"drop_repeated_imu_samples", field(&FitOptions::drop_repeated_imu_samples)},
      {"exclude_saturated", field(&FitOptions::exclude_saturated)},
      {"trim_start_s", field(&FitOptions::trim_start_s)},
      {"trim_end_s", field(&FitOptions::trim_end_s)},
      {"settle_s", field(&FitOptions::settle_s)},
      {"matched_filter", field(&FitOptions::matched_filter)},
      {"compute_stddev", field(&FitOptions::compute_stddev)},
      {"correlation_block_s", field(&FitOptions::correlation_block_s)},
      {"max_iterations", field(&FitOptions::max_iterations)},
      {"encoder_harmonics",
       [](FitOptions& o, py::handle v) {
         if (py::isinstance<py::str>(v) && py::cast<std::string>(v) == "auto")
           o.encoder_harmonics = FitOptions::kAutoEncoderHarmonics;
         else
           o.encoder_harmonics = py::cast<int>(v);
       }},
      {"fit_magnetometer", field(&FitOptions::fit_magnetometer)},
      {"field_uT", field(&FitOptions::field_uT)},
      {"mag_right_handed", field(&FitOptions::mag_right_handed)},
      {"terms",
       [](FitOptions& o, py::handle v) {
         using imucal::TermOptions;
         static const Setters<TermOptions> t = {
             {"gyro_g_sensitivity", [](auto& x, py::handle w) { x.gyro_g_sensitivity = py::cast<bool>(w); }},
             {"g_sensitivity_position_m",
              [](auto& x, py::handle w) { x.g_sensitivity_position_m = py::cast<Eigen::Vector3d>(w); }},
             {"size_effect", [](auto& x, py::handle w) { x.size_effect = py::cast<bool>(w); }},
             {"temperature", [](auto& x, py::handle w) { x.temperature = py::cast<bool>(w); }},
             {"temperature_degree", [](auto& x, py::handle w) { x.temperature_degree = py::cast<int>(w); }},
             {"temperature_matrix", [](auto& x, py::handle w) { x.temperature_matrix = py::cast<bool>(w); }},
             {"temperature_reference_c",
              [](auto& x, py::handle w) { x.temperature_reference_c = py::cast<double>(w); }},
             {"temperature_column", [](auto& x, py::handle w) { x.temperature_column = py::cast<std::string>(w); }},
             {"temperature_smoothing_s",
              [](auto& x, py::handle w) { x.temperature_smoothing_s = py::cast<double>(w); }},
         };
         apply_options(o.terms, t, v, "terms");
       }},
      {"log",
       [](FitOptions& o, py::handle v) {
         if (v.is_none()) return;
         // The fit runs without the GIL and may copy its options: the callable is shared
         // by a pointer whose last owner takes the GIL to release it. A Python exception
         // in the callable is kept and raised after the fit.
         std::shared_ptr<py::function> fn(new py::function(py::reinterpret_borrow<py::function>(v)),
                                          [](py::function* f) {
                                            py::gil_scoped_acquire locked;
                                            delete f;
                                          });
         o.log = [fn](std::string_view text) {
           py::gil_scoped_acquire locked;
           if (PyErr_Occurred()) return;
           try {
             (*fn)(std::string(text));
           } catch (py::error_already_set& e) {
             e.restore();
           }
         };
       }},
  };
  return s;
}

py::dict fit_defaults() {
  const FitOptions o;
  py::dict d;
  d["sensors"] = o.sensors;
  d["model"] = std::string(imucal::to_string(o.model));
  d["gravity_m_s2"] = o.gravity_m_s2;
  d["fit_base_tilt"] = o.fit_base_tilt;
  d["fit_time_offset"] = o.fit_time_offset;
  d["time_offset_s"] = o.time_offset_s;
  d["time_offset_bound_s"] = o.time_offset_bound_s;
  d["loss"] = std::string(imucal::to_string(o.loss));
  d["loss_scale"] = o.loss_scale;
  py::dict diff;
  diff["rate_window_s"] = o.reference.differentiator.rate_window_s;
  diff["accel_window_s"] = o.reference.differentiator.accel_window_s;
  diff["order"] = o.reference.differentiator.order;
  py::dict ref;
  ref["rate_source"] = std::string(imucal::to_string(o.reference.rate_source));
  ref["differentiator"] = diff;
  ref["encoder_lut_x"] = py::none();
  ref["encoder_lut_y"] = py::none();
  d["reference"] = ref;
  d["drop_repeated_imu_samples"] = o.drop_repeated_imu_samples;
  d["exclude_saturated"] = o.exclude_saturated;
  d["trim_start_s"] = o.trim_start_s;
  d["trim_end_s"] = o.trim_end_s;
  d["settle_s"] = o.settle_s;
  d["matched_filter"] = o.matched_filter;
  d["compute_stddev"] = o.compute_stddev;
  d["correlation_block_s"] = o.correlation_block_s;
  d["max_iterations"] = o.max_iterations;
  d["encoder_harmonics"] = "auto";
  d["fit_magnetometer"] = o.fit_magnetometer;
  d["field_uT"] = py::none();
  d["mag_right_handed"] = o.mag_right_handed;
  py::dict t;
  t["gyro_g_sensitivity"] = o.terms.gyro_g_sensitivity;
  t["g_sensitivity_position_m"] = o.terms.g_sensitivity_position_m;
  t["size_effect"] = o.terms.size_effect;
  t["temperature"] = o.terms.temperature;
  t["temperature_degree"] = o.terms.temperature_degree;
  t["temperature_matrix"] = o.terms.temperature_matrix;
  t["temperature_reference_c"] = o.terms.temperature_reference_c;
  t["temperature_column"] = o.terms.temperature_column;
  t["temperature_smoothing_s"] = o.terms.temperature_smoothing_s;
  d["terms"] = t;
  d["log"] = py::none();
  return d;
}

py::object fit(const py::list& pylogs, const py::kwargs& kw) {
  FitOptions o;
  apply_options(o, fit_setters(), kw, "fit");
  check_valid(o.validate());
  std::vector<imucal::RunLog> logs;
  for (auto l : pylogs) logs.push_back(native_log(l));
  if (logs.empty()) throw py::value_error("fit() needs at least one run log");
  imucal::Result<imucal::FitResult> result;
  std::vector<imucal::TimeBase> time_bases;
  {
    py::gil_scoped_release unlocked;
    // As imucal-fit: each log's time base, recorded in the calibration.
    for (const auto& log : logs) {
      auto tb = imucal::time_base(log);
      if (!tb) {
        result = std::unexpected(tb.error());
        break;
      }
      time_bases.push_back(std::move(*tb));
    }
    if (time_bases.size() == logs.size()) result = imucal::fit_calibration(logs, o);
  }
  if (PyErr_Occurred()) throw py::error_already_set();  // raised by the log callable
  auto r = unwrap(std::move(result));
  imucal::record_time_bases(r.calibration, time_bases);
  py::object summary = py::cast(std::move(r.summary));
  const auto& s = py::cast<const imucal::FitSummary&>(summary);
  if (!s.usable()) {
    py::module_::import("gimbalcal._errors")
        .attr("_raise_fit_not_usable")(
            "the fit is not usable (" + std::string(imucal::to_string(s.termination)) + "): " + s.message, summary);
    throw py::error_already_set();  // not reached: the call above raises
  }
  py::object cal = py::cast(std::move(r.calibration));
  cal.attr("summary") = summary;
  return cal;
}

template <class T>
auto sfield(T imucal::SyntheticOptions::*member) {
  return [member](imucal::SyntheticOptions& o, py::handle v) { o.*member = py::cast<T>(v); };
}

}  // namespace

void bind_fit(py::module_& m) {
  py::class_<imucal::FitSummary>(m, "FitSummary", "How the fit went: termination, warnings, the tables with 1 sigma.")
      .def_property_readonly("termination",
                             [](const imucal::FitSummary& s) { return std::string(imucal::to_string(s.termination)); })
      .def_readonly("message", &imucal::FitSummary::message)
      .def_readonly("warnings", &imucal::FitSummary::warnings)
      .def_property_readonly("usable", &imucal::FitSummary::usable)
      .def_readonly("logs", &imucal::FitSummary::logs)
      .def_readonly("rows", &imucal::FitSummary::rows)
      .def_readonly("repeated_rows", &imucal::FitSummary::repeated_rows)
      .def_readonly("saturated", &imucal::FitSummary::saturated)
      .def_readonly("iterations", &imucal::FitSummary::iterations)
      .def_readonly("time_offsets_s", &imucal::FitSummary::time_offsets_s, "tau per log, s")
      .def_readonly("time_offset_stddev_s", &imucal::FitSummary::time_offset_stddev_s, "its 1 sigma per log, s")
      .def_readonly("base_tilt_stddev_rad", &imucal::FitSummary::base_tilt_stddev_rad)
      .def_readonly("encoder_orders", &imucal::FitSummary::encoder_orders)
      .def_readonly("encoder_choice", &imucal::FitSummary::encoder_choice)
      .def("brief", &imucal::FitSummary::brief)
      .def("full", &imucal::FitSummary::full)
      .def(
          "table", [](const imucal::FitSummary& s) { return imucal::fit_table(s); },
          "the physical parameter table with 1 sigma, as imucal-fit prints it")
      .def("encoder_table", [](const imucal::FitSummary& s) { return imucal::encoder_harmonics_table(s); })
      .def("model_comparison_table", [](const imucal::FitSummary& s) { return imucal::model_comparison_table(s); })
      .def("magnetometer_text",
           [](const imucal::FitSummary& s) { return s.magnetometer ? s.magnetometer->full() : std::string(); });

  m.def("fit", &fit, py::arg("logs"));
  m.def("fit_defaults", &fit_defaults);

  static const Setters<imucal::SyntheticOptions> synth = {
      {"rate_hz", sfield(&imucal::SyntheticOptions::rate_hz)},
      {"duration_s", [](auto& o, py::handle v) { o.schedule = imucal::multi_rate_schedule(py::cast<double>(v)); }},
      {"schedule",
       [](auto& o, py::handle v) {
         o.schedule.clear();
         for (auto seg : v) {
           const auto t = py::cast<std::vector<double>>(seg);
           if (t.size() != 3)
             throw py::value_error("schedule: expected (duration_s, outer_rate_deg_s, inner_rate_deg_s) entries");
           o.schedule.push_back({t[0], t[1], t[2]});
         }
       }},
      {"max_accel_deg_s2", sfield(&imucal::SyntheticOptions::max_accel_deg_s2)},
      {"start_outer_deg", sfield(&imucal::SyntheticOptions::start_outer_deg)},
      {"start_inner_deg", sfield(&imucal::SyntheticOptions::start_inner_deg)},
      {"ripple_rel", sfield(&imucal::SyntheticOptions::ripple_rel)},
      {"ripple_hz", sfield(&imucal::SyntheticOptions::ripple_hz)},
      {"speed_ripple_deg", sfield(&imucal::SyntheticOptions::speed_ripple_deg)},
      {"servo_rate_noise_deg_s", sfield(&imucal::SyntheticOptions::servo_rate_noise_deg_s)},
      {"base_tilt_rad", sfield(&imucal::SyntheticOptions::base_tilt_rad)},
      {"gravity_m_s2", sfield(&imucal::SyntheticOptions::gravity_m_s2)},
      {"field_base_uT", sfield(&imucal::SyntheticOptions::field_base_uT)},
      {"temperature_c", sfield(&imucal::SyntheticOptions::temperature_c)},
      {"temperature_rise_c", sfield(&imucal::SyntheticOptions::temperature_rise_c)},
      {"temperature_time_constant_s", sfield(&imucal::SyntheticOptions::temperature_time_constant_s)},
      {"imu_repeat_prob", sfield(&imucal::SyntheticOptions::imu_repeat_prob)},
      {"glitch_prob", sfield(&imucal::SyntheticOptions::glitch_prob)},
      {"glitch_counts", sfield(&imucal::SyntheticOptions::glitch_counts)},
      {"seed", sfield(&imucal::SyntheticOptions::seed)},
  };
  m.def("simulate", [](py::kwargs kw) {
    // imucal-synth's choices for what SyntheticOptions does not hold: the sensor
    // truth per truth_seed (default seed), encoder errors of encoder_error_deg at the
    // phases 0.3 and 1.7 rad, one time offset for every sensor, the optional terms.
    py::dict own;
    py::dict rest;
    for (auto item : kw) {
      const auto k = py::cast<std::string>(item.first);
      if (k == "truth_seed" || k == "encoder_error_deg" || k == "time_offset_s" || k == "mag" || k == "gsens_deg_s_g" ||
          k == "size_effect_m" || k == "temperature_coefficients")
        own[item.first] = item.second;
      else
        rest[item.first] = item.second;
    }
    imucal::SyntheticOptions o;
    apply_options(o, synth, rest, "simulate");
    auto get = [&](const char* k, auto fallback) {
      return own.contains(k) ? py::cast<decltype(fallback)>(own[k]) : fallback;
    };
    const auto truth_seed = get("truth_seed", std::uint64_t{0});
    const auto seed = truth_seed ? truth_seed : o.seed;
    o.sensors = imucal::default_imu_truth(seed);
    if (!get("mag", true)) o.sensors.erase("comp");
    const double enc = get("encoder_error_deg", 0.0);
    if (enc > 0) {
      o.encoder_x = imucal::realistic_encoder(enc, 0.3);
      o.encoder_y = imucal::realistic_encoder(enc, 1.7);
    }
    const double tau = get("time_offset_s", 0.0);
    for (auto& [name, s] : o.sensors) s.time_offset_s = tau;
    imucal::add_example_terms(o.sensors,
                              {.gsens_deg_s_g = get("gsens_deg_s_g", 0.0),
                               .size_effect_m = get("size_effect_m", 0.0),
                               .temperature = get("temperature_coefficients", false),
                               .reference_c = 25.0},
                              seed);
    check_valid(o.validate());
    imucal::SyntheticRun run;
    {
      py::gil_scoped_release unlocked;
      run = imucal::generate_synthetic_run(o);
    }
    return py::make_tuple(python_log(std::move(run.log)), py::cast(std::move(run.truth)));
  });
}

}  // namespace gimbalcal_py
