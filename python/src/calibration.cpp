// Calibrations: the JSON file's contents, the corrector that applies them, the exports.

#include <pybind11/eigen.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <limits>
#include <string>

#include <imucal/calibration.hpp>
#include <imucal/corrector.hpp>
#include <imucal/export_formats.hpp>
#include <imucal/fit.hpp>
#include <imucal/sensors.hpp>

#include "common.hpp"

namespace gimbalcal_py {

namespace {

using imucal::Calibration;
using imucal::ImuCorrector;
using imucal::SensorCalibration;

// A field of `extra` (JSON text) as Python objects (lists of numbers as NumPy arrays,
// through gimbalcal._run_log._json_value); `fallback` when absent.
py::object extra_json(const std::map<std::string, std::string>& extra, const char* key, py::object fallback) {
  const auto it = extra.find(key);
  if (it == extra.end()) return fallback;
  return py::module_::import("gimbalcal._run_log").attr("_json_value")(it->second);
}

// Rows of `raw` (N×3 or 3), any strides, as doubles.
struct Rows {
  const char* data = nullptr;
  py::ssize_t n = 0, s0 = 0, s1 = 0;
  bool single = false;
  const double& at(py::ssize_t i, int j) const { return *reinterpret_cast<const double*>(data + i * s0 + j * s1); }
};

Rows rows_of(const py::array_t<double, py::array::forcecast>& a, const char* what) {
  Rows r;
  r.data = reinterpret_cast<const char*>(a.data());
  if (a.ndim() == 1 && a.shape(0) == 3) {
    r.n = 1, r.s0 = 0, r.s1 = a.strides(0), r.single = true;
  } else if (a.ndim() == 2 && a.shape(1) == 3) {
    r.n = a.shape(0), r.s0 = a.strides(0), r.s1 = a.strides(1);
  } else {
    throw py::value_error(std::string(what) + ": expected an N x 3 array (or 3 values)");
  }
  return r;
}

int slot_of(const std::string& sensor) { return unwrap(ImuCorrector::slot(sensor)); }

py::array_t<double> apply(const ImuCorrector& c, const std::string& sensor,
                          const py::array_t<double, py::array::forcecast>& raw, const py::object& temperature_c,
                          const py::object& specific_force) {
  const int slot = slot_of(sensor);
  const Rows in = rows_of(raw, "raw");
  py::array_t<double> out(in.single ? std::vector<py::ssize_t>{3} : std::vector<py::ssize_t>{in.n, 3});
  double* o = out.mutable_data();
  if (temperature_c.is_none() && specific_force.is_none()) {
    py::gil_scoped_release unlocked;
    for (py::ssize_t i = 0; i < in.n; ++i) {
      const Eigen::Vector3d v = c.apply(slot, Eigen::Vector3d(in.at(i, 0), in.at(i, 1), in.at(i, 2)));
      o[3 * i] = v[0], o[3 * i + 1] = v[1], o[3 * i + 2] = v[2];
    }
    return out;
  }
  if (temperature_c.is_none() && c.has_temperature_model(slot))
    throw py::value_error(sensor + " has a temperature model: give temperature_c");
  py::array_t<double, py::array::forcecast> temps =
      temperature_c.is_none() ? py::array_t<double, py::array::forcecast>(std::vector<py::ssize_t>{1})
                              : py::array_t<double, py::array::forcecast>::ensure(temperature_c);
  if (!temps) throw py::value_error("temperature_c: expected a number or an array of N numbers");
  if (temperature_c.is_none()) temps.mutable_at(0) = std::numeric_limits<double>::quiet_NaN();
  const py::ssize_t nt = temps.size();
  if (temps.ndim() > 1 || (nt != 1 && nt != in.n))
    throw py::value_error("temperature_c: expected a number or an array of N numbers");
  const double* tp = temps.data();
  const py::ssize_t tstride = nt == 1 ? 0 : temps.strides(0) / static_cast<py::ssize_t>(sizeof(double));
  py::array_t<double, py::array::forcecast> forces;
  Rows f;
  bool have_force = !specific_force.is_none();
  if (have_force) {
    forces = py::array_t<double, py::array::forcecast>::ensure(specific_force);
    if (!forces) throw py::value_error("specific_force: expected an N x 3 array (or 3 values)");
    f = rows_of(forces, "specific_force");
    if (f.single)
      f.s0 = 0;
    else if (f.n != in.n)
      throw py::value_error("specific_force: expected as many rows as raw");
  }
  py::gil_scoped_release unlocked;
  for (py::ssize_t i = 0; i < in.n; ++i) {
    const Eigen::Vector3d r(in.at(i, 0), in.at(i, 1), in.at(i, 2));
    const Eigen::Vector3d fi =
        have_force ? Eigen::Vector3d(f.at(i, 0), f.at(i, 1), f.at(i, 2)) : Eigen::Vector3d::Zero();
    const Eigen::Vector3d v = c.apply(slot, r, tp[i * tstride], fi);
    o[3 * i] = v[0], o[3 * i + 1] = v[1], o[3 * i + 2] = v[2];
  }
  return out;
}

py::object sensors_dict(py::object self) {
  auto& c = py::cast<Calibration&>(self);
  py::dict d;
  for (auto& [name, s] : c.sensors) d[py::str(name)] = py::cast(&s, py::return_value_policy::reference_internal, self);
  return d;
}

}  // namespace

void bind_calibration(py::module_& m) {
  py::class_<SensorCalibration>(m, "SensorCalibration", py::dynamic_attr(),
                                "One sensor of a calibration: calibrated = matrix @ raw + offset, into the "
                                "gimbal's inner frame S, in `unit`.")
      .def(py::init<>())
      .def_property(
          "kind", [](const SensorCalibration& s) { return std::string(imucal::to_string(s.kind)); },
          [](SensorCalibration& s, const std::string& k) {
            const auto p = imucal::parse_sensor_kind(k);
            if (!p) throw py::value_error("kind must be gyro, accel or mag, got '" + k + "'");
            s.kind = *p;
          },
          "gyro, accel or mag")
      .def_readwrite("unit", &SensorCalibration::unit, "rad/s, m/s^2, uT or normalised")
      .def_readwrite("model", &SensorCalibration::model, "the model that was fitted (affine, seed1, seed2, ...)")
      .def_property(
          "matrix", [](SensorCalibration& s) -> Eigen::Matrix3d& { return s.map.M; },
          [](SensorCalibration& s, const Eigen::Matrix3d& M) { s.map.M = M; },
          py::return_value_policy::reference_internal, "M (3 x 3), unit per count; a writable view")
      .def_property(
          "offset", [](SensorCalibration& s) -> Eigen::Vector3d& { return s.map.b; },
          [](SensorCalibration& s, const Eigen::Vector3d& b) { s.map.b = b; },
          py::return_value_policy::reference_internal, "b (3), in the sensor's unit; a writable view")
      .def_readwrite("lever_arm_m", &SensorCalibration::lever_arm_m, "position in S, m (accelerometers), or None")
      .def_readwrite("time_offset_s", &SensorCalibration::time_offset_s,
                     "tau: the sample stamped t was taken at t + tau, s")
      .def_property_readonly(
          "residual_mean_abs", [](const SensorCalibration& s) { return s.residual.mean_abs; },
          "mean absolute residual per axis, in the unit")
      .def_property_readonly(
          "residual_rms", [](const SensorCalibration& s) { return s.residual.rms; },
          "RMS residual per axis, in the unit")
      .def_readwrite("samples", &SensorCalibration::samples)
      .def_readwrite("extra", &SensorCalibration::extra, "other JSON fields, name -> JSON text (a copy)")
      .def_property_readonly(
          "stddev", [](const SensorCalibration& s) { return extra_json(s.extra, "stddev", py::none()); },
          "1-sigma standard deviations (dict of arrays: matrix, offset, scale, ...), or None")
      .def_property_readonly(
          "warnings", [](const SensorCalibration& s) { return extra_json(s.extra, "warnings", py::list()); },
          "the fit's warnings about this sensor")
      .def_property_readonly(
          "unidentified", [](const SensorCalibration& s) { return extra_json(s.extra, "unidentified", py::list()); },
          "parameters the motion does not determine (their values are not to be trusted)")
      .def(
          "apply", [](const SensorCalibration& s, const Eigen::Vector3d& raw) { return s.map.apply(raw); },
          py::arg("raw"), "matrix @ raw + offset for one sample (Corrector.apply for arrays)")
      .def("__repr__", [](const SensorCalibration& s) {
        return "<SensorCalibration " + std::string(imucal::to_string(s.kind)) + " " + s.model + " in " + s.unit + ">";
      });

  py::class_<Calibration>(m, "Calibration", py::dynamic_attr(),
                          "A calibration (docs/spec/calibration-format.md): sensors by log name, gravity, base tilt.")
      .def(py::init<>())
      .def_readwrite("gravity_m_s2", &Calibration::gravity_m_s2, "local g, m/s^2")
      .def_readwrite("base_tilt_rad", &Calibration::base_tilt_rad, "[about x, about y], rad")
      .def_property_readonly("sensors", &sensors_dict,
                             "name -> SensorCalibration (views into this calibration; set_sensor() adds one)")
      .def(
          "set_sensor",
          [](Calibration& c, const std::string& name, const SensorCalibration& s) { c.sensors[name] = s; },
          py::arg("name"), py::arg("sensor"))
      .def(
          "remove_sensor", [](Calibration& c, const std::string& name) { c.sensors.erase(name); }, py::arg("name"))
      .def_readwrite("extra", &Calibration::extra, "other top-level JSON fields, name -> JSON text (a copy)")
      .def_readonly("notes", &Calibration::notes, "what the reader assumed or normalised")
      .def(
          "to_json", [](const Calibration& c) { return imucal::format_calibration(c); },
          "the calibration JSON text, as imucal-fit writes it")
      .def(
          "save",
          [](const Calibration& c, const std::filesystem::path& path) { unwrap(imucal::write_calibration(path, c)); },
          py::arg("path"), "writes the calibration JSON")
      .def(
          "table", [](const Calibration& c) { return imucal::calibration_table(c); },
          "the seed's Table 4.1 layout (lever arm, orientation, offset, scale, error per axis)")
      .def("__repr__", [](const Calibration& c) {
        std::string s = "<Calibration";
        for (const auto& [k, v] : c.sensors) s += " " + k;
        return s + ">";
      });

  m.def(
      "load_calibration", [](const std::filesystem::path& path) { return unwrap(imucal::read_calibration(path)); },
      py::arg("path"),
      "Reads a calibration JSON (imucal-calibration/1). Raises ParseError naming the JSON path of a bad field, "
      "FileIOError when unreadable; what the reader assumed is in .notes.");
  m.def(
      "parse_calibration",
      [](const std::string& text, const std::string& name) { return unwrap(imucal::parse_calibration(text, name)); },
      py::arg("text"), py::arg("name") = "<string>", "As load_calibration, from JSON text; name is used in messages.");
  m.def("truth_comparison_table", &imucal::truth_comparison_table, py::arg("estimate"), py::arg("truth"),
        "Errors of estimate against truth per sensor: scale (ppm), misalignment (mrad), offset, lever arm (mm), tilt.");

  py::class_<ImuCorrector>(m, "Corrector",
                           "Applies a calibration to raw samples: calibrated = M @ raw + b (+ the optional "
                           "temperature and g-sensitivity terms), in S, in the sensor's unit.")
      .def(py::init<const Calibration&>(), py::arg("calibration"))
      .def_static(
          "load", [](const std::filesystem::path& path) { return unwrap(ImuCorrector::load(path)); }, py::arg("path"),
          "load_calibration(path) and the constructor")
      .def(
          "has", [](const ImuCorrector& c, const std::string& s) { return c.has(slot_of(s)); }, py::arg("sensor"))
      .def(
          "unit", [](const ImuCorrector& c, const std::string& s) { return std::string(c.unit(slot_of(s))); },
          py::arg("sensor"))
      .def(
          "has_temperature_model",
          [](const ImuCorrector& c, const std::string& s) { return c.has_temperature_model(slot_of(s)); },
          py::arg("sensor"))
      .def(
          "in_temperature_range",
          [](const ImuCorrector& c, const std::string& s, double t) { return c.in_temperature_range(slot_of(s), t); },
          py::arg("sensor"), py::arg("temperature_c"))
      .def(
          "has_g_sensitivity",
          [](const ImuCorrector& c, const std::string& s) { return c.has_g_sensitivity(slot_of(s)); },
          py::arg("sensor"))
      .def(
          "time_offset_s", [](const ImuCorrector& c, const std::string& s) { return c.time_offset_s(slot_of(s)); },
          py::arg("sensor"))
      .def("apply", &apply, py::arg("sensor"), py::arg("raw"), py::arg("temperature_c") = py::none(),
           py::arg("specific_force") = py::none(),
           "Calibrated samples of `sensor` (acc1, acc2, gyr1, gyr2, comp) from raw counts `raw` (N x 3 or 3, any "
           "dtype and strides): M @ raw + b per row, float64 N x 3 (or 3), in S, in unit(sensor) (rad/s, m/s^2, uT "
           "or normalised). With temperature_c (degC, a number or N values) and/or specific_force (m/s^2 in S, 3 or "
           "N x 3): M(T) @ raw + b(T) + G @ f. All NaN for a known sensor the calibration lacks; InvalidDataError "
           "for an unknown name. The same arithmetic as imucal::ImuCorrector::apply, bit for bit.");

  py::class_<imucal::ExportResult>(m, "ExportResult", "A calibration in another program's format.")
      .def_readonly("text", &imucal::ExportResult::text, "the file's content")
      .def_readonly("not_representable", &imucal::ExportResult::not_representable,
                    "what the target cannot hold, one sentence each")
      .def_readonly("represented", &imucal::ExportResult::represented,
                    "what the target computes, from raw counts into its frame")
      .def_readonly("frame_rotation", &imucal::ExportResult::frame_rotation, "per sensor: x_T = R @ x_S");

  static const Setters<imucal::ExportOptions> export_setters = {
      {"input_scale", [](auto& o, py::handle v) { o.input_scale = py::cast<std::map<std::string, double>>(v); }},
      {"accel", [](auto& o, py::handle v) { o.accel = py::cast<std::string>(v); }},
      {"gyro", [](auto& o, py::handle v) { o.gyro = py::cast<std::string>(v); }},
      {"mag", [](auto& o, py::handle v) { o.mag = py::cast<std::string>(v); }},
      {"instance", [](auto& o, py::handle v) { o.instance = py::cast<int>(v); }},
      {"rostopic", [](auto& o, py::handle v) { o.rostopic = py::cast<std::string>(v); }},
      {"update_rate_hz", [](auto& o, py::handle v) { o.update_rate_hz = py::cast<double>(v); }},
  };
  auto target_of = [](const std::string& to) {
    const auto t = imucal::parse_export_target(to);
    if (!t)
      throw py::value_error("unknown export target '" + to + "' (expected kalibr, openvins, px4, ardupilot or csv)");
    return *t;
  };
  m.def(
      "export",
      [target_of](const Calibration& c, const std::string& to, py::kwargs kw) {
        imucal::ExportOptions o;
        apply_options(o, export_setters, kw, "export");
        check_valid(o.validate());
        return unwrap(imucal::export_calibration(c, target_of(to), o));
      },
      py::arg("calibration"), py::arg("to"),
      "The calibration in another program's format: to = kalibr, openvins, px4, ardupilot or csv; options as "
      "imucal::ExportOptions (input_scale {sensor: SI per count}, accel, gyro, mag, instance, rostopic, "
      "update_rate_hz). Returns an ExportResult (text, not_representable, represented, frame_rotation).");
  m.def(
      "parse_export",
      [target_of](const std::string& text, const std::string& to, const std::string& name, py::kwargs kw) {
        imucal::ExportOptions o;
        apply_options(o, export_setters, kw, "parse_export");
        check_valid(o.validate());
        return unwrap(imucal::parse_export(text, target_of(to), o, name));
      },
      py::arg("text"), py::arg("to"), py::arg("name") = "<export>",
      "Reads an exported file back into the form of ExportResult.represented.");
}

}  // namespace gimbalcal_py
