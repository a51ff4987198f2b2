#pragma once
// A tty opened raw 8N1 (termios: cfmakeraw, CLOCAL|CREAD, VMIN=VTIME=0,
// O_NOCTTY|O_NONBLOCK, TIOCEXCL), locked (<gimbal/device_lock.hpp>: flock and the
// UUCP lock file, which hold for root too), flushed after configuring. This is
// the data path for USB-serial gateways (ftdi_sio / cdc_acm) and for PTYs.

#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include <gimbal/byte_stream.hpp>
#include <gimbal/device_lock.hpp>
#include <gimbal/export.hpp>

namespace gimbal {

struct SerialOptions {
  int baud = 115200;  // one of SerialPort::supported_bauds()
  // TIOCEXCL: further open()s of the tty fail with EBUSY (root is exempt: a kernel rule).
  bool exclusive = true;
  // Best effort: ASYNC_LOW_LATENCY via TIOCSSERIAL (FTDI: latency timer 16 ms → 1 ms).
  // Fails quietly with ENOTTY on a PTY.
  bool low_latency = true;
  // flock + /run/lock/LCK..NAME (device_lock.hpp); a second program is refused
  // with Errc::busy naming the holder. false: no lock (a program that shares the
  // device on purpose).
  bool lock = true;
  DeviceLockOptions lock_options;
  // Diagnostics of the open (a stale lock file removed; the lock folder not
  // writable, said once per process). Default: silent.
  std::function<void(const std::string&)> on_notice;

  // Empty when valid; else what is wrong.
  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

// Owns the file descriptor (pimpl). Deadlines are on a SteadyClock
// (CLOCK_MONOTONIC), since poll() waits in real time. Thread safety as ByteStream.
class GIMBAL_EXPORT SerialPort final : public ByteStream {
 public:
  // Errors: io_error (open/termios failed; errno text, path in Error::file),
  // busy (another program holds the device; the message names its PID and
  // command), unsupported (baud has no Bxxxx constant), std::invalid_argument
  // when options fail validate().
  static Result<std::unique_ptr<SerialPort>> open(const std::string& path, const SerialOptions& options = {});

  // The standard Linux rates (B50 … B4000000), ascending; 115200, 500000, 1000000 included.
  static std::span<const int> supported_bauds() noexcept;
  static bool is_supported_baud(int baud) noexcept;

  ~SerialPort() override;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) override;
  Result<void> write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) override;
  void close() noexcept override;
  ByteStreamStats stats() const override;
  Clock& clock() const override;

  const std::string& path() const noexcept;
  int baud() const noexcept;
  bool low_latency_active() const noexcept;  // whether TIOCSSERIAL succeeded

 private:
  struct Impl;
  explicit SerialPort(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gimbal
