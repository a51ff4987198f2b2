#pragma once
// A classic CAN frame (ISO 11898-1, ≤ 8 data bytes) as every CAN-side layer sees
// it: the protocol codec packs payloads into it, FrameBus transports carry it.
// Text notation, as can-utils writes it: "123#DEADBEEF" (11-bit id, 3 hex digits)
// or "1ABCDEF0#00" (29-bit id, 8 hex digits); "123#R" is a remote frame.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <gimbal/export.hpp>

namespace gimbal {

struct CanFrame {
  std::uint32_t id = 0;  // 11-bit, or 29-bit when `extended`
  bool extended = false;
  bool remote = false;
  std::uint8_t dlc = 0;  // 0..8
  std::array<std::uint8_t, 8> data{};
  std::int64_t t_ns = 0;  // receive timestamp (CLOCK_MONOTONIC or the transport's clock), 0 if unknown

  friend bool operator==(const CanFrame& a, const CanFrame& b) noexcept {
    if (a.id != b.id || a.extended != b.extended || a.remote != b.remote || a.dlc != b.dlc) return false;
    for (int i = 0; i < a.dlc && i < 8; ++i)
      if (a.data[i] != b.data[i]) return false;
    return true;  // timestamps are not part of a frame's identity
  }
};

// "id#hexdata" (can-utils notation).
GIMBAL_EXPORT std::string to_string(const CanFrame& f);
GIMBAL_EXPORT std::optional<CanFrame> parse_can_frame(std::string_view text);

}  // namespace gimbal
