#pragma once
// Device URIs: how tools, config files and GIMBAL_DEVICE name a gimbal link,
// and the factory that opens the transport behind one. Accepted forms:
//   serial:/dev/ttyUSB0[@BAUD]   a tty (USB-serial gateway, PTY slave)
//   /dev/ttyUSB0[@BAUD]          the same, bare
//   ftdi:SERIALNO[@BAUD]         an FTDI gateway by USB serial number, resolved to its tty
//   socketcan:can0               a SocketCAN interface (bitrate is link configuration, not part of the URI)
//   sim  |  pty                  the virtual gimbal, in-process or served on a PTY (opened by that layer)
//   replay:run.log               a recorded run (opened by the replay layer)
// BAUD defaults to 115200 (the gateway's UART rate) and must be a standard rate;
// the last '@' of a serial or ftdi URI always starts the baud.

#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <gimbal/byte_stream.hpp>
#include <gimbal/export.hpp>
#include <gimbal/frame_bus.hpp>
#include <gimbal/serial_port.hpp>
#include <gimbal/usb_enumerate.hpp>

namespace gimbal {

enum class DeviceKind { serial, ftdi, socketcan, sim, pty, replay };
GIMBAL_EXPORT std::string_view to_string(DeviceKind k) noexcept;
GIMBAL_EXPORT std::optional<DeviceKind> parse_device_kind(std::string_view s) noexcept;

constexpr int kDefaultGatewayBaud = 115200;

struct DeviceUri {
  DeviceKind kind = DeviceKind::sim;
  // serial: tty path; ftdi: USB serial number; socketcan: interface; replay: file; sim/pty: "".
  std::string target;
  int baud = kDefaultGatewayBaud;  // serial and ftdi only
  bool baud_given = false;         // whether the text named a baud

  friend bool operator==(const DeviceUri&, const DeviceUri&) = default;
};

// Errc::parse_error with a message that lists the accepted forms.
GIMBAL_EXPORT Result<DeviceUri> parse_device_uri(std::string_view text);
// Canonical text: parse_device_uri(to_string(u)) == u.
GIMBAL_EXPORT std::string to_string(const DeviceUri& uri);
// The accepted forms, one per line, for --help texts.
GIMBAL_EXPORT std::string_view device_uri_forms() noexcept;

struct DeviceOpenOptions {
  SerialOptions serial;       // its baud is replaced by the URI's
  UsbEnumerateOptions usb;    // for ftdi: resolution
};

// The tty of the FTDI gateway with this serial number (its first interface).
// Errc::unavailable when no such gateway (the message lists those found) or it has no tty.
GIMBAL_EXPORT Result<std::string> resolve_ftdi_tty(std::string_view serial, const UsbEnumerateOptions& usb = {});

// Opens serial and ftdi URIs as a SerialPort. Other kinds: Errc::unsupported
// saying which layer opens them (socketcan → open_frame_bus()).
GIMBAL_EXPORT Result<std::unique_ptr<ByteStream>> open_byte_stream(const DeviceUri& uri,
                                                                   const DeviceOpenOptions& options = {});
// Opens socketcan URIs (see open_socketcan()). Other kinds: Errc::unsupported.
GIMBAL_EXPORT Result<std::unique_ptr<FrameBus>> open_frame_bus(const DeviceUri& uri);

}  // namespace gimbal
