#pragma once
// One program at a time on a gimbal's serial device, also for root (TIOCEXCL is
// not: the kernel lets CAP_SYS_ADMIN through). Two locks, both taken by
// DeviceLock::acquire on an opened device:
//  - flock(fd, LOCK_EX | LOCK_NB) on the device: held by the open file, released
//    by the kernel when the holder exits in any way (kill -9 included);
//  - the UUCP lock file `LCK..NAME` in /run/lock, as minicom, screen, cu and
//    lockdev use it: NAME is the device path below /dev with '/' → '_'
//    (/dev/ttyUSB0 → LCK..ttyUSB0, /dev/pts/3 → LCK..pts_3), holding the PID as
//    10 ASCII characters and a newline. A lock file of a PID that no longer runs
//    is stale and removed. Where the folder is not writable the flock alone holds
//    (`warning` says so).
// Symlinks are resolved first, so two names of one device meet the same locks.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <gimbal/byte_stream.hpp>
#include <gimbal/export.hpp>

namespace gimbal {

struct DeviceLockOptions {
  // Folder of the UUCP lock files; empty: flock only.
  std::filesystem::path lock_dir = "/run/lock";
};

// Who holds a device: from the lock file, else from /proc/locks (the flock).
struct DeviceHolder {
  int pid = 0;
  std::string command;  // /proc/PID/cmdline (arguments joined by spaces), else /proc/PID/comm; "" if unknown
};

// The UUCP lock-file name of a device path (after resolving symlinks): "LCK..ttyUSB0".
GIMBAL_EXPORT std::string uucp_lock_name(const std::filesystem::path& device);
// PID as the lock file holds it ("%10d\n"); nullopt when the text is not that
// (leading blanks and a missing newline are accepted, as lockdev reads it).
GIMBAL_EXPORT std::optional<int> parse_uucp_lock(std::string_view text) noexcept;
// The running command of a PID ("" when it does not run or cannot be read).
GIMBAL_EXPORT std::string process_command(int pid);

// Holds both locks until destroyed or released (the flock also ends when the fd
// is closed). Not thread-safe; movable.
class GIMBAL_EXPORT DeviceLock {
 public:
  // `fd` is the opened device (not owned, must stay open while locked); `device`
  // its path. Errors: Errc::busy when another process holds either lock (the
  // message names its PID and command, Error::file is the device), Errc::io_error
  // for a lock file that holds no PID (it is left alone: a program of another
  // convention may use it) or a flock that fails otherwise.
  static Result<DeviceLock> acquire(int fd, const std::filesystem::path& device, const DeviceLockOptions& options = {});

  DeviceLock(DeviceLock&&) noexcept;
  DeviceLock& operator=(DeviceLock&&) noexcept;
  ~DeviceLock();  // release(); never throws

  // Removes the lock file (when ours) and unlocks the flock.
  void release() noexcept;

  // The lock file this holds; empty when only the flock holds.
  const std::filesystem::path& lock_file() const noexcept;
  // Set when the lock file could not be used ("/run/lock: not writable (...); the
  // flock alone keeps other programs out").
  const std::optional<std::string>& warning() const noexcept;
  // Set when a stale lock file (its PID no longer runs) was removed.
  const std::optional<std::string>& stale_removed() const noexcept;

 private:
  DeviceLock();
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace gimbal
