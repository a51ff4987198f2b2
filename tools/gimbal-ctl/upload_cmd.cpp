// gimbal-ctl upload: put a calibration into the IMU and read it back.

#include <iostream>

#include <fmt/format.h>
#include <gimbal/imu_calibration_blob.hpp>
#include <gimbal/imu_upload.hpp>
#include <imucal/calibration.hpp>
#include <imucal/sensors.hpp>

#include "cli.hpp"
#include "commands.hpp"

namespace gimbal_ctl {

namespace {

std::string sensor_names(const gimbal::CalibrationBlob& b) {
  std::string out;
  const auto known = imucal::known_sensors();
  for (const auto& s : b.sensors) out += (out.empty() ? "" : " ") + std::string(known[s.index].name);
  return out;
}

std::string describe(const std::vector<std::uint8_t>& blob, std::uint16_t crc) {
  if (blob.empty()) return "no calibration";
  auto d = gimbal::decode_calibration_blob(blob);
  if (!d) return fmt::format("{} bytes, CRC 0x{:04X}, not a calibration this program reads ({})", blob.size(), crc,
                             d.error().message);
  return fmt::format("{} bytes, CRC 0x{:04X}: {}", blob.size(), crc, sensor_names(*d));
}

// The stored blob, one line per sensor: M's diagonal and b.
void print_store(const gimbal::ImuCalibrationStore& s) {
  std::cout << fmt::format("IMU calibration store: {} (capacity {} bytes)\n", describe(s.blob, s.crc16),
                           s.capacity_bytes);
  auto d = gimbal::decode_calibration_blob(s.blob);
  if (!d) return;
  const auto known = imucal::known_sensors();
  for (const auto& b : d->sensors)
    std::cout << fmt::format("  {:<5} M diag {:+.8e} {:+.8e} {:+.8e}  b {:+.8e} {:+.8e} {:+.8e} {}  tau {:.3e} s{}\n",
                             known[b.index].name, b.M[0], b.M[4], b.M[8], b.b[0], b.b[1], b.b[2],
                             b.unit == gimbal::BlobUnit::normalised ? "normalised"
                                                                    : imucal::si_unit(known[b.index].kind),
                             b.time_offset_s, b.has_g_sensitivity ? "  g-sensitivity" : "");
}

int exit_for(const imucal::Error& e) {
  return e.code == imucal::Errc::link_lost || e.code == imucal::Errc::timeout ? kExitLinkLost : cli::kRuntimeFailure;
}

}  // namespace

Command add_upload_command(CLI::App& parent, Globals& g) {
  auto* app = parent.add_subcommand("upload", "store a calibration in the IMU, then read it back and compare");
  static std::string cal_path;
  static bool show = false, dry_run = false;
  app->add_option("CAL.json", cal_path, "the calibration (imucal-fit's output)");
  app->add_flag("--show", show, "print what the IMU stores now; upload nothing");
  app->add_flag("--dry-run", dry_run, "print what would be stored (size, sensors, what the IMU cannot hold); no device");
  app->footer(
      "The calibration becomes the IMU's blob (docs/protocol.md \"Calibration blob\": per sensor M, b, tau and a\n"
      "g-sensitivity, in float32), sent in 64-byte chunks and committed. The IMU replaces what it stores only\n"
      "when the commit's size and CRC match, so any failure leaves its previous calibration in force; the\n"
      "message says which one it holds. The blob is read back and compared byte for byte.\n"
      "Exits 0 when stored and verified, 1 when the IMU refused it or the read-back differs, 2 for a bad\n"
      "calibration file, 4 when the link was lost or the IMU did not answer.\n"
      "\nExamples:\n  gimbal-ctl -d sim upload cal.json\n  gimbal-ctl -d /dev/ttyUSB0 upload --show\n"
      "  gimbal-ctl upload --dry-run cal.json\n");
  return {app, [&g]() -> int {
            if (!show && cal_path.empty()) {
              error("upload: give the calibration (CAL.json), or --show");
              return cli::kUsage;
            }
            std::optional<gimbal::EncodedBlob> blob;
            if (!show) {
              if (int c = cli::check_input_files("gimbal-ctl", {cal_path}); c != cli::kOk) return c;
              auto cal = imucal::read_calibration(cal_path);
              if (!cal) {
                error(cal.error().what());
                return cli::kUsage;
              }
              auto e = gimbal::encode_calibration_blob(*cal);
              if (!e) {
                error(fmt::format("{}: {}", cal_path, e.error().message));
                return cli::kUsage;
              }
              blob = std::move(*e);
              for (const auto& w : blob->not_representable) std::cerr << "gimbal-ctl: warning: " << w << "\n";
              debug(g, fmt::format("blob: {}", describe(blob->bytes, gimbal::crc16_ccitt_false(blob->bytes))));
              if (dry_run) {
                std::cout << fmt::format("would store {}\n", describe(blob->bytes, gimbal::crc16_ccitt_false(blob->bytes)));
                return cli::kOk;
              }
            }
            int code = 0;
            const auto s = resolve_settings(g, true, code);
            if (!s) return code;
            auto conn = open_connection(g, *s, true);
            if (!conn) return cli::kRuntimeFailure;
            auto& session = conn->session();
            session.start_receiver();
            if (show) {
              auto st = gimbal::read_imu_calibration(session);
              if (!st) {
                error(st.error().what());
                return exit_for(st.error());
              }
              print_store(*st);
              return cli::kOk;
            }
            auto r = gimbal::upload_imu_calibration(session, blob->bytes);
            if (!r) {
              error(r.error().what());
              return exit_for(r.error());
            }
            std::cout << fmt::format(
                "uploaded {} ({} chunks{}{}); read back and identical. It replaced: {}\n",
                describe(blob->bytes, r->crc16), r->chunks,
                r->transfers > 1 ? fmt::format(", {} transfers: the IMU refused the first", r->transfers) : "",
                r->commit_ack_lost ? ", the commit's ack was lost: the read-back shows it stored" : "",
                describe(r->previous, gimbal::crc16_ccitt_false(r->previous)));
            return cli::kOk;
          }};
}

}  // namespace gimbal_ctl
