#pragma once
// The pure half of the SocketCAN transport: conversions between gimbal types
// and the kernel's structs (linux/can.h), error-frame classification and cmsg
// parsing. Header-only and free of sockets, so it is unit-tested on kernels
// without AF_CAN.

#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <vector>

#include <gimbal/frame_bus.hpp>

namespace gimbal::detail::socketcan {

// Error classes subscribed with CAN_RAW_ERR_FILTER. CAN_ERR_PROT and
// CAN_ERR_BUSERROR (per-bit errors) are left out: they can flood the socket.
constexpr can_err_mask_t kErrorMask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED;

inline can_filter to_kernel_filter(const CanFilter& f) {
  can_filter k{};
  k.can_id = (f.id & CAN_EFF_MASK) | (f.extended ? CAN_EFF_FLAG : 0u) | (f.invert ? CAN_INV_FILTER : 0u);
  k.can_mask = (f.mask & CAN_EFF_MASK) | (f.match_format ? CAN_EFF_FLAG : 0u);
  return k;
}

inline std::vector<can_filter> to_kernel_filters(std::span<const CanFilter> filters) {
  std::vector<can_filter> out;
  out.reserve(filters.size());
  for (const CanFilter& f : filters) out.push_back(to_kernel_filter(f));
  return out;
}

inline can_frame to_kernel_frame(const CanFrame& f) {
  can_frame k{};
  k.can_id = f.extended ? ((f.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f.id & CAN_SFF_MASK);
  if (f.remote) k.can_id |= CAN_RTR_FLAG;
  k.len = std::min<std::uint8_t>(f.dlc, CAN_MAX_DLEN);
  if (!f.remote) std::memcpy(k.data, f.data.data(), k.len);
  return k;
}

inline bool is_error_frame(const can_frame& k) noexcept { return (k.can_id & CAN_ERR_FLAG) != 0; }

inline CanFrame from_kernel_frame(const can_frame& k) {
  CanFrame f;
  f.extended = (k.can_id & CAN_EFF_FLAG) != 0;
  f.remote = (k.can_id & CAN_RTR_FLAG) != 0;
  f.id = k.can_id & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  f.dlc = std::min<std::uint8_t>(k.len, CAN_MAX_DLEN);
  if (!f.remote) std::memcpy(f.data.data(), k.data, f.dlc);
  return f;
}

// One count per class the error frame reports (a frame may carry several).
inline CanErrorCounts classify_error_frame(const can_frame& k) {
  CanErrorCounts c;
  if (!is_error_frame(k)) return c;
  const canid_t bits = k.can_id & CAN_ERR_MASK;
  if (bits & CAN_ERR_TX_TIMEOUT) ++c.tx_timeout;
  if (bits & CAN_ERR_CRTL) ++c.controller;
  if (bits & CAN_ERR_ACK) ++c.no_ack;
  if (bits & CAN_ERR_BUSOFF) ++c.bus_off;
  if (bits & CAN_ERR_RESTARTED) ++c.restarted;
  return c;
}

inline void add(CanErrorCounts& to, const CanErrorCounts& c) {
  to.tx_timeout += c.tx_timeout;
  to.controller += c.controller;
  to.no_ack += c.no_ack;
  to.bus_off += c.bus_off;
  to.restarted += c.restarted;
}

// What recvmsg() delivered beside the frame.
struct RxMeta {
  std::optional<std::int64_t> t_realtime_ns;  // SO_TIMESTAMPNS / SO_TIMESTAMP: CLOCK_REALTIME
  std::optional<std::uint32_t> rxq_drops;     // SO_RXQ_OVFL: frames dropped since the socket opened
};

inline RxMeta parse_rx_cmsgs(const msghdr& msg) {
  RxMeta meta;
  // CMSG_NXTHDR takes a non-const msghdr* for historical reasons; it does not write.
  auto* m = const_cast<msghdr*>(&msg);
  for (cmsghdr* c = CMSG_FIRSTHDR(m); c != nullptr; c = CMSG_NXTHDR(m, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS && c->cmsg_len >= CMSG_LEN(sizeof(timespec))) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      meta.t_realtime_ns = std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
    } else if (c->cmsg_type == SCM_TIMESTAMP && c->cmsg_len >= CMSG_LEN(sizeof(timeval))) {
      timeval tv{};
      std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
      meta.t_realtime_ns = std::int64_t{tv.tv_sec} * 1'000'000'000 + std::int64_t{tv.tv_usec} * 1000;
    } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
      std::uint32_t drops = 0;
      std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
      meta.rxq_drops = drops;
    }
  }
  return meta;
}

// Kernel receive stamps are wall-clock; sessions use CLOCK_MONOTONIC. The
// offset between the two is taken at receive time (a wall-clock step between
// the stamp and now shifts the result by that step).
inline std::int64_t realtime_to_monotonic(std::int64_t t_realtime_ns, std::int64_t realtime_now_ns,
                                          std::int64_t monotonic_now_ns) {
  return t_realtime_ns - (realtime_now_ns - monotonic_now_ns);
}

}  // namespace gimbal::detail::socketcan
