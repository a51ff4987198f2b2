#include "cli.hpp"

#include <csignal>
#include <cstdio>

namespace cli {

namespace {
std::atomic<int> g_signal{0};
extern "C" void on_signal(int sig) { g_signal.store(sig); }
}  // namespace

std::string exit_codes_help(bool with_fit_code, bool with_signal_code) {
  std::string s =
      "Exit codes:\n"
      "  0  success\n"
      "  1  runtime failure (device, I/O, bad data in a file)\n"
      "  2  usage error (bad option or argument)\n";
  if (with_fit_code) s += "  3  the fit ran but its result is not usable\n";
  if (with_signal_code) s += "  128+N  interrupted by signal N (130 Ctrl-C, 143 SIGTERM), after motion stopped\n";
  return s;
}

int parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kUsage;
  }
  return -1;
}

void install_signal_flag() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

int pending_signal() noexcept { return g_signal.load(); }

const std::atomic<int>& signal_flag() noexcept { return g_signal; }

}  // namespace cli
