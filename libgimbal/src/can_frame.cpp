#include <cstdio>
#include <gimbal/can_frame.hpp>

namespace gimbal {

std::string to_string(const CanFrame& f) {
  char buf[40];
  int n = f.extended ? std::snprintf(buf, sizeof buf, "%08X#", static_cast<unsigned>(f.id))
                     : std::snprintf(buf, sizeof buf, "%03X#", static_cast<unsigned>(f.id));
  std::string s(buf, static_cast<std::size_t>(n));
  if (f.remote) return s + "R";
  static constexpr char kHex[] = "0123456789ABCDEF";
  for (int i = 0; i < f.dlc && i < 8; ++i) {
    s += kHex[f.data[i] >> 4];
    s += kHex[f.data[i] & 15];
  }
  return s;
}

namespace {
int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}
}  // namespace

std::optional<CanFrame> parse_can_frame(std::string_view text) {
  const auto hash = text.find('#');
  if (hash == std::string_view::npos || (hash != 3 && hash != 8)) return std::nullopt;
  CanFrame f;
  f.extended = hash == 8;
  std::uint32_t id = 0;
  for (std::size_t i = 0; i < hash; ++i) {
    const int v = hex_value(text[i]);
    if (v < 0) return std::nullopt;
    id = id << 4 | static_cast<std::uint32_t>(v);
  }
  if (id > (f.extended ? 0x1FFFFFFFu : 0x7FFu)) return std::nullopt;
  f.id = id;
  const std::string_view data = text.substr(hash + 1);
  if (data == "R") {
    f.remote = true;
    return f;
  }
  if (data.size() % 2 || data.size() > 16) return std::nullopt;
  for (std::size_t i = 0; i < data.size(); i += 2) {
    const int hi = hex_value(data[i]), lo = hex_value(data[i + 1]);
    if (hi < 0 || lo < 0) return std::nullopt;
    f.data[i / 2] = static_cast<std::uint8_t>(hi << 4 | lo);
  }
  f.dlc = static_cast<std::uint8_t>(data.size() / 2);
  return f;
}

}  // namespace gimbal
