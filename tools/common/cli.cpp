#include "cli.hpp"

#include <fmt/format.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <imucal/output_file.hpp>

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

int check_input_files(std::string_view who, const std::vector<std::string>& paths) {
  for (const auto& p : paths) {
    std::error_code ec;
    const auto st = std::filesystem::status(p, ec);
    if (!std::filesystem::exists(st)) {
      fmt::print(stderr, "{}: {}: no such file\n", who, p);
      return kUsage;
    }
    if (std::filesystem::is_directory(st)) {
      fmt::print(stderr, "{}: {}: is a folder, not a file\n", who, p);
      return kUsage;
    }
  }
  return kOk;
}

int check_outputs(std::string_view who, const std::vector<std::string>& files,
                  const std::vector<std::string>& folders) {
  for (const auto* list : {&files, &folders})
    for (const auto& p : *list) {
      if (p.empty() || p == "-") continue;
      const auto r = list == &files ? imucal::check_output_file(p) : imucal::check_output_folder(p);
      if (!r) {
        fmt::print(stderr, "{}: {}\n", who, r.error().what());
        return kRuntimeFailure;
      }
    }
  return kOk;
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
