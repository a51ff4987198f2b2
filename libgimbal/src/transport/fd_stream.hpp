#pragma once
// A ByteStream over a non-blocking tty descriptor (SerialPort, the PTY master).
// poll() waits with the deadline; an eventfd lets close() wake a blocked reader
// or writer in another thread, and the descriptor is closed only once no call
// is using it, so a racing close never hits a reused descriptor number.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <span>
#include <string>

#include <gimbal/byte_stream.hpp>

namespace gimbal::detail {

class FdStream {
 public:
  // Takes ownership of fd (already O_NONBLOCK). `name` goes into error messages.
  FdStream(int fd, std::string name);
  ~FdStream();
  FdStream(const FdStream&) = delete;
  FdStream& operator=(const FdStream&) = delete;

  Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns);
  Result<void> write(std::span<const std::uint8_t> data, std::int64_t deadline_ns);
  void close() noexcept;
  bool closed() const noexcept { return closed_.load(); }

  // The descriptor for ioctl()s; valid until close().
  int fd() const noexcept { return fd_; }
  std::uint64_t rx_bytes() const noexcept { return rx_bytes_.load(); }
  std::uint64_t tx_bytes() const noexcept { return tx_bytes_.load(); }
  const std::string& name() const noexcept { return name_; }
  Clock& clock() const noexcept { return clock_; }

 private:
  // Counts calls in flight; false when already closed.
  bool enter() noexcept;
  void leave() noexcept;
  // poll() on fd for `events` and on the wake eventfd. Returns revents of fd,
  // 0 on timeout, -1 when close() woke it, -2 on a poll error (errno set).
  int wait(short events, std::int64_t deadline_ns) const;

  int fd_ = -1;
  int wake_fd_ = -1;
  std::string name_;
  Clock& clock_;
  std::atomic<bool> closed_{false};
  std::mutex mutex_;
  std::condition_variable idle_;
  int in_flight_ = 0;
  std::atomic<std::uint64_t> rx_bytes_{0};
  std::atomic<std::uint64_t> tx_bytes_{0};
};

// "what: strerror(errno)".
std::string errno_text(const char* what, int err);

}  // namespace gimbal::detail
