// gimbal-ctl list: FTDI gateways (libusb), serial ports, CAN interfaces.

#include <filesystem>
#include <fstream>
#include <iostream>

#include <fmt/format.h>
#include <gimbal/usb_enumerate.hpp>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

namespace {
namespace fs = std::filesystem;

std::vector<std::string> serial_ports() {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/dev", ec)) {
    const std::string n = e.path().filename().string();
    if (n.starts_with("ttyUSB") || n.starts_with("ttyACM")) out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Interfaces whose ARP type is 280 (ARPHRD_CAN): can0, vcan0, …
std::vector<std::string> can_interfaces() {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/sys/class/net", ec)) {
    std::ifstream t(e.path() / "type");
    int type = 0;
    if (t >> type && type == 280) out.push_back(e.path().filename().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}
}  // namespace

Command add_list_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("list", "gateways found: FTDI (USB), serial ports, CAN interfaces");
  static std::string format = "text";
  app->add_option("--format", format, "text or json")->check(CLI::IsMember({"text", "json"}));
  app->footer("Examples:\n  gimbal-ctl list\n  gimbal-ctl list --format json\n");
  return {app, [&g]() -> int {
            auto gw = gimbal::enumerate_gateways();
            const auto ports = serial_ports();
            const auto cans = can_interfaces();
            if (format == "json") {
              nlohmann::ordered_json j;
              j["schema_version"] = 1;
              j["ftdi"] = nlohmann::json::array();
              if (gw)
                for (const auto& d : *gw)
                  j["ftdi"].push_back({{"serial", d.serial},
                                       {"model", std::string(gimbal::ftdi_model_name(d.product_id))},
                                       {"usb_port", d.port_path},
                                       {"ttys", d.tty_paths},
                                       {"uri", d.serial.empty() ? "" : "ftdi:" + d.serial},
                                       {"problem", d.problem}});
              j["serial_ports"] = ports;
              j["can_interfaces"] = cans;
              std::cout << j.dump(2) << "\n";
              return cli::kOk;
            }
            std::cout << "FTDI gateways:\n";
            if (!gw) std::cout << "  (" << gw.error().message << ")\n";
            else if (gw->empty()) std::cout << "  no gateway found\n";
            else
              for (const auto& d : *gw) {
                std::string ttys;
                for (const auto& t : d.tty_paths) ttys += (ttys.empty() ? "" : ", ") + t;
                std::cout << fmt::format("  ftdi:{:<12} {:<8} usb {:<8} {}{}\n", d.serial.empty() ? "?" : d.serial,
                                         gimbal::ftdi_model_name(d.product_id), d.port_path,
                                         ttys.empty() ? "(no tty)" : ttys, d.problem.empty() ? "" : "  (" + d.problem + ")");
              }
            std::cout << "Serial ports:\n";
            if (ports.empty()) std::cout << "  none\n";
            for (const auto& p : ports) std::cout << "  serial:" << p << "\n";
            std::cout << "CAN interfaces (listed only; gimbal-ctl drives the gateway over its UART):\n";
            if (cans.empty()) std::cout << "  none\n";
            for (const auto& c : cans) std::cout << "  socketcan:" << c << "\n";
            info(g, "the virtual gimbal is always there: --device sim");
            return cli::kOk;
          }};
}

}  // namespace gimbal_ctl
