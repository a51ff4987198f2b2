#include <imucal/output_file.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "file_io.hpp"

namespace imucal {

namespace {

namespace fs = std::filesystem;

std::string folder_text(const fs::path& dir) { return dir.empty() ? std::string(".") : dir.string(); }

// Creates and removes a probe file in `dir`: access(2) says yes to root on a read-only
// mount or in /proc, where creating the real file then fails.
int probe_folder(const fs::path& dir) {
  std::string name = (dir.empty() ? fs::path(".") : dir) / ".imucal-write-probe-XXXXXX";
  const int fd = ::mkstemp(name.data());
  if (fd < 0) return errno;
  ::close(fd);
  ::unlink(name.c_str());
  return 0;
}

Result<void> check_folder(const fs::path& dir, const std::string& name) {
  struct stat st{};
  const std::string folder = folder_text(dir);
  if (::stat(folder.c_str(), &st) != 0) {
    if (errno == ENOENT) return fail(Errc::io_error, "the folder " + folder + " does not exist", name);
    if (errno == ENOTDIR) return fail(Errc::io_error, "the folder " + folder + " is under a file, not a folder", name);
    return fail(Errc::io_error, "the folder " + folder + ": " + std::strerror(errno), name);
  }
  if (!S_ISDIR(st.st_mode)) return fail(Errc::io_error, folder + " is a file, not a folder", name);
  if (const int err = probe_folder(dir); err != 0)
    return fail(Errc::io_error, "cannot create files in the folder " + folder + ": " + std::strerror(err), name);
  return {};
}

}  // namespace

Result<void> check_output_file(const fs::path& path) {
  const std::string name = path.string();
  if (name.empty()) return fail(Errc::io_error, "empty file name");
  struct stat st{};
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) return fail(Errc::io_error, "is a folder (give a file name in it)", name);
    if (!S_ISREG(st.st_mode)) return {};
    // Opened without O_TRUNC: the file stays as it is until the real write.
    const int fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) return fail(Errc::io_error, std::string("cannot write: ") + std::strerror(errno), name);
    ::close(fd);
    return {};
  }
  return check_folder(path.parent_path(), name);
}

Result<void> check_output_folder(const fs::path& dir) {
  const std::string name = dir.string();
  if (name.empty()) return fail(Errc::io_error, "empty folder name");
  struct stat st{};
  if (::stat(dir.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode)) return fail(Errc::io_error, "exists and is not a folder", name);
    if (const int err = probe_folder(dir); err != 0)
      return fail(Errc::io_error, std::string("cannot create files in it: ") + std::strerror(err), name);
    return {};
  }
  // "out/" names the folder out: its parent is the one that must exist.
  const fs::path trimmed = dir.has_filename() ? dir : dir.parent_path();
  return check_folder(trimmed.parent_path(), name);
}

Result<void> write_text_file(const fs::path& path, std::string_view text) {
  return detail::write_whole_file(path, text);
}

}  // namespace imucal
