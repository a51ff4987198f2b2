// The encoder's correction table: the table type, its files and the two estimators.

#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include <imucal/encoder_lut.hpp>

#include "common.hpp"

namespace gimbalcal_py {

namespace {

using imucal::EncoderLut;

std::vector<double> doubles(py::handle h, const char* what) {
  auto a = py::array_t<double, py::array::forcecast>::ensure(h);
  if (!a || a.ndim() != 1) throw py::value_error(std::string(what) + ": expected a 1-D array");
  auto r = a.unchecked<1>();
  std::vector<double> v(static_cast<std::size_t>(a.shape(0)));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) v[static_cast<std::size_t>(i)] = r(i);
  return v;
}

// f applied to each element of a 1-D array (or a number).
template <class F>
py::object map_deg(py::handle x, F f) {
  if (py::isinstance<py::float_>(x) || py::isinstance<py::int_>(x)) return py::float_(f(py::cast<double>(x)));
  const auto v = doubles(x, "reading_deg");
  py::array_t<double> out(static_cast<py::ssize_t>(v.size()));
  double* o = out.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i) o[i] = f(v[i]);
  return out;
}

const Setters<imucal::EncoderLutOptions>& lut_setters() {
  using O = imucal::EncoderLutOptions;
  static const Setters<O> s = {
      {"counts_per_rev", [](O& o, py::handle v) { o.counts_per_rev = py::cast<int>(v); }},
      {"min_revolutions", [](O& o, py::handle v) { o.min_revolutions = py::cast<double>(v); }},
      {"max_rate_deviation", [](O& o, py::handle v) { o.max_rate_deviation = py::cast<double>(v); }},
      {"min_samples_per_rev", [](O& o, py::handle v) { o.min_samples_per_rev = py::cast<int>(v); }},
      {"seed_detrend_degree", [](O& o, py::handle v) { o.seed_detrend_degree = py::cast<int>(v); }},
      {"seed_min_match_percent", [](O& o, py::handle v) { o.seed_min_match_percent = py::cast<double>(v); }},
      {"seed_smooth_degree", [](O& o, py::handle v) { o.seed_smooth_degree = py::cast<int>(v); }},
      {"seed_max_iterations", [](O& o, py::handle v) { o.seed_max_iterations = py::cast<int>(v); }},
      {"seed_min_kept_revolutions", [](O& o, py::handle v) { o.seed_min_kept_revolutions = py::cast<int>(v); }},
      {"harmonics", [](O& o, py::handle v) { o.harmonics = py::cast<int>(v); }},
      {"drift_knot_spacing_rev", [](O& o, py::handle v) { o.drift_knot_spacing_rev = py::cast<double>(v); }},
      {"leakage_taper", [](O& o, py::handle v) { o.leakage_taper = py::cast<bool>(v); }},
      {"huber_k", [](O& o, py::handle v) { o.huber_k = py::cast<double>(v); }},
      {"irls_max_iterations", [](O& o, py::handle v) { o.irls_max_iterations = py::cast<int>(v); }},
      {"irls_tolerance_deg", [](O& o, py::handle v) { o.irls_tolerance_deg = py::cast<double>(v); }},
  };
  return s;
}

}  // namespace

void bind_encoder(py::module_& m) {
  py::class_<imucal::HarmonicEstimate>(m, "HarmonicEstimate",
                                       "cos_deg*cos(k*phi) + sin_deg*sin(k*phi) = amplitude_deg*sin(k*phi + phase_rad)")
      .def_readonly("order", &imucal::HarmonicEstimate::order)
      .def_readonly("cos_deg", &imucal::HarmonicEstimate::cos_deg)
      .def_readonly("sin_deg", &imucal::HarmonicEstimate::sin_deg)
      .def_property_readonly("amplitude_deg", &imucal::HarmonicEstimate::amplitude_deg)
      .def_property_readonly("phase_rad", &imucal::HarmonicEstimate::phase_rad);

  py::class_<EncoderLut, std::shared_ptr<EncoderLut>>(
      m, "EncoderLut",
      "Encoder correction table e(c), counts, indexed by the reading: corrected = reading - e(reading)")
      .def(py::init<>())
      .def(py::init([](py::handle counts, const std::string& source_run, const std::string& axis,
                       const std::string& estimator, const std::string& rate_reference) {
             return std::make_shared<EncoderLut>(
                 doubles(counts, "correction_counts"),
                 imucal::EncoderLutProvenance{source_run, axis, estimator, rate_reference});
           }),
           py::arg("correction_counts"), py::arg("source_run") = "", py::arg("axis") = "", py::arg("estimator") = "",
           py::arg("rate_reference") = "")
      .def_property_readonly("counts_per_rev", &EncoderLut::counts_per_rev)
      .def_property_readonly("deg_per_count", &EncoderLut::deg_per_count)
      .def_property_readonly(
          "correction_counts",
          [](py::object self) {
            const auto& l = py::cast<const EncoderLut&>(self);
            const auto c = l.correction_counts();
            py::array_t<double> a(static_cast<py::ssize_t>(c.size()), c.data(), self);
            py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
            return a;
          },
          "e(c), counts (a read-only view)")
      .def_property_readonly(
          "quantised_counts",
          [](py::object self) {
            const auto& l = py::cast<const EncoderLut&>(self);
            const auto c = l.quantised_counts();
            py::array_t<std::int16_t> a(static_cast<py::ssize_t>(c.size()), c.data(), self);
            py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
            return a;
          },
          "round(e(c)), counts: the firmware table (a read-only view)")
      .def("is_identity", &EncoderLut::is_identity)
      .def(
          "error_deg",
          [](const EncoderLut& l, py::handle x) { return map_deg(x, [&](double d) { return l.error_deg(d); }); },
          py::arg("reading_deg"), "e at the reading(s), deg")
      .def(
          "correct_deg",
          [](const EncoderLut& l, py::handle x) { return map_deg(x, [&](double d) { return l.correct_deg(d); }); },
          py::arg("reading_deg"), "reading - e(reading), deg (unwrapped readings stay unwrapped)")
      .def("harmonics", &EncoderLut::harmonics, py::arg("max_order"))
      .def("peak_to_peak_deg", &EncoderLut::peak_to_peak_deg)
      .def("crc16", &EncoderLut::crc16)
      .def_property_readonly("provenance", [](const EncoderLut& l) {
        const auto& p = l.provenance();
        py::dict d;
        d["source_run"] = p.source_run;
        d["axis"] = p.axis;
        d["estimator"] = p.estimator;
        d["rate_reference"] = p.rate_reference;
        return d;
      });

  m.def("format_lut_csv", &imucal::format_lut_csv, py::arg("lut"), "The table as encoder-lut/1 CSV text.");
  m.def(
      "write_lut_csv", [](const std::string& p, const EncoderLut& l) { unwrap(imucal::write_lut_csv(p, l)); },
      py::arg("path"), py::arg("lut"));
  m.def(
      "read_lut_csv",
      [](const std::string& p, int n) { return std::make_shared<EncoderLut>(unwrap(imucal::read_lut_csv(p, n))); },
      py::arg("path"), py::arg("expected_counts_per_rev") = imucal::kEncoderCountsPerRev);
  m.def(
      "format_lut_c_header",
      [](const EncoderLut& l, const std::string& symbol) {
        imucal::LutHeaderOptions o;
        o.symbol = symbol;
        check_valid(o.validate());
        return imucal::format_lut_c_header(l, o);
      },
      py::arg("lut"), py::arg("symbol") = "encoder_lut",
      "The table as a C header for the servo firmware (int16 array, SIZE and CRC16 macros).");
  m.def(
      "read_lut_c_header",
      [](const std::string& p) { return std::make_shared<EncoderLut>(unwrap(imucal::read_lut_c_header(p))); },
      py::arg("path"));

  py::class_<imucal::EncoderLutEstimate>(m, "EncoderLutEstimate")
      .def_property_readonly(
          "estimator", [](const imucal::EncoderLutEstimate& e) { return std::string(imucal::to_string(e.estimator)); })
      .def_property_readonly("lut",
                             [](const imucal::EncoderLutEstimate& e) { return std::make_shared<EncoderLut>(e.lut); })
      .def_readonly("harmonics", &imucal::EncoderLutEstimate::harmonics)
      .def_readonly("model_residual_rms_deg", &imucal::EncoderLutEstimate::model_residual_rms_deg)
      .def_readonly("robust_sigma_deg", &imucal::EncoderLutEstimate::robust_sigma_deg)
      .def_readonly("iterations", &imucal::EncoderLutEstimate::iterations)
      .def_readonly("converged", &imucal::EncoderLutEstimate::converged)
      .def_readonly("rate_reference", &imucal::EncoderLutEstimate::rate_reference)
      .def_readonly("reference_ratio", &imucal::EncoderLutEstimate::reference_ratio);

  m.def(
      "estimate_lut",
      [](py::handle t_s, py::handle angle_deg, const std::string& estimator, py::object rate_reference_rad_s,
         const std::string& label, py::kwargs kw) {
        imucal::EncoderLutOptions o;
        apply_options(o, lut_setters(), kw, "estimate_lut");
        check_valid(o.validate());
        const auto e = imucal::parse_lut_estimator(estimator);
        if (!e) throw py::value_error("estimator must be seed or fourier, got '" + estimator + "'");
        const auto t = doubles(t_s, "t_s"), a = doubles(angle_deg, "angle_deg");
        std::optional<imucal::RateReference> ref;
        if (!rate_reference_rad_s.is_none())
          ref = imucal::RateReference{doubles(rate_reference_rad_s, "rate_reference_rad_s"), label};
        imucal::Result<imucal::EncoderLutEstimate> r;
        {
          py::gil_scoped_release unlocked;
          r = *e == imucal::LutEstimator::seed ? imucal::estimate_lut_seed(t, a, o, ref ? &*ref : nullptr)
                                               : imucal::estimate_lut_fourier(t, a, o, ref ? &*ref : nullptr);
        }
        return unwrap(std::move(r));
      },
      py::arg("t_s"), py::arg("angle_deg"), py::arg("estimator") = "fourier",
      py::arg("rate_reference_rad_s") = py::none(), py::arg("label") = "",
      "The encoder's correction table from one axis of a constant-rate run: t_s (s, increasing), angle_deg (raw "
      "readings, deg), estimator fourier or seed, optionally a rate reference (rad/s per sample, e.g. a gyro "
      "about the turning axis) and its label; options as imucal::EncoderLutOptions (harmonics 8, ...).");
  m.def(
      "apply_lut_to_angles",
      [](py::handle angle_deg, const EncoderLut& lut) {
        auto v = doubles(angle_deg, "angle_deg");
        imucal::apply_lut_to_angles(v, lut);
        return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
      },
      py::arg("angle_deg"), py::arg("lut"),
      "Encoder angles (deg) corrected with the table (a new array; NaN stays NaN).");
  m.def("datasheet_gyro_scale_rad_s", &imucal::datasheet_gyro_scale_rad_s, py::arg("sensor"));
}

}  // namespace gimbalcal_py
