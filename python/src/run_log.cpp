// Run logs: read/parse/write/format, and the conversion to and from gimbalcal.RunLog.

#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include <imucal/run_log.hpp>
#include <imucal/sensors.hpp>

#include "common.hpp"

namespace gimbalcal_py {

namespace {

imucal::ReadLogOptions read_options(bool unwrap_angles, const std::vector<std::string>& required_columns,
                                    bool require_increasing_time, const std::string& column_map) {
  imucal::ReadLogOptions o;
  o.unwrap_angles = unwrap_angles;
  o.required_columns = required_columns;
  o.require_increasing_time = require_increasing_time;
  if (!column_map.empty()) o.column_map = unwrap(imucal::parse_column_map(column_map));
  return o;
}

py::dict report_dict(const imucal::ReadLogReport& r) {
  py::dict d;
  d["lines_read"] = r.lines_read;
  d["header_line"] = r.header_line;
  d["warnings"] = r.warnings;
  d["notes"] = r.notes;
  d["delimiter"] = std::string(1, r.delimiter);
  d["matlab"] = r.matlab;
  return d;
}

}  // namespace

py::object python_log(imucal::RunLog&& log, const imucal::ReadLogReport* report) {
  auto* owner = new imucal::RunLog(std::move(log));
  py::capsule keep(owner, [](void* p) { delete static_cast<imucal::RunLog*>(p); });
  py::list names, arrays, meta, comments;
  for (const auto& name : owner->column_names()) {
    // The log is owned by the capsule alone; the arrays write into its vectors.
    auto& col = const_cast<imucal::RunLog::Column&>(owner->at(name));
    names.append(name);
    arrays.append(py::array_t<double>(static_cast<py::ssize_t>(col.size()), col.data(), keep));
  }
  for (const auto& [k, v] : owner->metadata) meta.append(py::make_tuple(k, v));
  for (const auto& c : owner->row_comments) comments.append(py::make_tuple(c.row, c.key, c.value));
  py::object cls = py::module_::import("gimbalcal._run_log").attr("RunLog");
  return cls.attr("_from_native")(names, arrays, meta, comments, std::string(imucal::to_string(owner->recording_end)),
                                  report ? py::object(report_dict(*report)) : py::object(py::none()));
}

imucal::RunLog native_log(py::handle pylog) {
  imucal::RunLog log;
  py::dict columns = pylog.attr("columns");
  for (auto item : columns) {
    const auto name = py::cast<std::string>(item.first);
    auto a = py::array_t<double, py::array::forcecast>::ensure(item.second);
    if (!a || a.ndim() != 1) throw py::value_error("column " + name + ": expected a 1-D array of numbers");
    const auto n = static_cast<std::size_t>(a.shape(0));
    std::vector<double> v(n);
    auto r = a.unchecked<1>();
    for (std::size_t i = 0; i < n; ++i) v[i] = r(static_cast<py::ssize_t>(i));
    log.set(name, std::move(v));
  }
  py::dict meta = pylog.attr("meta");
  for (auto item : meta)
    log.metadata.emplace_back(py::cast<std::string>(item.first), py::cast<std::string>(item.second));
  for (auto c : py::list(pylog.attr("row_comments"))) {
    const auto t = py::reinterpret_borrow<py::tuple>(c);
    if (t.size() != 3) throw py::value_error("row_comments: expected (row, key, value) entries");
    log.row_comments.push_back({py::cast<std::size_t>(t[0]), py::cast<std::string>(t[1]), py::cast<std::string>(t[2])});
  }
  return log;
}

void bind_run_log(py::module_& m) {
  m.def(
      "read_run_log",
      [](const std::string& path, bool unwrap_angles, const std::vector<std::string>& required_columns,
         bool require_increasing_time, const std::string& column_map) {
        const auto o = read_options(unwrap_angles, required_columns, require_increasing_time, column_map);
        imucal::ReadLogReport report;
        imucal::Result<imucal::RunLog> log;
        {
          py::gil_scoped_release unlocked;
          log = imucal::read_run_log(path, o, &report);
        }
        return python_log(unwrap(std::move(log)), &report);
      },
      py::arg("path"), py::arg("unwrap_angles") = true, py::arg("required_columns") = std::vector<std::string>{},
      py::arg("require_increasing_time") = false, py::arg("column_map") = "");
  m.def(
      "parse_run_log",
      [](const std::string& text, const std::string& name, bool unwrap_angles,
         const std::vector<std::string>& required_columns, bool require_increasing_time,
         const std::string& column_map) {
        const auto o = read_options(unwrap_angles, required_columns, require_increasing_time, column_map);
        imucal::ReadLogReport report;
        imucal::Result<imucal::RunLog> log;
        {
          py::gil_scoped_release unlocked;
          log = imucal::parse_run_log(text, name, o, &report);
        }
        return python_log(unwrap(std::move(log)), &report);
      },
      py::arg("text"), py::arg("name"), py::arg("unwrap_angles") = true,
      py::arg("required_columns") = std::vector<std::string>{}, py::arg("require_increasing_time") = false,
      py::arg("column_map") = "");
  // The C++ reader alone (no conversion), for bench/python: rows read.
  m.def("_read_run_log_only", [](const std::string& path) {
    py::gil_scoped_release unlocked;
    auto log = imucal::read_run_log(path);
    return log ? log->rows() : std::size_t{0};
  });
  m.def("write_run_log", [](const std::string& path, py::handle log) {
    const auto native = native_log(log);
    imucal::Result<void> r;
    {
      py::gil_scoped_release unlocked;
      r = imucal::write_run_log(path, native);
    }
    unwrap(std::move(r));
  });
  m.def("format_run_log", [](py::handle log) { return imucal::format_run_log(native_log(log)); });
  m.def("write_matlab",
        [](const std::string& path, py::handle log) { unwrap(imucal::write_matlab(path, native_log(log))); });
  m.def("standard_columns", [] {
    std::vector<std::string> out;
    for (auto c : imucal::standard_columns()) out.emplace_back(c);
    return out;
  });
  m.def("log_column_decimals", [](const std::string& c) { return imucal::log_column_decimals(c); });
  m.def("round_for_log", [](const std::string& c, double v) { return imucal::round_for_log(c, v); });
  m.def("known_sensors", [] {
    py::list out;
    for (const auto& s : imucal::known_sensors())
      out.append(py::make_tuple(
          std::string(s.name), std::string(imucal::to_string(s.kind)),
          py::make_tuple(std::string(s.columns[0]), std::string(s.columns[1]), std::string(s.columns[2])),
          std::string(s.part)));
    return out;
  });
}

}  // namespace gimbalcal_py
