#pragma once
// A pseudo-terminal pair for serving a virtual gateway: the server talks on the
// master side (master()), a client opens slave_path() with SerialPort exactly as
// it would open /dev/ttyUSB0.

#include <memory>
#include <string>

#include <gimbal/byte_stream.hpp>
#include <gimbal/export.hpp>

namespace gimbal {

struct PtyOptions {
  // Keep one descriptor of the slave open inside the Pty, so the master does not
  // see a hangup (EIO) while no client has the slave open or between clients.
  bool hold_slave_open = true;
};

// Owns the master descriptor (pimpl). posix_openpt(O_RDWR|O_NOCTTY), grantpt,
// unlockpt, ptsname_r; the slave is put in raw mode (cfmakeraw: no echo, no
// line editing, no CR/LF translation) before slave_path() is handed out.
class GIMBAL_EXPORT Pty {
 public:
  // Errors: io_error with the failing call and errno text.
  static Result<std::unique_ptr<Pty>> open(const PtyOptions& options = {});
  ~Pty();
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;

  // "/dev/pts/N".
  const std::string& slave_path() const noexcept;
  // The master side as a ByteStream (SteadyClock deadlines). Closing it hangs up
  // every client on the slave: their reads then fail with Errc::link_lost.
  ByteStream& master() noexcept;

 private:
  struct Impl;
  explicit Pty(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gimbal
