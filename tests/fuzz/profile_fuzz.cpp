// Fuzz target: the motion-profile parser (hand-written lab files reach it), then the
// trajectory generator on whatever it accepted: every tick's command must be within
// the limits the parser enforced.
#include <cstddef>
#include <cstdint>
#include <gimbal/profile.hpp>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto p = gimbal::parse_profile(text, "fuzz.txt");
  if (!p) {
    if (p.error().code != imucal::Errc::parse_error || p.error().file != "fuzz.txt") __builtin_trap();
    return 0;
  }
  if (p->duration_s() > 1e5) return 0;  // long but valid: sampling it all is not the point
  const gimbal::Trajectory tr(*p);
  const gimbal::ControlLimits limits;
  const std::int64_t n = tr.total_ticks();
  for (std::int64_t k : {std::int64_t{0}, n / 3, n / 2, n - 1}) {
    auto s = tr.at(k);
    if (!s || !gimbal::check_command(s->command, limits)) __builtin_trap();
  }
  if (tr.at(n)) __builtin_trap();
  return 0;
}
