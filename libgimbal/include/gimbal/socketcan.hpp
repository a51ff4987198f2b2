#pragma once
// SocketCAN (Linux CAN_RAW). Link configuration (bitrate, `ip link set up`)
// needs privileges and is left to tools; this only opens a socket on an
// interface that is already up.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gimbal/export.hpp>
#include <gimbal/frame_bus.hpp>

namespace gimbal {

struct SocketCanOptions {
  std::string interface;                        // "can0", "vcan0"
  std::vector<CanFilter> filters{CanFilter{}};  // CAN_RAW_FILTER; default: everything
  bool loopback = true;                         // CAN_RAW_LOOPBACK
  bool receive_own = false;                     // CAN_RAW_RECV_OWN_MSGS
  int receive_buffer_bytes = 0;                 // SO_RCVBUF; 0: the kernel's default
  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

// Opens a non-blocking CAN_RAW socket bound to options.interface, with error
// frames of the CanErrorClass kinds enabled, SO_TIMESTAMPNS and SO_RXQ_OVFL.
// Receive timestamps are the kernel's, converted to CLOCK_MONOTONIC.
// Errors: Errc::unavailable when the kernel has no AF_CAN (EAFNOSUPPORT), the
// interface does not exist (ENODEV), or the library was built without
// GIMBALCAL_WITH_SOCKETCAN; Errc::io_error otherwise. Throws
// std::invalid_argument when options fail validate().
GIMBAL_EXPORT Result<std::unique_ptr<FrameBus>> open_socketcan(const SocketCanOptions& options);

// Whether this kernel and build can create a CAN_RAW socket at all; the error
// says why not ("SocketCAN unavailable: this kernel has no AF_CAN support").
GIMBAL_EXPORT Result<void> socketcan_probe();

}  // namespace gimbal
