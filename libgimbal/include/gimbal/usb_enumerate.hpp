#pragma once
// Finding the USB-serial gateways (FTDI chips) attached to this machine, and
// the tty each one's kernel driver created, for `gimbal-ctl list` and for
// ftdi:SERIAL device URIs. Data always flows through the kernel driver and
// SerialPort; libusb only lists devices and reads serial numbers.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <gimbal/export.hpp>
#include <imucal/error.hpp>

namespace gimbal {

constexpr std::uint16_t kFtdiVendorId = 0x0403;

// FT232R (6001), FT230X/FT231X (6015), FT2232 (6010), FT4232H (6011), FT232H (6014).
GIMBAL_EXPORT std::span<const std::uint16_t> ftdi_gateway_product_ids() noexcept;
GIMBAL_EXPORT bool is_ftdi_gateway(std::uint16_t vendor_id, std::uint16_t product_id) noexcept;
// "FT232R", …; "unknown" for other ids.
GIMBAL_EXPORT std::string_view ftdi_model_name(std::uint16_t product_id) noexcept;

struct UsbGateway {
  std::uint16_t vendor_id = 0;
  std::uint16_t product_id = 0;
  std::string serial;                  // empty when the device has none or it could not be read
  std::string port_path;               // "<bus>-<port>[.<port>…]" as sysfs names it, e.g. "1-1.2"
  std::vector<std::string> tty_paths;  // "/dev/ttyUSB0", one per interface with a tty (FT2232: two)
  std::string problem;                 // why something is missing (e.g. no permission), else empty
};

struct UsbEnumerateOptions {
  std::filesystem::path sysfs_root = "/sys";  // tests point this at a fake tree
};

// The ttys of every interface of the USB device at `port_path`, in interface
// order: <sysfs_root>/bus/usb/devices/<port_path>:<cfg>.<if>/ttyUSB* (ftdi_sio,
// usb-serial) or …/tty/ttyACM* (cdc_acm). Empty when there is none.
GIMBAL_EXPORT std::vector<std::string> usb_ttys(const std::filesystem::path& sysfs_root,
                                                std::string_view port_path);

// FTDI gateways as sysfs lists them (idVendor, idProduct, serial files): no
// libusb, no permissions needed. Empty when the tree is missing.
GIMBAL_EXPORT std::vector<UsbGateway> enumerate_gateways_sysfs(const std::filesystem::path& sysfs_root);

// FTDI gateways via libusb, sorted by port_path; an empty list when none is
// plugged in (the CLI then says "no gateway found"). Per-device failures (no
// permission to open a device for its serial string) go to UsbGateway::problem,
// and the serial is then taken from sysfs. When libusb cannot start (no usbfs
// in a container) the sysfs listing is returned. Errc::unavailable only when
// the library was built without GIMBALCAL_WITH_LIBUSB.
GIMBAL_EXPORT imucal::Result<std::vector<UsbGateway>> enumerate_gateways(const UsbEnumerateOptions& options = {});

}  // namespace gimbal
