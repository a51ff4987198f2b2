#include "file_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

namespace imucal::detail {

namespace {
std::unexpected<Error> os_error(std::string_view what, const std::string& name, int err) {
  return fail(Errc::io_error, std::string(what) + ": " + std::strerror(err), name);
}
}  // namespace

Result<std::string> read_whole_file(const std::filesystem::path& path) {
  const std::string name = path.string();
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return os_error("cannot open", name, errno);
  std::string data;
  struct stat st{};
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0)
    data.reserve(static_cast<std::size_t>(st.st_size));
  // Read until EOF rather than trusting st_size: pipes and growing files.
  constexpr std::size_t kChunk = 1 << 16;
  for (;;) {
    const std::size_t old = data.size();
    const std::size_t want = std::max(kChunk, data.capacity() - old);
    data.resize(old + want);
    const ssize_t n = ::read(fd, data.data() + old, want);
    if (n < 0) {
      if (errno == EINTR) {
        data.resize(old);
        continue;
      }
      const int err = errno;
      ::close(fd);
      return os_error("cannot read", name, err);
    }
    data.resize(old + static_cast<std::size_t>(n));
    if (n == 0) break;
  }
  ::close(fd);
  return data;
}

Result<void> write_whole_file(const std::filesystem::path& path, std::string_view text) {
  OutFile f;
  if (auto r = f.open(path); !r) return r;
  if (auto r = f.write(text); !r) return r;
  return f.close();
}

OutFile::~OutFile() {
  if (fd_ >= 0) ::close(fd_);
}

OutFile::OutFile(OutFile&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), name_(std::move(other.name_)) {}

OutFile& OutFile::operator=(OutFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    name_ = std::move(other.name_);
  }
  return *this;
}

Result<void> OutFile::open(const std::filesystem::path& path) {
  if (fd_ >= 0) ::close(fd_);
  name_ = path.string();
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) return os_error("cannot create", name_, errno);
  return {};
}

Result<void> OutFile::write(std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd_, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return os_error("cannot write", name_, errno);
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return {};
}

Result<void> OutFile::sync() {
  // EINVAL: the file does not support syncing (a pipe, /dev/null); nothing to do.
  if (::fdatasync(fd_) != 0 && errno != EINVAL && errno != EROFS)
    return os_error("cannot sync", name_, errno);
  return {};
}

Result<void> OutFile::close() {
  if (fd_ < 0) return {};
  const int fd = std::exchange(fd_, -1);
  if (::close(fd) != 0 && errno != EINTR) return os_error("cannot close", name_, errno);
  return {};
}

}  // namespace imucal::detail
