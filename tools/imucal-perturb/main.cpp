// imucal-perturb: rewrite a run log recorded with exact sample instants as other
// recording set-ups would have written it (receive-time stamps, lost, duplicated
// rows, a gap), to test the readers' time base (log_perturbation.hpp).

#include <fmt/format.h>

#include <imucal/log_perturbation.hpp>
#include <imucal/run_log.hpp>
#include <string>

#include "cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{"imucal-perturb: rewrite a run log with receive-time stamps, lost, duplicated rows or a gap"};
  app.set_version_flag("--version", std::string("imucal-perturb ") + GIMBALCAL_VERSION);
  std::string in, out;
  double jitter_ms = 0, poll_hz = 0, poll_jitter_ms = 3, usb_latency_ms = 16, drop_percent = 0, duplicate_percent = 0;
  double gap_at_s = 0, gap_s = 0;
  bool no_index = false;
  std::uint64_t seed = 1;
  app.add_option("input", in, "Run log with exact sample instants in t (e.g. from imucal-synth)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-o,--output", out, "Run log to write")->required();
  app.add_option("--jitter-ms", jitter_ms,
                 "Receive latency: each stamp is late by |N(0, this)|, rows stay in order, ms")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--poll-hz", poll_hz,
                 "Stamp rows when a timer at this rate reads them from a USB-serial link (lumps of nearly equal "
                 "stamps); 0: off")
      ->check(CLI::Range(0.0, 10000.0));
  app.add_option("--poll-jitter-ms", poll_jitter_ms, "Standard deviation of the polling timer's period, ms")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--usb-latency-ms", usb_latency_ms, "The USB-serial chip's latency timer (FTDI default 16), ms")
      ->capture_default_str()
      ->check(CLI::Range(0.001, 1000.0));
  app.add_option("--drop-percent", drop_percent, "Remove this share of the rows at random, %")
      ->check(CLI::Range(0.0, 99.0));
  app.add_option("--duplicate-percent", duplicate_percent, "Write this share of the rows twice, %")
      ->check(CLI::Range(0.0, 99.0));
  app.add_option("--gap-at-s", gap_at_s, "Start of a gap (rows removed), s of t")->check(CLI::NonNegativeNumber);
  app.add_option("--gap-s", gap_s, "Length of the gap, s")->check(CLI::NonNegativeNumber);
  app.add_flag("--no-index", no_index, "Leave imu_data_index out (a logger that has none)");
  app.add_option("--seed", seed, "Random seed")->capture_default_str();
  app.footer(
      "Examples:\n"
      "  imucal-perturb run.csv -o jitter.csv --jitter-ms 0.2\n"
      "  imucal-perturb run.csv -o seed_style.csv --poll-hz 20 --usb-latency-ms 16 --jitter-ms 1\n"
      "  imucal-perturb run.csv -o lossy.csv --drop-percent 2 --duplicate-percent 1 --gap-at-s 40 --gap-s 2\n\n" +
      cli::exit_codes_help(false, false));
  if (const int rc = cli::parse(app, argc, argv); rc >= 0) return rc;

  imucal::PerturbOptions o;
  o.jitter_s = jitter_ms * 1e-3;
  o.poll_hz = poll_hz;
  o.poll_jitter_s = poll_jitter_ms * 1e-3;
  o.usb_latency_s = usb_latency_ms * 1e-3;
  o.drop_fraction = drop_percent / 100;
  o.duplicate_fraction = duplicate_percent / 100;
  o.gap_at_s = gap_at_s;
  o.gap_s = gap_s;
  o.drop_index = no_index;
  o.seed = seed;
  if (const auto err = o.validate(); !err.empty()) {
    fmt::print(stderr, "imucal-perturb: {}\n", err);
    return cli::kUsage;
  }
  imucal::ReadLogOptions ro;
  ro.required_columns = {"t"};
  ro.require_increasing_time = true;
  auto log = imucal::read_run_log(in, ro);
  if (!log) {
    fmt::print(stderr, "imucal-perturb: {}\n", log.error().what());
    return cli::kRuntimeFailure;
  }
  const imucal::RunLog perturbed = imucal::perturb_log(*log, o);
  if (auto w = imucal::write_run_log(out, perturbed); !w) {
    fmt::print(stderr, "imucal-perturb: {}\n", w.error().what());
    return cli::kRuntimeFailure;
  }
  fmt::print(stderr, "imucal-perturb: wrote {} ({} of {} rows)\n", out, perturbed.rows(), log->rows());
  return cli::kOk;
}
