#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <gimbal/control.hpp>

namespace gimbal {

namespace {
// A new config counter per Controller (the gateway's restart marker): the process
// start and a running count, so two runs in a row never share one.
std::uint8_t next_config_counter(Clock& clock) {
  static std::atomic<unsigned> count{0};
  const auto base = static_cast<unsigned>(clock.now_ns() / 1'000'000);
  return static_cast<std::uint8_t>(1 + (base + 37u * count.fetch_add(1)) % 255u);
}
// Raises the calling thread to SCHED_FIFO for its lifetime, if allowed.
class RealtimeScope {
 public:
  explicit RealtimeScope(int priority) {
    if (priority <= 0) return;
    if (pthread_getschedparam(pthread_self(), &old_policy_, &old_param_) != 0) return;
    sched_param p{};
    p.sched_priority = priority;
    active_ = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
  }
  ~RealtimeScope() {
    if (active_) pthread_setschedparam(pthread_self(), old_policy_, &old_param_);
  }
  RealtimeScope(const RealtimeScope&) = delete;
  RealtimeScope& operator=(const RealtimeScope&) = delete;
  bool active() const noexcept { return active_; }

 private:
  int old_policy_ = SCHED_OTHER;
  sched_param old_param_{};
  bool active_ = false;
};

}  // namespace

std::optional<std::string> ControlOptions::validate() const {
  if (auto e = limits.validate()) return e;
  if (!(tick_rate_hz > 0 && tick_rate_hz <= 1000)) return "tick_rate_hz must be in (0, 1000]";
  if (late_threshold_ns <= 0) return "late_threshold_ns must be > 0";
  if (!(brake_s >= 0) || !(hold_s >= 0)) return "brake_s and hold_s must be >= 0";
  if (write_timeout_ms <= 0) return "write_timeout_ms must be > 0";
  if (realtime_priority < 0 || realtime_priority > 99) return "realtime_priority must be in 0…99";
  if (!std::isfinite(zero.x_rad) || !std::isfinite(zero.y_rad)) return "zero offsets must be finite";
  return std::nullopt;
}

JitterStats::JitterStats() : bins_(kBins, 0) {}

void JitterStats::add(std::int64_t latency_ns, std::int64_t late_threshold_ns) {
  const std::int64_t v = std::max<std::int64_t>(latency_ns, 0);
  if (n_ == 0 || v > max_ns_) max_ns_ = v;
  ++n_;
  if (latency_ns > late_threshold_ns) ++late_;
  if (const auto bin = static_cast<std::size_t>(v / kBinNs); bin < kBins) ++bins_[bin];
  else long_ns_.push_back(v);
}

TickStats JitterStats::summary() const {
  TickStats s;
  s.ticks = n_;
  s.late_ticks = late_;
  if (n_ == 0) return s;
  std::vector<std::int64_t> longs = long_ns_;
  std::sort(longs.begin(), longs.end());
  // The k-th smallest latency (0-based), to the bin.
  auto kth = [&](std::uint64_t k) -> double {
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < kBins; ++i) {
      seen += bins_[i];
      if (seen > k) return static_cast<double>(static_cast<std::int64_t>(i) * kBinNs) * 1e-6;
    }
    return static_cast<double>(longs[static_cast<std::size_t>(k - seen)]) * 1e-6;
  };
  auto q = [&](double p) {
    const auto i = static_cast<std::uint64_t>(std::ceil(p * static_cast<double>(n_))) - 1;
    return kth(std::min(i, n_ - 1));
  };
  s.p50_ms = q(0.50);
  s.p99_ms = q(0.99);
  s.max_ms = static_cast<double>(max_ns_) * 1e-6;
  return s;
}

std::string_view to_string(StopReason r) noexcept {
  switch (r) {
    case StopReason::finished: return "finished";
    case StopReason::cancelled: return "cancelled";
    case StopReason::link_lost: return "link_lost";
    case StopReason::limit: return "limit";
    case StopReason::time_limit: return "time_limit";
    case StopReason::device_fault: return "device_fault";
  }
  return "?";
}

std::optional<StopReason> parse_stop_reason(std::string_view s) noexcept {
  for (auto r : {StopReason::finished, StopReason::cancelled, StopReason::link_lost, StopReason::limit,
                 StopReason::time_limit, StopReason::device_fault})
    if (s == to_string(r)) return r;
  return std::nullopt;
}

std::string RunSummary::brief() const {
  return fmt::format("{} after {:.2f} s: {} ticks, {} late (> threshold), latency p50 {:.3f} ms, p99 {:.3f} ms, max "
                     "{:.3f} ms{}",
                     to_string(reason), elapsed_s, timing.ticks, timing.late_ticks, timing.p50_ms, timing.p99_ms,
                     timing.max_ms, message.empty() ? "" : " (" + message + ")");
}

Controller::Controller(Session& session, ControlOptions options) : session_(session), o_(std::move(options)) {
  if (auto e = o_.validate()) throw std::invalid_argument("ControlOptions: " + *e);
  config_counter_ = next_config_counter(session_.clock());
}

Controller::~Controller() {
  try {
    if (moved_) safe_stop();
  } catch (...) {
  }
}

Result<void> Controller::send_checked(const GimbalCommand& c) {
  if (auto ok = check_command(c, o_.limits); !ok) return ok;
  const Reference ref = to_wire(c, o_.zero, config_counter_);
  auto r = session_.send(ref, session_.clock().now_ns() + o_.write_timeout_ms * 1'000'000);
  if (c.x.mode != ControlMode::none || c.y.mode != ControlMode::none) moved_ = true;
  last_ = c;
  return r;
}

Result<void> Controller::send(const GimbalCommand& c) { return send_checked(c); }

RunSummary Controller::run(const CommandSource& source, const std::atomic<int>* cancel, const TickObserver& observer) {
  Clock& clock = session_.clock();
  RunSummary out;
  // No keep-alives while this loop owns the references: if it stalls, the gateway's watchdog must trip.
  struct Streaming {
    Session& s;
    explicit Streaming(Session& session) : s(session) { s.set_streaming(true); }
    ~Streaming() { s.set_streaming(false); }
  } streaming{session_};
  const RealtimeScope rt(o_.realtime_priority);
  out.realtime = rt.active();
  JitterStats jitter;
  const double period_ns = 1e9 / o_.tick_rate_hz;
  const std::int64_t t0 = clock.now_ns();
  std::int64_t last_sent_ns = -1;
  for (std::int64_t k = 0;; ++k) {
    const std::int64_t deadline = t0 + std::llround(static_cast<double>(k) * period_ns);
    session_.wait_until(deadline);
    const std::int64_t latency = clock.now_ns() - deadline;
    if (cancel && cancel->load() != 0) {
      out.reason = StopReason::cancelled;
      out.message = fmt::format("signal {}", cancel->load());
      break;
    }
    // A stall longer than the gateway's watchdog (a suspend, SIGSTOP, starvation):
    // the gateway has stopped the servos; resuming the motion now would start the
    // gimbal again without anyone having asked for it.
    if (const std::int64_t wd_ns = std::int64_t{session_.reference_timeout_ms()} * 1'000'000;
        wd_ns > 0 && last_sent_ns >= 0 && clock.now_ns() - last_sent_ns > wd_ns) {
      out.reason = StopReason::device_fault;
      out.message = fmt::format(
          "this program stalled for {:.0f} ms, longer than the gateway's {} ms watchdog, which stopped the servos "
          "(a suspend, a stop signal, no CPU)",
          static_cast<double>(clock.now_ns() - last_sent_ns) * 1e-6, session_.reference_timeout_ms());
      break;
    }
    if (auto link = session_.check_link(); !link) {
      out.reason = StopReason::link_lost;
      out.message = link.error().message;
      break;
    }
    if (auto fault = session_.device_fault()) {
      out.reason = StopReason::device_fault;
      out.message = fault->message;
      break;
    }
    const TickInfo info{k, static_cast<double>(k) / o_.tick_rate_hz, deadline, latency};
    const auto cmd = source(info);
    if (!cmd) {
      out.reason = StopReason::finished;
      break;
    }
    if (auto ok = check_command(*cmd, o_.limits); !ok) {
      out.reason = StopReason::limit;
      out.message = ok.error().message;
      break;
    }
    jitter.add(latency, o_.late_threshold_ns);
    last_sent_ns = clock.now_ns();
    if (auto r = send_checked(*cmd); !r) {
      ++out.timing.send_failures;
      if (r.error().code == Errc::link_lost) {
        out.reason = StopReason::link_lost;
        out.message = r.error().message;
        break;
      }
    }
    if (observer) observer(info, *cmd);
  }
  const auto failures = out.timing.send_failures;
  out.timing = jitter.summary();
  out.timing.send_failures = failures;
  out.elapsed_s = static_cast<double>(clock.now_ns() - t0) * 1e-9;
  if (out.reason == StopReason::finished && !o_.safe_stop_when_finished) {
    moved_ = false;  // the last command stays in force by request
    return out;
  }
  out.safe_stop_done = safe_stop();
  return out;
}

void Controller::stream_for(const GimbalCommand& c, double duration_s) {
  Clock& clock = session_.clock();
  const double period_ns = 1e9 / o_.tick_rate_hz;
  const std::int64_t t0 = clock.now_ns();
  const auto n = std::max<std::int64_t>(1, std::llround(duration_s * o_.tick_rate_hz));
  for (std::int64_t k = 0; k < n; ++k) {
    session_.wait_until(t0 + std::llround(static_cast<double>(k) * period_ns));
    (void)send_checked(c);
  }
}

bool Controller::safe_stop() {
  const bool drive_x = last_.x.mode != ControlMode::none;
  const bool drive_y = last_.y.mode != ControlMode::none;
  if (!drive_x && !drive_y) return false;
  const GimbalCommand brake{drive_x ? ServoCommand::rate(0) : ServoCommand::none(),
                            drive_y ? ServoCommand::rate(0) : ServoCommand::none()};
  stream_for(brake, o_.brake_s);
  const auto latest = session_.latest();
  bool held = false;
  if (latest && session_.check_link()) {
    GimbalCommand hold = brake;
    if (drive_x && latest->x.valid) hold.x = ServoCommand::angle(std::remainder(latest->x.angle_meas_rad - o_.zero.x_rad, 2 * std::numbers::pi));
    if (drive_y && latest->y.valid) hold.y = ServoCommand::angle(std::remainder(latest->y.angle_meas_rad - o_.zero.y_rad, 2 * std::numbers::pi));
    stream_for(hold, o_.hold_s);
    held = true;
  }
  last_ = GimbalCommand{};
  moved_ = false;
  return held;
}

}  // namespace gimbal
