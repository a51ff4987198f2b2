#include <gimbal/socketcan.hpp>

#include <net/if.h>
#include <linux/can/raw.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include <fmt/format.h>

#include "transport/socketcan/socketcan_codec.hpp"

namespace gimbal {
namespace {

namespace sc = detail::socketcan;

static_assert(IFNAMSIZ == 16, "SocketCanOptions::validate() assumes IFNAMSIZ 16");

std::string errno_text(const char* what, int err) { return fmt::format("{}: {}", what, std::strerror(err)); }

std::int64_t clock_ns(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

imucal::Error socket_error(int err) {
  if (err == EAFNOSUPPORT)
    return imucal::fail(Errc::unavailable, "SocketCAN unavailable: this kernel has no AF_CAN support (EAFNOSUPPORT)")
        .error();
  if (err == EPROTONOSUPPORT)
    return imucal::fail(Errc::unavailable, "SocketCAN unavailable: this kernel has AF_CAN but no CAN_RAW (load can_raw)")
        .error();
  return imucal::fail(Errc::io_error, errno_text("socket(PF_CAN, SOCK_RAW, CAN_RAW)", err)).error();
}

class SocketCanBus final : public FrameBus {
 public:
  SocketCanBus(int fd, std::string name)
      : fd_(fd), wake_fd_(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)), name_(std::move(name)) {}
  ~SocketCanBus() override {
    close();
    if (wake_fd_ >= 0) ::close(wake_fd_);
  }

  Result<void> send(const CanFrame& frame) override {
    check_frame(frame);
    Use use(*this);
    if (!use.ok) return fail(Errc::io_error, "send on a closed CAN socket");
    const can_frame k = sc::to_kernel_frame(frame);
    for (;;) {
      const ssize_t n = ::write(fd_, &k, sizeof k);
      if (n == static_cast<ssize_t>(sizeof k)) {
        ++tx_;
        return {};
      }
      const int err = n < 0 ? errno : EIO;
      if (err == EINTR) continue;
      // ENOBUFS: the interface's tx queue is full (a CAN socket never blocks on it).
      if (err == ENOBUFS || err == EAGAIN) {
        ++tx_busy_;
        return fail(Errc::busy, "CAN transmit queue full (ENOBUFS): back off and retry");
      }
      if (err == ENETDOWN || err == ENODEV || err == ENXIO)
        return fail(Errc::link_lost, errno_text("CAN interface went away or down", err));
      return fail(Errc::io_error, errno_text("write(CAN)", err));
    }
  }

  Result<std::optional<CanFrame>> receive(std::int64_t deadline_ns) override {
    Use use(*this);
    if (!use.ok) return fail(Errc::io_error, "receive on a closed CAN socket");
    for (;;) {
      const std::int64_t remaining_ns = deadline_ns - clock_.now_ns();
      timespec ts{};
      if (remaining_ns > 0) {
        ts.tv_sec = static_cast<time_t>(remaining_ns / 1'000'000'000);
        ts.tv_nsec = static_cast<long>(remaining_ns % 1'000'000'000);
      }
      pollfd fds[2] = {{fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
      const int pr = ::ppoll(fds, 2, &ts, nullptr);
      if (pr < 0) {
        if (errno == EINTR) continue;
        return fail(Errc::io_error, errno_text("poll(CAN)", errno));
      }
      if (pr == 0) return std::optional<CanFrame>{};
      if (fds[1].revents & POLLIN) return fail(Errc::io_error, "CAN socket closed while receiving");

      can_frame k{};
      iovec iov{&k, sizeof k};
      alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t)) + 64];
      msghdr msg{};
      msg.msg_iov = &iov;
      msg.msg_iovlen = 1;
      msg.msg_control = control;
      msg.msg_controllen = sizeof control;
      const ssize_t n = ::recvmsg(fd_, &msg, 0);
      if (n < 0) {
        const int err = errno;
        if (err == EAGAIN || err == EINTR) continue;
        if (err == ENETDOWN || err == ENODEV || err == ENXIO)
          return fail(Errc::link_lost, errno_text("CAN interface went away or down", err));
        return fail(Errc::io_error, errno_text("recvmsg(CAN)", err));
      }
      if (n < static_cast<ssize_t>(sizeof k)) continue;  // not a classic frame (CAN FD is not enabled)

      const sc::RxMeta meta = sc::parse_rx_cmsgs(msg);
      {
        std::lock_guard lock(stats_mutex_);
        if (meta.rxq_drops) stats_.rx_overflow_drops = *meta.rxq_drops;
        if (sc::is_error_frame(k)) {
          sc::add(stats_.errors, sc::classify_error_frame(k));
          continue;
        }
        ++stats_.rx_frames;
      }
      CanFrame f = sc::from_kernel_frame(k);
      f.t_ns = meta.t_realtime_ns ? sc::realtime_to_monotonic(*meta.t_realtime_ns, clock_ns(CLOCK_REALTIME),
                                                             clock_ns(CLOCK_MONOTONIC))
                                  : clock_.now_ns();
      return f;
    }
  }

  Result<void> set_filters(std::span<const CanFilter> filters) override {
    Use use(*this);
    if (!use.ok) return fail(Errc::io_error, "set_filters on a closed CAN socket");
    return apply_filters(fd_, filters, name_);
  }

  FrameBusStats stats() const override {
    std::lock_guard lock(stats_mutex_);
    FrameBusStats s = stats_;
    s.tx_frames = tx_.load();
    s.tx_busy = tx_busy_.load();
    return s;
  }

  Clock& clock() const override { return clock_; }

  void close() noexcept override {
    std::unique_lock lock(mutex_);
    if (closed_) return;
    closed_ = true;
    const std::uint64_t one = 1;
    [[maybe_unused]] auto n = ::write(wake_fd_, &one, sizeof one);
    idle_.wait(lock, [&] { return in_flight_ == 0; });
    ::close(fd_);
    fd_ = -1;
  }

  static Result<void> apply_filters(int fd, std::span<const CanFilter> filters, const std::string& name) {
    const auto k = sc::to_kernel_filters(filters);
    // An empty list (nullptr, 0) makes the socket receive no data frames at all.
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, k.empty() ? nullptr : k.data(),
                     static_cast<socklen_t>(k.size() * sizeof(can_filter))) != 0)
      return imucal::fail(Errc::io_error, errno_text("setsockopt(CAN_RAW_FILTER)", errno), name);
    return {};
  }

 private:
  // Keeps fd_ open while a call uses it (close() waits), so a close from
  // another thread never races a reused descriptor number.
  struct Use {
    explicit Use(SocketCanBus& b) : bus(b) {
      std::lock_guard lock(bus.mutex_);
      ok = !bus.closed_;
      if (ok) ++bus.in_flight_;
    }
    ~Use() {
      if (!ok) return;
      {
        std::lock_guard lock(bus.mutex_);
        --bus.in_flight_;
      }
      bus.idle_.notify_all();
    }
    SocketCanBus& bus;
    bool ok = false;
  };

  std::unexpected<Error> fail(Errc code, std::string message) const { return imucal::fail(code, std::move(message), name_); }

  int fd_;
  int wake_fd_;
  std::string name_;
  mutable SteadyClock clock_;
  std::mutex mutex_;
  std::condition_variable idle_;
  bool closed_ = false;
  int in_flight_ = 0;
  mutable std::mutex stats_mutex_;
  FrameBusStats stats_;
  std::atomic<std::uint64_t> tx_{0}, tx_busy_{0};
};

}  // namespace

Result<void> socketcan_probe() {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return std::unexpected(socket_error(errno));
  ::close(fd);
  return {};
}

Result<std::unique_ptr<FrameBus>> open_socketcan(const SocketCanOptions& options) {
  if (auto problem = options.validate()) throw std::invalid_argument("SocketCanOptions: " + *problem);
  const std::string& name = options.interface;
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    Error e = socket_error(errno);
    e.file = name;
    return std::unexpected(std::move(e));
  }
  auto bus = std::make_unique<SocketCanBus>(fd, name);  // owns fd from here
  auto fail_errno = [&](const char* what) { return imucal::fail(Errc::io_error, errno_text(what, errno), name); };

  const unsigned ifindex = ::if_nametoindex(name.c_str());
  if (ifindex == 0)
    return imucal::fail(Errc::unavailable, fmt::format("no network interface '{}' (ENODEV)", name), name);

  if (auto r = SocketCanBus::apply_filters(fd, options.filters, name); !r) return std::unexpected(r.error());
  const can_err_mask_t err_mask = sc::kErrorMask;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0)
    return fail_errno("setsockopt(CAN_RAW_ERR_FILTER)");
  const int loopback = options.loopback ? 1 : 0;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_LOOPBACK, &loopback, sizeof loopback) != 0)
    return fail_errno("setsockopt(CAN_RAW_LOOPBACK)");
  const int own = options.receive_own ? 1 : 0;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own) != 0)
    return fail_errno("setsockopt(CAN_RAW_RECV_OWN_MSGS)");
  const int on = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) != 0)
    return fail_errno("setsockopt(SO_TIMESTAMPNS)");
  if (::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) return fail_errno("setsockopt(SO_RXQ_OVFL)");
  if (options.receive_buffer_bytes > 0 &&
      ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &options.receive_buffer_bytes, sizeof options.receive_buffer_bytes) != 0)
    return fail_errno("setsockopt(SO_RCVBUF)");

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const int err = errno;
    if (err == ENODEV || err == ENXIO)
      return imucal::fail(Errc::unavailable, fmt::format("no CAN interface '{}' (ENODEV)", name), name);
    return imucal::fail(Errc::io_error, errno_text("bind(AF_CAN)", err), name);
  }
  return std::unique_ptr<FrameBus>(std::move(bus));
}

}  // namespace gimbal
