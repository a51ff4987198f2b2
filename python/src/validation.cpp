// Using a calibration on a run: errors against the gimbal's reference, and the
// calibrated signals next to their references (imucal-fit validate / apply).

#include <pybind11/stl.h>

#include <string>
#include <vector>

#include <imucal/validation.hpp>

#include "common.hpp"

namespace gimbalcal_py {

namespace {

const Setters<imucal::ValidationOptions>& validation_setters() {
  using O = imucal::ValidationOptions;
  static const Setters<O> s = {
      {"sensors", [](O& o, py::handle v) { o.sensors = py::cast<std::vector<std::string>>(v); }},
      {"reference", [](O& o, py::handle v) { reference_options(o.reference, v); }},
      {"drop_repeated_imu_samples", [](O& o, py::handle v) { o.drop_repeated_imu_samples = py::cast<bool>(v); }},
      {"exclude_saturated", [](O& o, py::handle v) { o.exclude_saturated = py::cast<bool>(v); }},
      {"trim_start_s", [](O& o, py::handle v) { o.trim_start_s = py::cast<double>(v); }},
      {"trim_end_s", [](O& o, py::handle v) { o.trim_end_s = py::cast<double>(v); }},
      {"settle_s", [](O& o, py::handle v) { o.settle_s = py::cast<double>(v); }},
      {"use_encoder_correction", [](O& o, py::handle v) { o.use_encoder_correction = py::cast<bool>(v); }},
  };
  return s;
}

imucal::ValidationOptions options_of(const py::kwargs& kw, const char* function) {
  imucal::ValidationOptions o;
  apply_options(o, validation_setters(), kw, function);
  check_valid(o.validate());
  return o;
}

}  // namespace

void bind_validation(py::module_& m) {
  py::class_<imucal::ValidationSummary>(m, "ValidationSummary")
      .def_readonly("rows", &imucal::ValidationSummary::rows)
      .def_readonly("warnings", &imucal::ValidationSummary::warnings)
      .def_property_readonly(
          "errors",
          [](const imucal::ValidationSummary& s) {
            py::dict d;
            for (const auto& [name, e] : s.sensors) {
              py::dict x;
              x["unit"] = e.unit;
              x["mean_abs"] = std::vector<double>(e.errors.mean_abs.data(), e.errors.mean_abs.data() + 3);
              x["rms"] = std::vector<double>(e.errors.rms.data(), e.errors.rms.data() + 3);
              x["samples"] = e.samples;
              d[py::str(name)] = x;
            }
            return d;
          },
          "per sensor: unit, mean_abs and rms per axis, samples")
      .def("table", &imucal::ValidationSummary::table);
  m.def(
      "validate_calibration",
      [](const imucal::Calibration& c, py::handle log, py::kwargs kw) {
        const auto o = options_of(kw, "validate_calibration");
        const auto native = native_log(log);
        imucal::Result<imucal::ValidationSummary> r;
        {
          py::gil_scoped_release unlocked;
          r = imucal::validate_calibration(c, native, o);
        }
        return unwrap(std::move(r));
      },
      py::arg("calibration"), py::arg("log"),
      "Mean absolute and RMS error of the calibrated signals against the gimbal's reference on a run (as "
      "imucal-fit validate); options as imucal::ValidationOptions.");
  m.def(
      "apply_calibration",
      [](const imucal::Calibration& c, py::handle log, py::kwargs kw) {
        const auto o = options_of(kw, "apply_calibration");
        const auto native = native_log(log);
        imucal::Result<imucal::RunLog> r;
        {
          py::gil_scoped_release unlocked;
          r = imucal::apply_calibration(c, native, o);
        }
        return python_log(unwrap(std::move(r)));
      },
      py::arg("calibration"), py::arg("log"),
      "The run with calibrated signals in SI next to their references (as imucal-fit apply): a RunLog with t, "
      "x/y_angle_meas, <s>_{x,y,z}_<unit> and <s>_ref_{x,y,z}_<unit> (unit rad_s or m_s2).");
}

}  // namespace gimbalcal_py
