#include <imucal/corrector.hpp>
#include <imucal/sensor_terms.hpp>

#include <stdexcept>

namespace imucal {

ImuCorrector::ImuCorrector(const Calibration& c) {
  for (const auto& [name, s] : c.sensors) {
    const int i = slot(name);
    if (i < 0) continue;
    M_[i] = s.map.M;
    b_[i] = s.map.b;
    tau_[i] = s.time_offset_s;
    present_[i] = true;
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

int ImuCorrector::slot(std::string_view sensor) noexcept {
  const auto all = known_sensors();
  for (std::size_t i = 0; i < all.size() && i < static_cast<std::size_t>(kSlots); ++i)
    if (all[i].name == sensor) return static_cast<int>(i);
  return -1;
}

}  // namespace imucal
