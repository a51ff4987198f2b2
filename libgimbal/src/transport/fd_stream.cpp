#include "transport/fd_stream.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

namespace gimbal::detail {

std::string errno_text(const char* what, int err) { return fmt::format("{}: {}", what, std::strerror(err)); }

FdStream::FdStream(int fd, std::string name)
    : fd_(fd), wake_fd_(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)), name_(std::move(name)), clock_(steady_clock()) {}

FdStream::~FdStream() {
  close();
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

bool FdStream::enter() noexcept {
  std::lock_guard lock(mutex_);
  if (closed_.load()) return false;
  ++in_flight_;
  return true;
}

void FdStream::leave() noexcept {
  {
    std::lock_guard lock(mutex_);
    --in_flight_;
  }
  idle_.notify_all();
}

void FdStream::close() noexcept {
  std::unique_lock lock(mutex_);
  if (closed_.exchange(true)) return;
  if (wake_fd_ >= 0) {
    const std::uint64_t one = 1;
    [[maybe_unused]] auto n = ::write(wake_fd_, &one, sizeof one);
  }
  idle_.wait(lock, [&] { return in_flight_ == 0; });
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

int FdStream::wait(short events, std::int64_t deadline_ns) const {
  for (;;) {
    const std::int64_t remaining_ns = deadline_ns - clock_.now_ns();
    timespec ts{};
    if (remaining_ns > 0) {
      ts.tv_sec = static_cast<time_t>(remaining_ns / 1'000'000'000);
      ts.tv_nsec = static_cast<long>(remaining_ns % 1'000'000'000);
    }
    pollfd fds[2] = {{fd_, events, 0}, {wake_fd_, POLLIN, 0}};
    const int n = ::ppoll(fds, wake_fd_ >= 0 ? 2 : 1, &ts, nullptr);
    if (n < 0) {
      if (errno == EINTR) continue;
      return -2;
    }
    if (n == 0) return 0;
    if (wake_fd_ >= 0 && (fds[1].revents & POLLIN)) return -1;
    return fds[0].revents;
  }
}

namespace {
bool is_hangup_errno(int err) { return err == EIO || err == ENXIO || err == ENODEV || err == EPIPE; }
}  // namespace

Result<std::size_t> FdStream::read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) {
  if (!enter()) return imucal::fail(Errc::io_error, "read on a closed stream", name_);
  struct Leave {
    FdStream* s;
    ~Leave() { s->leave(); }
  } guard{this};
  if (buf.empty()) return std::size_t{0};
  int empty_reads = 0;
  for (;;) {
    const int revents = wait(POLLIN, deadline_ns);
    if (revents == 0) return std::size_t{0};
    if (revents == -1) return imucal::fail(Errc::io_error, "stream closed while reading", name_);
    if (revents == -2) return imucal::fail(Errc::io_error, errno_text("poll", errno), name_);
    if (revents & POLLNVAL) return imucal::fail(Errc::io_error, "poll: invalid descriptor", name_);
    const ssize_t n = ::read(fd_, buf.data(), buf.size());
    if (n > 0) {
      rx_bytes_ += static_cast<std::uint64_t>(n);
      return static_cast<std::size_t>(n);
    }
    if (n == 0) {
      // A hung-up tty reads 0 and polls POLLHUP; with VMIN=VTIME=0 an idle tty
      // also reads 0, so 0 alone is not proof.
      if ((revents & (POLLHUP | POLLERR)) || ++empty_reads > 100)
        return imucal::fail(Errc::link_lost, "hangup: the other end closed or the device vanished", name_);
      continue;
    }
    const int err = errno;
    if (err == EAGAIN || err == EINTR) continue;
    if (is_hangup_errno(err)) return imucal::fail(Errc::link_lost, errno_text("hangup (read)", err), name_);
    return imucal::fail(Errc::io_error, errno_text("read", err), name_);
  }
}

Result<void> FdStream::write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) {
  if (!enter()) return imucal::fail(Errc::io_error, "write on a closed stream", name_);
  struct Leave {
    FdStream* s;
    ~Leave() { s->leave(); }
  } guard{this};
  std::size_t off = 0;
  while (off < data.size()) {
    const ssize_t n = ::write(fd_, data.data() + off, data.size() - off);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
      tx_bytes_ += static_cast<std::uint64_t>(n);
      continue;
    }
    const int err = n < 0 ? errno : EAGAIN;
    if (err == EINTR) continue;
    if (is_hangup_errno(err)) return imucal::fail(Errc::link_lost, errno_text("hangup (write)", err), name_);
    if (err != EAGAIN) return imucal::fail(Errc::io_error, errno_text("write", err), name_);
    const int revents = wait(POLLOUT, deadline_ns);
    if (revents == 0)
      return imucal::fail(Errc::timeout, fmt::format("write timed out after {} of {} bytes", off, data.size()), name_);
    if (revents == -1) return imucal::fail(Errc::io_error, "stream closed while writing", name_);
    if (revents == -2) return imucal::fail(Errc::io_error, errno_text("poll", errno), name_);
    if ((revents & (POLLHUP | POLLERR)) && !(revents & POLLOUT))
      return imucal::fail(Errc::link_lost, "hangup: the other end closed or the device vanished", name_);
  }
  return {};
}

}  // namespace gimbal::detail
