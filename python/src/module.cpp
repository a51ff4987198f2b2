// gimbalcal._core: the extension module. The Python package (gimbalcal/__init__.py)
// wraps it; the exception classes live in gimbalcal/_errors.py.

#include <memory>
#include <string>

#include <imucal/encoder_lut.hpp>

#include "common.hpp"

namespace gimbalcal_py {

namespace {

const char* code_name(imucal::Errc c) {
  switch (c) {
    case imucal::Errc::ok:
      return "ok";
    case imucal::Errc::io_error:
      return "io_error";
    case imucal::Errc::parse_error:
      return "parse_error";
    case imucal::Errc::invalid_data:
      return "invalid_data";
    case imucal::Errc::unsupported:
      return "unsupported";
    case imucal::Errc::timeout:
      return "timeout";
    case imucal::Errc::link_lost:
      return "link_lost";
    case imucal::Errc::crc_error:
      return "crc_error";
    case imucal::Errc::device_nack:
      return "device_nack";
    case imucal::Errc::unavailable:
      return "unavailable";
    case imucal::Errc::busy:
      return "busy";
    case imucal::Errc::cancelled:
      return "cancelled";
  }
  return "unknown";
}

}  // namespace

void raise_error(const imucal::Error& e) {
  py::object make = py::module_::import("gimbalcal._errors").attr("_from_native");
  py::object exc = make(code_name(e.code), e.message, e.file, e.line, e.column, e.what());
  PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(exc.ptr())), exc.ptr());
  throw py::error_already_set();
}

void check_valid(const std::string& error) {
  if (!error.empty()) throw py::value_error(error);
}

void reference_options(imucal::ReferenceOptions& o, py::handle dict) {
  static const Setters<imucal::ReferenceOptions> setters = {
      {"rate_source",
       [](imucal::ReferenceOptions& r, py::handle v) {
         const auto s = py::cast<std::string>(v);
         const auto p = imucal::parse_rate_source(s);
         if (!p) throw py::value_error("rate_source must be encoder or servo, got '" + s + "'");
         r.rate_source = *p;
       }},
      {"differentiator",
       [](imucal::ReferenceOptions& r, py::handle v) {
         static const Setters<imucal::DifferentiatorOptions> d = {
             {"rate_window_s", [](auto& x, py::handle w) { x.rate_window_s = py::cast<double>(w); }},
             {"accel_window_s", [](auto& x, py::handle w) { x.accel_window_s = py::cast<double>(w); }},
             {"order", [](auto& x, py::handle w) { x.order = py::cast<int>(w); }},
         };
         apply_options(r.differentiator, d, v, "differentiator");
       }},
      {"encoder_lut_x",
       [](imucal::ReferenceOptions& r, py::handle v) {
         r.encoder_lut_x = v.is_none() ? nullptr : py::cast<std::shared_ptr<imucal::EncoderLut>>(v);
       }},
      {"encoder_lut_y",
       [](imucal::ReferenceOptions& r, py::handle v) {
         r.encoder_lut_y = v.is_none() ? nullptr : py::cast<std::shared_ptr<imucal::EncoderLut>>(v);
       }},
  };
  apply_options(o, setters, dict, "reference");
}

}  // namespace gimbalcal_py

namespace gimbalcal_py {
void bind_validation(py::module_& m);  // validation.cpp
}  // namespace gimbalcal_py

PYBIND11_MODULE(_core, m) {
  m.doc() = "gimbalcal's C++ core (libimucal); use the gimbalcal package, not this module.";
  using namespace gimbalcal_py;
  bind_run_log(m);
  bind_encoder(m);
  bind_calibration(m);
  bind_fit(m);
  bind_methods(m);
  bind_validation(m);
}
