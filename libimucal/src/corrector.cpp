#include <imucal/corrector.hpp>

namespace imucal {

ImuCorrector::ImuCorrector(const Calibration& c) {
  for (const auto& [name, s] : c.sensors) {
    const int i = slot(name);
    if (i < 0) continue;
    M_[i] = s.map.M;
    b_[i] = s.map.b;
    tau_[i] = s.time_offset_s;
    present_[i] = true;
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
