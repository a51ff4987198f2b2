#include <gimbal/pty.hpp>

#include <fcntl.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>

#include "transport/fd_stream.hpp"

namespace gimbal {
namespace {

class MasterStream final : public ByteStream {
 public:
  MasterStream(int fd, std::string name) : stream_(fd, std::move(name)) {}
  Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) override {
    return stream_.read(buf, deadline_ns);
  }
  Result<void> write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) override {
    return stream_.write(data, deadline_ns);
  }
  void close() noexcept override { stream_.close(); }
  ByteStreamStats stats() const override {
    ByteStreamStats s;
    s.rx_bytes = stream_.rx_bytes();
    s.tx_bytes = stream_.tx_bytes();
    return s;
  }
  Clock& clock() const override { return stream_.clock(); }

 private:
  detail::FdStream stream_;
};

}  // namespace

struct Pty::Impl {
  std::string slave_path;
  std::unique_ptr<MasterStream> master;
  int held_slave_fd = -1;
  ~Impl() {
    if (held_slave_fd >= 0) ::close(held_slave_fd);
  }
};

Result<std::unique_ptr<Pty>> Pty::open(const PtyOptions& options) {
  auto fail_errno = [](const char* what) {
    return imucal::fail(Errc::io_error, detail::errno_text(what, errno), "/dev/ptmx");
  };
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (master < 0) return fail_errno("posix_openpt");
  auto impl = std::make_unique<Impl>();
  char name[128] = {};
  if (::grantpt(master) != 0 || ::unlockpt(master) != 0 || ::ptsname_r(master, name, sizeof name) != 0) {
    auto err = fail_errno("grantpt/unlockpt/ptsname_r");
    ::close(master);
    return err;
  }
  const int flags = ::fcntl(master, F_GETFL);
  if (flags < 0 || ::fcntl(master, F_SETFL, flags | O_NONBLOCK) != 0) {
    auto err = fail_errno("fcntl(O_NONBLOCK)");
    ::close(master);
    return err;
  }
  impl->slave_path = name;
  impl->master = std::make_unique<MasterStream>(master, std::string("pty master of ") + name);

  // Raw mode on the slave now, so bytes the master writes before a client
  // configures the port are neither echoed nor translated.
  const int slave = ::open(name, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (slave < 0) return fail_errno("open(pty slave)");
  termios tio{};
  if (::tcgetattr(slave, &tio) != 0) {
    auto err = fail_errno("tcgetattr(pty slave)");
    ::close(slave);
    return err;
  }
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (::tcsetattr(slave, TCSANOW, &tio) != 0) {
    auto err = fail_errno("tcsetattr(pty slave)");
    ::close(slave);
    return err;
  }
  if (options.hold_slave_open)
    impl->held_slave_fd = slave;
  else
    ::close(slave);
  return std::unique_ptr<Pty>(new Pty(std::move(impl)));
}

Pty::Pty(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Pty::~Pty() = default;
const std::string& Pty::slave_path() const noexcept { return impl_->slave_path; }
ByteStream& Pty::master() noexcept { return *impl_->master; }

}  // namespace gimbal
