// open_socketcan() when the library is built without GIMBALCAL_WITH_SOCKETCAN.
#include <gimbal/socketcan.hpp>

#if !GIMBALCAL_WITH_SOCKETCAN

#include <stdexcept>

namespace gimbal {

Result<void> socketcan_probe() {
  return imucal::fail(Errc::unavailable, "SocketCAN unavailable: built without GIMBALCAL_WITH_SOCKETCAN");
}

Result<std::unique_ptr<FrameBus>> open_socketcan(const SocketCanOptions& options) {
  if (auto problem = options.validate()) throw std::invalid_argument("SocketCanOptions: " + *problem);
  return imucal::fail(Errc::unavailable, "SocketCAN unavailable: built without GIMBALCAL_WITH_SOCKETCAN",
                      options.interface);
}

}  // namespace gimbal

#endif
