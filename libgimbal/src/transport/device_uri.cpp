#include <gimbal/device_uri.hpp>
#include <gimbal/socketcan.hpp>

#include <array>
#include <charconv>
#include <utility>

#include <fmt/format.h>

namespace gimbal {
namespace {

constexpr std::array<std::pair<DeviceKind, std::string_view>, 6> kKindNames = {{
    {DeviceKind::serial, "serial"},
    {DeviceKind::ftdi, "ftdi"},
    {DeviceKind::socketcan, "socketcan"},
    {DeviceKind::sim, "sim"},
    {DeviceKind::pty, "pty"},
    {DeviceKind::replay, "replay"},
}};

constexpr std::string_view kForms =
    "serial:/dev/ttyUSB0[@BAUD]\n"
    "/dev/ttyUSB0[@BAUD]\n"
    "ftdi:SERIALNO[@BAUD]\n"
    "socketcan:can0\n"
    "sim\n"
    "pty\n"
    "replay:run.log\n";

std::unexpected<Error> bad(std::string_view text, std::string_view why) {
  return imucal::fail(Errc::parse_error,
                      fmt::format("device '{}': {}; accepted forms: serial:/dev/ttyUSB0[@BAUD], /dev/ttyUSB0[@BAUD], "
                                  "ftdi:SERIALNO[@BAUD], socketcan:can0, sim, pty, replay:run.log",
                                  text, why));
}

// Splits "target@baud" when the part after the last '@' is all digits.
Result<DeviceUri> with_baud(std::string_view text, DeviceKind kind, std::string_view rest) {
  DeviceUri u;
  u.kind = kind;
  const auto at = rest.rfind('@');
  if (at != std::string_view::npos) {
    const std::string_view digits = rest.substr(at + 1);
    int baud = 0;
    const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), baud);
    if (digits.empty() || ec != std::errc{} || ptr != digits.data() + digits.size() || baud <= 0)
      return bad(text, fmt::format("'{}' is not a baud rate", digits));
    if (!SerialPort::is_supported_baud(baud))
      return bad(text, fmt::format("baud {} is not a standard rate (e.g. 115200, 500000, 1000000)", baud));
    u.baud = baud;
    u.baud_given = true;
    rest = rest.substr(0, at);
  }
  if (rest.empty()) return bad(text, kind == DeviceKind::ftdi ? "missing serial number" : "missing device path");
  u.target = std::string(rest);
  return u;
}

}  // namespace

std::string_view to_string(DeviceKind k) noexcept {
  for (const auto& [value, name] : kKindNames)
    if (value == k) return name;
  return "unknown";
}

std::optional<DeviceKind> parse_device_kind(std::string_view s) noexcept {
  for (const auto& [value, name] : kKindNames)
    if (name == s) return value;
  return std::nullopt;
}

std::string_view device_uri_forms() noexcept { return kForms; }

Result<DeviceUri> parse_device_uri(std::string_view text) {
  if (text.empty()) return bad(text, "empty");
  if (text.front() == '/' || text.starts_with("./") || text.starts_with("../"))
    return with_baud(text, DeviceKind::serial, text);
  const auto colon = text.find(':');
  const std::string_view scheme = text.substr(0, colon);
  const std::string_view rest = colon == std::string_view::npos ? std::string_view{} : text.substr(colon + 1);
  const auto kind = parse_device_kind(scheme);
  if (!kind) return bad(text, fmt::format("unknown kind '{}'", scheme));
  switch (*kind) {
    case DeviceKind::serial:
    case DeviceKind::ftdi:
      return with_baud(text, *kind, rest);
    case DeviceKind::socketcan: {
      if (rest.empty()) return bad(text, "missing interface name");
      if (rest.find('@') != std::string_view::npos)
        return bad(text, "the CAN bitrate is link configuration (ip link set can0 type can bitrate 1000000), "
                         "not part of the URI");
      SocketCanOptions o;
      o.interface = std::string(rest);
      if (auto problem = o.validate()) return bad(text, *problem);
      return DeviceUri{DeviceKind::socketcan, std::string(rest), kDefaultGatewayBaud, false};
    }
    case DeviceKind::sim:
    case DeviceKind::pty:
      if (!rest.empty()) return bad(text, fmt::format("'{}' takes no argument", scheme));
      return DeviceUri{*kind, {}, kDefaultGatewayBaud, false};
    case DeviceKind::replay:
      if (rest.empty()) return bad(text, "missing log file");
      return DeviceUri{DeviceKind::replay, std::string(rest), kDefaultGatewayBaud, false};
  }
  return bad(text, "unknown kind");
}

std::string to_string(const DeviceUri& u) {
  std::string s(to_string(u.kind));
  if (u.kind == DeviceKind::sim || u.kind == DeviceKind::pty) return s;
  s += ':';
  s += u.target;
  if (u.baud_given) s += fmt::format("@{}", u.baud);
  return s;
}

Result<std::string> resolve_ftdi_tty(std::string_view serial, const UsbEnumerateOptions& usb) {
  auto gateways = enumerate_gateways(usb);
  if (!gateways)
    return imucal::fail(gateways.error().code,
                        fmt::format("cannot look up FTDI gateway {}: {}", serial, gateways.error().message));
  std::string seen;
  for (const UsbGateway& g : *gateways) {
    if (g.serial == serial) {
      if (g.tty_paths.empty())
        return imucal::fail(Errc::unavailable,
                            fmt::format("FTDI gateway {} at USB {} has no tty ({})", serial, g.port_path, g.problem));
      return g.tty_paths.front();
    }
    seen += seen.empty() ? "" : ", ";
    seen += g.serial.empty() ? "(no serial)" : g.serial;
  }
  return imucal::fail(Errc::unavailable,
                      seen.empty() ? fmt::format("no FTDI gateway with serial number {}: no gateway found", serial)
                                   : fmt::format("no FTDI gateway with serial number {} (found: {})", serial, seen));
}

Result<std::unique_ptr<ByteStream>> open_byte_stream(const DeviceUri& uri, const DeviceOpenOptions& options) {
  std::string path;
  switch (uri.kind) {
    case DeviceKind::serial:
      path = uri.target;
      break;
    case DeviceKind::ftdi: {
      auto tty = resolve_ftdi_tty(uri.target, options.usb);
      if (!tty) return std::unexpected(tty.error());
      path = std::move(*tty);
      break;
    }
    case DeviceKind::socketcan:
      return imucal::fail(Errc::unsupported, "socketcan: is a CAN interface: open it with open_frame_bus()");
    case DeviceKind::sim:
    case DeviceKind::pty:
      return imucal::fail(Errc::unsupported,
                          fmt::format("{}: is the virtual gimbal; the simulation layer opens it", to_string(uri.kind)));
    case DeviceKind::replay:
      return imucal::fail(Errc::unsupported, "replay: is a recorded run; the replay layer opens it");
  }
  SerialOptions so = options.serial;
  so.baud = uri.baud;
  auto port = SerialPort::open(path, so);
  if (!port) return std::unexpected(port.error());
  return std::unique_ptr<ByteStream>(std::move(*port));
}

Result<std::unique_ptr<FrameBus>> open_frame_bus(const DeviceUri& uri) {
  if (uri.kind == DeviceKind::serial || uri.kind == DeviceKind::ftdi)
    return imucal::fail(Errc::unsupported,
                        fmt::format("{}: is a byte stream: open it with open_byte_stream()", to_string(uri.kind)));
  if (uri.kind != DeviceKind::socketcan)
    return imucal::fail(Errc::unsupported, fmt::format("{}: is not a CAN interface", to_string(uri.kind)));
  SocketCanOptions o;
  o.interface = uri.target;
  return open_socketcan(o);
}

}  // namespace gimbal
