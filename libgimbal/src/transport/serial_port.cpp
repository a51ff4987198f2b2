#include <gimbal/serial_port.hpp>

#include <fcntl.h>
#include <linux/serial.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <mutex>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "transport/fd_stream.hpp"

namespace gimbal {
namespace {

struct BaudEntry {
  int baud;
  speed_t code;
};

constexpr std::array kBauds = {
    BaudEntry{50, B50},           BaudEntry{75, B75},           BaudEntry{110, B110},
    BaudEntry{134, B134},         BaudEntry{150, B150},         BaudEntry{200, B200},
    BaudEntry{300, B300},         BaudEntry{600, B600},         BaudEntry{1200, B1200},
    BaudEntry{1800, B1800},       BaudEntry{2400, B2400},       BaudEntry{4800, B4800},
    BaudEntry{9600, B9600},       BaudEntry{19200, B19200},     BaudEntry{38400, B38400},
    BaudEntry{57600, B57600},     BaudEntry{115200, B115200},   BaudEntry{230400, B230400},
    BaudEntry{460800, B460800},   BaudEntry{500000, B500000},   BaudEntry{576000, B576000},
    BaudEntry{921600, B921600},   BaudEntry{1000000, B1000000}, BaudEntry{1152000, B1152000},
    BaudEntry{1500000, B1500000}, BaudEntry{2000000, B2000000}, BaudEntry{2500000, B2500000},
    BaudEntry{3000000, B3000000}, BaudEntry{3500000, B3500000}, BaudEntry{4000000, B4000000},
};

constexpr auto kBaudValues = [] {
  std::array<int, kBauds.size()> v{};
  for (std::size_t i = 0; i < kBauds.size(); ++i) v[i] = kBauds[i].baud;
  return v;
}();

const BaudEntry* find_baud(int baud) {
  const auto it = std::find_if(kBauds.begin(), kBauds.end(), [&](const BaudEntry& e) { return e.baud == baud; });
  return it == kBauds.end() ? nullptr : &*it;
}

}  // namespace

std::optional<std::string> SerialOptions::validate() const {
  if (baud <= 0) return fmt::format("baud must be positive (got {})", baud);
  return std::nullopt;
}

struct SerialPort::Impl {
  Impl(int fd, std::string p, int b) : stream(fd, p), path(std::move(p)), baud(b) {}
  detail::FdStream stream;
  std::string path;
  int baud;
  bool low_latency = false;
  // Released before the fd closes: unlocking a closed fd number could hit a reused one.
  std::mutex lock_mutex;
  std::optional<DeviceLock> lock;
  void unlock() noexcept {
    std::lock_guard g(lock_mutex);
    lock.reset();
  }
  ~Impl() { unlock(); }
};

namespace {
std::atomic<bool> g_lock_dir_warned{false};  // "not writable" is said once per process
}  // namespace

std::span<const int> SerialPort::supported_bauds() noexcept { return kBaudValues; }
bool SerialPort::is_supported_baud(int baud) noexcept { return find_baud(baud) != nullptr; }

Result<std::unique_ptr<SerialPort>> SerialPort::open(const std::string& path, const SerialOptions& options) {
  if (auto problem = options.validate()) throw std::invalid_argument("SerialOptions: " + *problem);
  const BaudEntry* speed = find_baud(options.baud);
  if (!speed)
    return imucal::fail(Errc::unsupported,
                        fmt::format("baud {} has no standard termios rate; use one of {}", options.baud,
                                    fmt::join(kBaudValues, ", ")),
                        path);

  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    if (err == ENOENT || err == ENODEV || err == ENXIO)
      return imucal::fail(Errc::unavailable, detail::errno_text("open (no such device: unplugged?)", err), path);
    if (err == EBUSY)
      return imucal::fail(Errc::io_error, detail::errno_text("open (held exclusively by another program)", err), path);
    if (err == EACCES)
      return imucal::fail(Errc::io_error, detail::errno_text("open (is the user in the dialout group?)", err), path);
    return imucal::fail(Errc::io_error, detail::errno_text("open", err), path);
  }
  // From here the Impl owns fd and closes it on every error path.
  auto impl = std::make_unique<Impl>(fd, path, options.baud);
  // Before the lock file and the termios calls, whose ENOTTY ("Inappropriate ioctl
  // for device") does not say that the path is simply not a serial port.
  if (!::isatty(fd)) return imucal::fail(Errc::unsupported, "not a serial port (TTY)", path);
  auto fail_errno = [&](const char* what) { return imucal::fail(Errc::io_error, detail::errno_text(what, errno), path); };

  if (options.lock) {
    auto lock = DeviceLock::acquire(fd, path, options.lock_options);
    if (!lock) return std::unexpected(lock.error());
    if (options.on_notice) {
      if (lock->stale_removed()) options.on_notice(*lock->stale_removed());
      if (lock->warning() && !g_lock_dir_warned.exchange(true)) options.on_notice(*lock->warning());
    }
    impl->lock = std::move(*lock);
  }
  if (options.exclusive && ::ioctl(fd, TIOCEXCL) != 0) return fail_errno("ioctl(TIOCEXCL)");

  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) return fail_errno("tcgetattr (is it a tty?)");
  ::cfmakeraw(&tio);  // 8 data bits, no parity, no echo, no CR/LF mangling
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (::cfsetspeed(&tio, speed->code) != 0) return fail_errno("cfsetspeed");
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) return fail_errno("tcsetattr");

  if (options.low_latency) {
    // FTDI (ftdi_sio) maps ASYNC_LOW_LATENCY to a 1 ms latency timer. PTYs and
    // cdc_acm answer ENOTTY/EINVAL; that is expected and ignored.
    serial_struct ss{};
    if (::ioctl(fd, TIOCGSERIAL, &ss) == 0) {
      ss.flags |= ASYNC_LOW_LATENCY;
      impl->low_latency = ::ioctl(fd, TIOCSSERIAL, &ss) == 0;
    }
  }
  // Drop whatever arrived at the old settings.
  if (::tcflush(fd, TCIOFLUSH) != 0) return fail_errno("tcflush");
  return std::unique_ptr<SerialPort>(new SerialPort(std::move(impl)));
}

SerialPort::SerialPort(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SerialPort::~SerialPort() = default;

Result<std::size_t> SerialPort::read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) {
  return impl_->stream.read(buf, deadline_ns);
}
Result<void> SerialPort::write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) {
  return impl_->stream.write(data, deadline_ns);
}
void SerialPort::close() noexcept {
  impl_->unlock();
  impl_->stream.close();
}
Clock& SerialPort::clock() const { return impl_->stream.clock(); }
const std::string& SerialPort::path() const noexcept { return impl_->path; }
int SerialPort::baud() const noexcept { return impl_->baud; }
bool SerialPort::low_latency_active() const noexcept { return impl_->low_latency; }

ByteStreamStats SerialPort::stats() const {
  ByteStreamStats s;
  s.rx_bytes = impl_->stream.rx_bytes();
  s.tx_bytes = impl_->stream.tx_bytes();
  if (!impl_->stream.closed()) {
    // Best effort: USB-serial drivers count line errors, PTYs answer ENOTTY.
    serial_icounter_struct ic{};
    if (::ioctl(impl_->stream.fd(), TIOCGICOUNT, &ic) == 0) {
      s.line_counters_valid = true;
      s.framing_errors = static_cast<std::uint64_t>(ic.frame);
      s.parity_errors = static_cast<std::uint64_t>(ic.parity);
      s.overrun_errors = static_cast<std::uint64_t>(ic.overrun) + static_cast<std::uint64_t>(ic.buf_overrun);
      s.breaks = static_cast<std::uint64_t>(ic.brk);
    }
  }
  return s;
}

}  // namespace gimbal
