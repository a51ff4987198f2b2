#include <gimbal/device_lock.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "transport/fd_stream.hpp"

namespace gimbal {

namespace fs = std::filesystem;

namespace {

std::string read_small_file(const fs::path& p, std::size_t max_bytes = 4096) {
  std::ifstream in(p, std::ios::binary);
  std::string s(max_bytes, '\0');
  in.read(s.data(), static_cast<std::streamsize>(max_bytes));
  s.resize(static_cast<std::size_t>(in.gcount()));
  return s;
}

bool pid_runs(int pid) { return pid > 0 && (::kill(pid, 0) == 0 || errno == EPERM); }

std::string holder_text(const DeviceHolder& h) {
  return h.command.empty() ? fmt::format("PID {}", h.pid) : fmt::format("PID {} ({})", h.pid, h.command);
}

// The process holding a flock on (dev, ino), from /proc/locks.
std::optional<DeviceHolder> flock_holder(dev_t dev, ino_t ino) {
  std::ifstream in("/proc/locks");
  const std::string want = fmt::format("{:02x}:{:02x}:{}", major(dev), minor(dev), static_cast<unsigned long>(ino));
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream f(line);
    std::string id, kind, advisory, mode, pid_text, where;
    if (!(f >> id >> kind) || kind == "->") continue;
    if (!(f >> advisory >> mode >> pid_text >> where)) continue;
    if (kind != "FLOCK" || where != want) continue;
    int pid = 0;
    if (std::from_chars(pid_text.data(), pid_text.data() + pid_text.size(), pid).ec != std::errc{}) continue;
    return DeviceHolder{pid, process_command(pid)};
  }
  return std::nullopt;
}

}  // namespace

std::string uucp_lock_name(const fs::path& device) {
  std::error_code ec;
  fs::path real = fs::canonical(device, ec);
  if (ec) real = device;
  std::string s = real.string();
  if (s.rfind("/dev/", 0) == 0) s = s.substr(5);
  else s = real.filename().string();
  for (char& c : s)
    if (c == '/') c = '_';
  return "LCK.." + s;
}

std::optional<int> parse_uucp_lock(std::string_view text) noexcept {
  while (!text.empty() && text.front() == ' ') text.remove_prefix(1);
  if (!text.empty() && text.back() == '\n') text.remove_suffix(1);
  if (text.empty() || text.size() > 10) return std::nullopt;
  int pid = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), pid);
  if (ec != std::errc{} || end != text.data() + text.size() || pid <= 0) return std::nullopt;
  return pid;
}

std::string process_command(int pid) {
  if (pid <= 0) return {};
  std::string cmd = read_small_file(fmt::format("/proc/{}/cmdline", pid), 512);
  while (!cmd.empty() && cmd.back() == '\0') cmd.pop_back();
  for (char& c : cmd)
    if (c == '\0') c = ' ';
  if (cmd.empty()) {
    cmd = read_small_file(fmt::format("/proc/{}/comm", pid), 64);
    while (!cmd.empty() && (cmd.back() == '\n' || cmd.back() == '\0')) cmd.pop_back();
  }
  constexpr std::size_t kMaxShown = 160;
  if (cmd.size() > kMaxShown) cmd = cmd.substr(0, kMaxShown - 3) + "...";
  return cmd;
}

struct DeviceLock::State {
  int fd = -1;  // flocked, not owned
  fs::path lock_file;
  std::optional<std::string> warning;
  std::optional<std::string> stale;
};

DeviceLock::DeviceLock() : s_(std::make_unique<State>()) {}
DeviceLock::DeviceLock(DeviceLock&&) noexcept = default;
DeviceLock& DeviceLock::operator=(DeviceLock&& o) noexcept {
  if (this != &o) {
    release();
    s_ = std::move(o.s_);
  }
  return *this;
}
DeviceLock::~DeviceLock() { release(); }

void DeviceLock::release() noexcept {
  if (!s_) return;
  if (!s_->lock_file.empty()) {
    // Only our own file: someone may have broken and retaken it meanwhile.
    if (parse_uucp_lock(read_small_file(s_->lock_file, 64)) == ::getpid()) ::unlink(s_->lock_file.c_str());
    s_->lock_file.clear();
  }
  if (s_->fd >= 0) ::flock(s_->fd, LOCK_UN);
  s_->fd = -1;
}

const fs::path& DeviceLock::lock_file() const noexcept { return s_->lock_file; }
const std::optional<std::string>& DeviceLock::warning() const noexcept { return s_->warning; }
const std::optional<std::string>& DeviceLock::stale_removed() const noexcept { return s_->stale; }

Result<DeviceLock> DeviceLock::acquire(int fd, const fs::path& device, const DeviceLockOptions& options) {
  const std::string dev_text = device.string();
  DeviceLock lock;
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    if (err != EWOULDBLOCK)
      return imucal::fail(Errc::io_error, detail::errno_text("flock", err), dev_text);
    std::optional<DeviceHolder> holder;
    std::string where;
    if (!options.lock_dir.empty()) {
      const fs::path file = options.lock_dir / uucp_lock_name(device);
      if (auto pid = parse_uucp_lock(read_small_file(file, 64)); pid && pid_runs(*pid)) {
        holder = DeviceHolder{*pid, process_command(*pid)};
        where = fmt::format(" (lock file {})", file.string());
      }
    }
    struct stat st {};
    if (!holder && ::fstat(fd, &st) == 0) holder = flock_holder(st.st_dev, st.st_ino);
    return imucal::fail(Errc::busy,
                        fmt::format("in use by {}{}: one program at a time drives the gimbal",
                                    holder ? holder_text(*holder) : std::string("another process (flock held)"), where),
                        dev_text);
  }
  lock.s_->fd = fd;
  if (options.lock_dir.empty()) return lock;

  const fs::path file = options.lock_dir / uucp_lock_name(device);
  const std::string mine = fmt::format("{:10d}\n", static_cast<int>(::getpid()));
  for (int attempt = 0; attempt < 3; ++attempt) {
    const int lf = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (lf >= 0) {
      const bool written = ::write(lf, mine.data(), mine.size()) == static_cast<ssize_t>(mine.size());
      ::close(lf);
      if (!written) {
        const int err = errno;
        ::unlink(file.c_str());
        lock.s_->warning = fmt::format("{}: {}; the flock alone keeps other programs out", file.string(),
                                       detail::errno_text("write", err));
        return lock;
      }
      lock.s_->lock_file = file;
      return lock;
    }
    const int err = errno;
    if (err != EEXIST) {
      lock.s_->warning = fmt::format("{}: not writable ({}); the flock alone keeps other programs out",
                                     options.lock_dir.string(), detail::errno_text("open", err));
      return lock;
    }
    const std::string text = read_small_file(file, 64);
    const auto pid = parse_uucp_lock(text);
    if (!pid) {
      if (text.empty() && attempt == 0) continue;  // its writer may be between open and write
      return imucal::fail(Errc::io_error,
                          fmt::format("lock file {} holds no PID (expected 10 ASCII characters and a newline, as "
                                      "minicom and screen write); remove it if no program uses the device",
                                      file.string()),
                          dev_text);
    }
    if (*pid == ::getpid()) {  // left by this process (an earlier open): take it over
      lock.s_->lock_file = file;
      return lock;
    }
    if (pid_runs(*pid)) {
      lock.release();
      return imucal::fail(Errc::busy,
                          fmt::format("in use by {} (lock file {}): one program at a time drives the gimbal",
                                      holder_text(DeviceHolder{*pid, process_command(*pid)}), file.string()),
                          dev_text);
    }
    if (::unlink(file.c_str()) != 0 && errno != ENOENT) {
      lock.s_->warning = fmt::format("{}: cannot remove the stale lock of PID {} ({}); the flock alone keeps "
                                     "other programs out",
                                     file.string(), *pid, detail::errno_text("unlink", errno));
      return lock;
    }
    lock.s_->stale = fmt::format("removed the stale lock file {} of PID {} (no such process)", file.string(), *pid);
  }
  lock.s_->warning = fmt::format("{}: kept being recreated by another program; the flock alone keeps other programs out",
                                 file.string());
  return lock;
}

}  // namespace gimbal
