#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include <imucal/log_perturbation.hpp>

namespace imucal {

std::string PerturbOptions::validate() const {
  const auto share = [](double v) { return v >= 0 && v < 1; };
  if (!share(drop_fraction)) return "drop_fraction must be in [0, 1)";
  if (!share(duplicate_fraction)) return "duplicate_fraction must be in [0, 1)";
  if (!(gap_s >= 0) || !std::isfinite(gap_s) || !std::isfinite(gap_at_s)) return "gap_s must be >= 0";
  if (!(jitter_s >= 0) || !std::isfinite(jitter_s)) return "jitter_s must be >= 0";
  if (!(poll_hz >= 0) || !std::isfinite(poll_hz)) return "poll_hz must be >= 0";
  if (!(poll_jitter_s >= 0) || !std::isfinite(poll_jitter_s)) return "poll_jitter_s must be >= 0";
  if (!(usb_latency_s > 0) || !std::isfinite(usb_latency_s)) return "usb_latency_s must be > 0";
  if (!(row_parse_s >= 0) || !std::isfinite(row_parse_s)) return "row_parse_s must be >= 0";
  return {};
}

RunLog perturb_log(const RunLog& log, const PerturbOptions& o) {
  if (const auto err = o.validate(); !err.empty()) throw std::invalid_argument("perturb_log: " + err);
  if (!log.has("t")) throw std::invalid_argument("perturb_log: the log has no column 't'");
  const auto& t = log.at("t");
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);

  // Which input rows are written, and how often.
  std::vector<std::size_t> rows;
  rows.reserve(log.rows() + log.rows() / 50 + 1);
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (o.drop_fraction > 0 && uni(rng) < o.drop_fraction) continue;
    if (o.gap_s > 0 && t[i] >= o.gap_at_s && t[i] < o.gap_at_s + o.gap_s) continue;
    rows.push_back(i);
    if (o.duplicate_fraction > 0 && uni(rng) < o.duplicate_fraction) rows.push_back(i);
  }

  // Receive stamps, from the sample instants of the rows written.
  std::vector<double> stamp(rows.size());
  for (std::size_t k = 0; k < rows.size(); ++k) stamp[k] = t[rows[k]];
  if (o.poll_hz > 0) {
    const double phase = uni(rng) * o.usb_latency_s;
    std::normal_distribution<double> period(1.0 / o.poll_hz, o.poll_jitter_s);
    double poll = uni(rng) / o.poll_hz;
    std::size_t in_poll = 0;
    for (std::size_t k = 0; k < rows.size(); ++k) {
      // The chip hands the row over at its next latency tick.
      const double handed = phase + std::ceil((stamp[k] - phase) / o.usb_latency_s) * o.usb_latency_s;
      if (handed > poll) in_poll = 0;
      while (poll < handed) poll += std::max(period(rng), 1e-3);
      stamp[k] = poll + static_cast<double>(in_poll++) * o.row_parse_s;
    }
  }
  if (o.jitter_s > 0) {
    std::normal_distribution<double> late(0.0, o.jitter_s);
    double prev = -std::numeric_limits<double>::infinity();
    for (double& s : stamp) prev = s = std::max(prev, s + std::abs(late(rng)));
  }
  for (std::size_t k = 1; k < rows.size(); ++k)
    if (rows[k] == rows[k - 1]) stamp[k] = stamp[k - 1];  // a copy arrives with its original

  RunLog out;
  out.metadata = log.metadata;
  for (const auto& name : log.column_names()) {
    if (o.drop_index && name == "imu_data_index") continue;
    RunLog::Column c(rows.size());
    if (name == "t") {
      c = stamp;
    } else {
      const auto& src = log.at(name);
      for (std::size_t k = 0; k < rows.size(); ++k) c[k] = src[rows[k]];
    }
    out.set(name, std::move(c));
  }
  return out;
}

}  // namespace imucal
