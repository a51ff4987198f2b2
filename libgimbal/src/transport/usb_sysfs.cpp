#include <gimbal/usb_enumerate.hpp>

#include <algorithm>
#include <array>
#include <charconv>
#include <fstream>
#include <optional>
#include <system_error>

namespace gimbal {
namespace fs = std::filesystem;

namespace {

constexpr std::array<std::uint16_t, 5> kFtdiProducts = {0x6001, 0x6015, 0x6010, 0x6011, 0x6014};

std::optional<std::string> read_line(const fs::path& p) {
  std::ifstream in(p);
  if (!in) return std::nullopt;
  std::string s;
  std::getline(in, s);
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

std::optional<std::uint16_t> read_hex16(const fs::path& p) {
  const auto s = read_line(p);
  if (!s || s->empty()) return std::nullopt;
  std::uint16_t v = 0;
  const auto [ptr, ec] = std::from_chars(s->data(), s->data() + s->size(), v, 16);
  if (ec != std::errc{} || ptr != s->data() + s->size()) return std::nullopt;
  return v;
}

std::vector<fs::path> sorted_children(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) out.push_back(it->path());
  std::sort(out.begin(), out.end());
  return out;
}

bool starts_with(std::string_view s, std::string_view prefix) { return s.substr(0, prefix.size()) == prefix; }

}  // namespace

std::span<const std::uint16_t> ftdi_gateway_product_ids() noexcept { return kFtdiProducts; }

bool is_ftdi_gateway(std::uint16_t vendor_id, std::uint16_t product_id) noexcept {
  return vendor_id == kFtdiVendorId &&
         std::find(kFtdiProducts.begin(), kFtdiProducts.end(), product_id) != kFtdiProducts.end();
}

std::string_view ftdi_model_name(std::uint16_t product_id) noexcept {
  switch (product_id) {
    case 0x6001: return "FT232R";
    case 0x6015: return "FT230X";
    case 0x6010: return "FT2232";
    case 0x6011: return "FT4232H";
    case 0x6014: return "FT232H";
    default: return "unknown";
  }
}

std::vector<std::string> usb_ttys(const fs::path& sysfs_root, std::string_view port_path) {
  std::vector<std::string> ttys;
  if (port_path.empty()) return ttys;
  const std::string prefix = std::string(port_path) + ":";
  std::error_code ec;
  for (const fs::path& iface : sorted_children(sysfs_root / "bus" / "usb" / "devices")) {
    if (!starts_with(iface.filename().string(), prefix)) continue;
    for (const fs::path& child : sorted_children(iface)) {
      const std::string name = child.filename().string();
      if (starts_with(name, "ttyUSB") && fs::is_directory(child, ec)) ttys.push_back("/dev/" + name);
    }
    for (const fs::path& child : sorted_children(iface / "tty"))
      if (starts_with(child.filename().string(), "tty")) ttys.push_back("/dev/" + child.filename().string());
  }
  return ttys;
}

std::vector<UsbGateway> enumerate_gateways_sysfs(const fs::path& sysfs_root) {
  std::vector<UsbGateway> out;
  for (const fs::path& dev : sorted_children(sysfs_root / "bus" / "usb" / "devices")) {
    const std::string name = dev.filename().string();
    if (name.find(':') != std::string::npos || starts_with(name, "usb")) continue;  // interfaces, root hubs
    const auto vid = read_hex16(dev / "idVendor");
    const auto pid = read_hex16(dev / "idProduct");
    if (!vid || !pid || !is_ftdi_gateway(*vid, *pid)) continue;
    UsbGateway g;
    g.vendor_id = *vid;
    g.product_id = *pid;
    g.serial = read_line(dev / "serial").value_or("");
    g.port_path = name;
    g.tty_paths = usb_ttys(sysfs_root, name);
    if (g.tty_paths.empty()) g.problem = "no tty: is the ftdi_sio driver loaded?";
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace gimbal
