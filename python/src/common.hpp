#pragma once
// What the binding files share: the mapping of imucal::Error to the Python exception
// classes of gimbalcal._errors, the conversion of run logs between C++ and the Python
// RunLog, and keyword-option parsing.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <functional>
#include <map>
#include <string>
#include <utility>

#include <imucal/calibration.hpp>
#include <imucal/error.hpp>
#include <imucal/reference.hpp>
#include <imucal/run_log.hpp>

namespace gimbalcal_py {

namespace py = pybind11;

// Raises the gimbalcal exception for `e` (gimbalcal.FileError, ParseError, ...). Needs the GIL.
[[noreturn]] void raise_error(const imucal::Error& e);

template <class T>
T unwrap(imucal::Result<T>&& r) {
  if (!r) raise_error(r.error());
  return std::move(*r);
}
inline void unwrap(imucal::Result<void>&& r) {
  if (!r) raise_error(r.error());
}

// A validate() text: empty is fine, else ValueError with exactly that message.
void check_valid(const std::string& error);

// The Python RunLog (gimbalcal.RunLog: columns, meta, row_comments) as an imucal::RunLog.
imucal::RunLog native_log(py::handle log);
// An imucal::RunLog as gimbalcal.RunLog; the columns are NumPy views of the log's own
// vectors (no copy), kept alive by the arrays.
py::object python_log(imucal::RunLog&& log, const imucal::ReadLogReport* report = nullptr);

// Keyword options: `setters` by name; a key that is not there is a TypeError naming it
// and `function`, as Python words an unexpected keyword argument.
template <class Options>
using Setters = std::map<std::string, std::function<void(Options&, py::handle)>>;

template <class Options>
void apply_options(Options& o, const Setters<Options>& setters, py::handle kwargs, const char* function) {
  if (kwargs.is_none()) return;
  for (auto item : py::reinterpret_borrow<py::dict>(kwargs)) {
    const auto key = py::cast<std::string>(item.first);
    const auto it = setters.find(key);
    if (it == setters.end())
      throw py::type_error(std::string(function) + "() got an unexpected keyword argument '" + key + "'");
    it->second(o, item.second);
  }
}

// ReferenceOptions from a dict {rate_source, differentiator: {rate_window_s, accel_window_s,
// order}, encoder_lut_x, encoder_lut_y} (the C++ member names).
void reference_options(imucal::ReferenceOptions& o, py::handle dict);

void bind_run_log(py::module_& m);
void bind_calibration(py::module_& m);
void bind_fit(py::module_& m);
void bind_methods(py::module_& m);
void bind_encoder(py::module_& m);

}  // namespace gimbalcal_py
