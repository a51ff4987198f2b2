// Fuzz target: the calibration JSON reader.
#include <cstddef>
#include <cstdint>
#include <imucal/calibration.hpp>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto cal = imucal::parse_calibration(text, "fuzz.json");
  if (cal) {
    auto again = imucal::parse_calibration(imucal::format_calibration(*cal), "again.json");
    if (!again || again->sensors.size() != cal->sensors.size()) __builtin_trap();
  }
  return 0;
}
