#include <imucal/corrector.hpp>
#include <imucal/sensor_terms.hpp>

#include <cassert>
#include <stdexcept>
#include <string>

namespace imucal {

ImuCorrector::ImuCorrector(const Calibration& c) {
  for (const auto& [name, s] : c.sensors) {
    const auto found = slot(name);
    if (!found) continue;
    const int i = *found;
    M_[i] = s.map.M;
    b_[i] = s.map.b;
    tau_[i] = s.time_offset_s;
    present_[i] = true;
    unit_[i] = s.unit.empty() ? std::string(si_unit(s.kind)) : s.unit;
    G_[i].setZero();
    temp_degree_[i] = 0;
    auto t = sensor_terms(s, "sensors." + name);
    if (!t) throw std::invalid_argument("ImuCorrector: " + t.error().message);
    if (t->g_sensitivity) G_[i] = *t->g_sensitivity;
    if (const auto& tm = t->temperature) {
      static_assert(kMaxTemperatureDegree == 3, "TM_ and Tb_ hold kMaxTemperatureDegree coefficients");
      temp_degree_[i] = tm->degree();
      temp_ref_c_[i] = tm->reference_c;
      temp_min_c_[i] = tm->min_c;
      temp_max_c_[i] = tm->max_c;
      for (int d = 0; d < tm->degree(); ++d) {
        TM_[i][static_cast<std::size_t>(d)] = tm->matrix[static_cast<std::size_t>(d)];
        Tb_[i][static_cast<std::size_t>(d)] = tm->offset[static_cast<std::size_t>(d)];
      }
    }
  }
}

Result<ImuCorrector> ImuCorrector::load(const std::filesystem::path& path) {
  auto c = read_calibration(path);
  if (!c) return std::unexpected(c.error());
  return ImuCorrector(*c);
}

Result<int> ImuCorrector::slot(std::string_view sensor) {
  const auto all = known_sensors();
  assert(all.size() <= static_cast<std::size_t>(kSlots));
  std::string known;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (all[i].name == sensor) return static_cast<int>(i);
    known += (i ? ", " : "") + std::string(all[i].name);
  }
  return fail(Errc::invalid_data, "unknown sensor \"" + std::string(sensor) + "\" (known: " + known + ")");
}

}  // namespace imucal
