#include <gimbal/usb_enumerate.hpp>

#include <libusb.h>

#include <algorithm>
#include <memory>

#include <fmt/format.h>

namespace gimbal {
namespace {

std::string port_path_of(libusb_device* dev) {
  std::uint8_t ports[8] = {};
  const int n = libusb_get_port_numbers(dev, ports, static_cast<int>(sizeof ports));
  std::string path = std::to_string(libusb_get_bus_number(dev));
  for (int i = 0; i < n; ++i) path += (i == 0 ? "-" : ".") + std::to_string(ports[i]);
  return path;
}

}  // namespace

imucal::Result<std::vector<UsbGateway>> enumerate_gateways(const UsbEnumerateOptions& options) {
  libusb_context* raw_ctx = nullptr;
  // Without usbfs (containers) libusb cannot start; sysfs still knows the devices.
  if (libusb_init(&raw_ctx) != 0) return enumerate_gateways_sysfs(options.sysfs_root);
  const std::unique_ptr<libusb_context, void (*)(libusb_context*)> ctx(raw_ctx, libusb_exit);

  libusb_device** list = nullptr;
  const ssize_t count = libusb_get_device_list(ctx.get(), &list);
  if (count < 0) return enumerate_gateways_sysfs(options.sysfs_root);
  const std::unique_ptr<libusb_device*, void (*)(libusb_device**)> guard(list,
                                                                        [](libusb_device** l) { libusb_free_device_list(l, 1); });

  std::vector<UsbGateway> out;
  for (ssize_t i = 0; i < count; ++i) {
    libusb_device* dev = list[i];
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(dev, &desc) != 0 || !is_ftdi_gateway(desc.idVendor, desc.idProduct)) continue;
    UsbGateway g;
    g.vendor_id = desc.idVendor;
    g.product_id = desc.idProduct;
    g.port_path = port_path_of(dev);
    if (desc.iSerialNumber != 0) {
      libusb_device_handle* h = nullptr;
      const int rc = libusb_open(dev, &h);
      if (rc == 0) {
        unsigned char buf[128] = {};
        const int n = libusb_get_string_descriptor_ascii(h, desc.iSerialNumber, buf, sizeof buf);
        if (n > 0)
          g.serial.assign(reinterpret_cast<const char*>(buf), static_cast<std::size_t>(n));
        else
          g.problem = fmt::format("cannot read the serial number: {}", libusb_strerror(n));
        libusb_close(h);
      } else {
        g.problem = rc == LIBUSB_ERROR_ACCESS
                        ? "no permission to open the device for its serial number (a udev rule grants it)"
                        : fmt::format("cannot open the device for its serial number: {}", libusb_strerror(rc));
      }
    }
    if (g.serial.empty()) {
      // sysfs exposes the same string descriptor to everybody.
      for (const UsbGateway& s : enumerate_gateways_sysfs(options.sysfs_root))
        if (s.port_path == g.port_path && !s.serial.empty()) {
          g.serial = s.serial;
          g.problem.clear();
        }
    }
    g.tty_paths = usb_ttys(options.sysfs_root, g.port_path);
    if (g.tty_paths.empty() && g.problem.empty()) g.problem = "no tty: is the ftdi_sio driver loaded?";
    out.push_back(std::move(g));
  }
  std::sort(out.begin(), out.end(), [](const UsbGateway& a, const UsbGateway& b) { return a.port_path < b.port_path; });
  return out;
}

}  // namespace gimbal
