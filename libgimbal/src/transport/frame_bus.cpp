#include <gimbal/frame_bus.hpp>
#include <gimbal/socketcan.hpp>

#include <array>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

namespace gimbal {
namespace {
constexpr std::array<std::pair<CanErrorClass, std::string_view>, 5> kErrorClassNames = {{
    {CanErrorClass::tx_timeout, "tx_timeout"},
    {CanErrorClass::controller, "controller"},
    {CanErrorClass::no_ack, "no_ack"},
    {CanErrorClass::bus_off, "bus_off"},
    {CanErrorClass::restarted, "restarted"},
}};
constexpr std::size_t kInterfaceNameMax = 15;  // IFNAMSIZ - 1 on Linux
}  // namespace

FrameBus::~FrameBus() = default;

std::string_view to_string(CanErrorClass c) noexcept {
  for (const auto& [value, name] : kErrorClassNames)
    if (value == c) return name;
  return "unknown";
}

std::optional<CanErrorClass> parse_can_error_class(std::string_view s) noexcept {
  for (const auto& [value, name] : kErrorClassNames)
    if (name == s) return value;
  return std::nullopt;
}

void check_frame(const CanFrame& f) {
  if (f.dlc > 8) throw std::invalid_argument(fmt::format("CAN frame dlc {} > 8", f.dlc));
  const std::uint32_t max_id = f.extended ? 0x1FFFFFFFu : 0x7FFu;
  if (f.id > max_id)
    throw std::invalid_argument(
        fmt::format("CAN id 0x{:X} does not fit a {} frame", f.id, f.extended ? "29-bit" : "11-bit"));
}

std::optional<std::string> SocketCanOptions::validate() const {
  if (interface.empty()) return "interface name is empty (e.g. can0, vcan0)";
  if (interface.size() > kInterfaceNameMax)
    return fmt::format("interface name '{}' is longer than {} characters", interface, kInterfaceNameMax);
  if (interface.find('/') != std::string::npos || interface.find(' ') != std::string::npos)
    return fmt::format("interface name '{}' contains '/' or a space", interface);
  if (receive_buffer_bytes < 0) return "receive_buffer_bytes must be >= 0 (0: kernel default)";
  return std::nullopt;
}

}  // namespace gimbal
