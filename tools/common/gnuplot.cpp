#include "gnuplot.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string_view>

#include <fmt/format.h>

namespace cli {

namespace fs = std::filesystem;

std::string find_gnuplot() {
  const char* path = std::getenv("PATH");
  if (!path) return {};
  std::string_view p(path);
  while (!p.empty()) {
    const auto colon = p.find(':');
    const fs::path candidate = fs::path(std::string(p.substr(0, colon))) / "gnuplot";
    if (::access(candidate.c_str(), X_OK) == 0) return candidate.string();
    if (colon == std::string_view::npos) break;
    p.remove_prefix(colon + 1);
  }
  return {};
}

imucal::Result<void> run_gnuplot(const std::string& exe, const fs::path& dir) {
  using imucal::Errc;
  using imucal::fail;
  const pid_t pid = ::fork();
  if (pid < 0) return fail(Errc::io_error, "fork failed");
  if (pid == 0) {
    if (::chdir(dir.c_str()) != 0) ::_exit(126);
    const int fd = ::open("gnuplot.log", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::close(fd);
    }
    ::execl(exe.c_str(), "gnuplot", "render.gp", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return fail(Errc::io_error, "waitpid failed");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::ifstream f(dir / "gnuplot.log", std::ios::binary);
    std::string log((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    if (log.size() > 600) log = "…" + log.substr(log.size() - 600);
    return fail(Errc::invalid_data, fmt::format("gnuplot failed (see {}): {}", (dir / "gnuplot.log").string(), log));
  }
  return {};
}

}  // namespace cli
