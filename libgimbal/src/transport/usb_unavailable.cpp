// enumerate_gateways() when the library is built without GIMBALCAL_WITH_LIBUSB.
#include <gimbal/usb_enumerate.hpp>

#if !GIMBALCAL_WITH_LIBUSB

namespace gimbal {

imucal::Result<std::vector<UsbGateway>> enumerate_gateways(const UsbEnumerateOptions&) {
  return imucal::fail(imucal::Errc::unavailable,
                      "USB enumeration unavailable: built without GIMBALCAL_WITH_LIBUSB "
                      "(enumerate_gateways_sysfs() still lists gateways from sysfs)");
}

}  // namespace gimbal

#endif
