#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>
#include <gimbal/session.hpp>

namespace gimbal {

namespace {
constexpr std::int64_t kNsPerMs = 1'000'000;
constexpr std::int64_t kRateWindowNs = 1'000'000'000;
constexpr std::int64_t kSnapshotEveryNs = 100'000'000;
constexpr std::size_t kRecentAcks = 16;
}  // namespace

std::optional<std::string> SessionOptions::validate() const {
  if (request_timeout_ms <= 0) return "request_timeout_ms must be > 0";
  if (retries < 0) return "retries must be >= 0";
  if (link_lost_ms <= 0) return "link_lost_ms must be > 0";
  if (max_queued_samples == 0) return "max_queued_samples must be > 0";
  if (reference_timeout_ms && *reference_timeout_ms != 0 &&
      (*reference_timeout_ms < kMinReferenceTimeoutMs || *reference_timeout_ms > kMaxReferenceTimeoutMs))
    return fmt::format("reference_timeout_ms must be 0 (off) or {}…{}", kMinReferenceTimeoutMs,
                       kMaxReferenceTimeoutMs);
  if (keep_alive_ms <= 0) return "keep_alive_ms must be > 0";
  if (reference_timeout_ms && *reference_timeout_ms != 0 && keep_alive_ms * 2 >= *reference_timeout_ms)
    return "keep_alive_ms must be below reference_timeout_ms / 2";
  return std::nullopt;
}

struct Session::Impl {
  // Counts at a host time, with the gateway time of the newest sample counted: the
  // rates divide by the gateway's span, so a backlog drained at once (right after
  // connecting) counts at the rate it was sampled, not at the rate it was read.
  struct Snapshot {
    std::int64_t t_ns;
    std::uint64_t good, samples, imu;
    double t_gateway_s;  // NaN before the first sample
  };

  Impl(std::unique_ptr<ByteStream> s, const SessionOptions& opts)
      : stream(std::move(s)), o(opts), clock(stream->clock()), assembler(opts.assembler) {
    last_telemetry_ns = clock.now_ns();
    last_servo_ns.fill(last_telemetry_ns);
    last_seq.fill(-1);
  }

  std::unique_ptr<ByteStream> stream;
  SessionOptions o;
  Clock& clock;
  TelemetryAssembler assembler;

  std::mutex write_mutex;  // encoder and the stream's write: one frame at a time
  FrameEncoder encoder;
  // Keep-alive bookkeeping (guarded by write_mutex).
  std::int64_t last_tx_ns = 0;
  std::optional<std::uint8_t> reference_counter;  // of the last Reference sent
  std::atomic<bool> streaming{false};
  std::atomic<bool> sent_reference{false};
  std::atomic<std::uint64_t> keep_alives{0};

  mutable std::mutex m;
  std::condition_variable cv;
  FrameDecoder decoder;
  std::deque<TelemetrySample> queue;
  std::uint64_t discarded = 0, unknown = 0;
  std::optional<GatewayInfo> info;
  TelemetryMode mode = TelemetryMode::reduced;
  std::deque<Ack> acks;
  std::deque<ImuCalibrationReadback> readbacks;
  std::uint8_t next_read_id = 0;
  std::optional<GatewayStatus> gw_status;
  std::optional<WatchdogStatus> wd_status;
  std::optional<ImuOutputStatus> imu_output;
  std::uint64_t imu_output_reports = 0;
  std::int64_t last_telemetry_ns = 0;
  std::array<std::int64_t, 2> last_servo_ns{};
  std::optional<std::uint32_t> last_t_us;  // raw gateway clock of the last telemetry
  // Fault bookkeeping is updated by const queries too (episodes are counted when seen).
  mutable SessionFaults faults;
  mutable bool in_timeout = false;
  mutable std::array<bool, 2> silent{false, false};
  std::optional<DeviceFault> reset_fault;
  // Decoder counts frozen at a reset: the new gateway's sequence numbers start
  // over, which the decoder would count as drops.
  std::optional<DecoderStats> decoder_at_reset;
  std::array<std::int16_t, 256> last_seq;  // per frame type, -1: none yet
  bool lost = false;
  std::string lost_reason;
  std::deque<Snapshot> snapshots;
  std::vector<TelemetrySample> scratch;
  double last_sample_t_s = std::numeric_limits<double>::quiet_NaN();  // gateway clock

  std::thread rx;
  std::atomic<bool> stop{false};
  std::atomic<bool> running{false};

  // Called with `m` held: a gateway clock that steps back by more than jitter is a reset.
  bool clock_went_back(std::uint32_t t_us) {
    constexpr std::uint32_t kBackTolerance_us = 50'000;
    if (last_t_us) {
      const auto back = static_cast<std::uint32_t>(*last_t_us - t_us);
      if (back > kBackTolerance_us && back < 0x80000000u) {
        if (!reset_fault) {
          ++faults.gateway_resets;
          reset_fault = DeviceFault{DeviceFaultKind::gateway_reset,
                                    fmt::format("the gateway reset: its clock went back from {:.3f} s to {:.3f} s",
                                                *last_t_us * 1e-6, t_us * 1e-6)};
        }
        return true;
      }
      if (static_cast<std::uint32_t>(t_us - *last_t_us) >= 0x80000000u) return false;  // older frame of this tick
    }
    last_t_us = t_us;
    return false;
  }

  // Called with `m` held: episodes of telemetry timeout and servo silence.
  void evaluate(std::int64_t now_ns) const {
    const std::int64_t limit_ns = o.link_lost_ms * kNsPerMs;
    const bool timeout = now_ns - last_telemetry_ns > limit_ns;
    if (timeout && !in_timeout && !lost) ++faults.telemetry_timeouts;
    in_timeout = timeout;
    if (timeout || lost || reset_fault || mode == TelemetryMode::off) return;
    for (std::size_t i = 0; i < 2; ++i) {
      const bool quiet = now_ns - last_servo_ns[i] > limit_ns;
      if (quiet && !silent[i]) ++faults.servo_silences;
      silent[i] = quiet;
    }
  }

  std::optional<DeviceFault> device_fault(std::int64_t now_ns) const {
    if (reset_fault) return reset_fault;
    evaluate(now_ns);
    for (std::size_t i = 0; i < 2; ++i)
      if (silent[i])
        return DeviceFault{DeviceFaultKind::servo_silent,
                           fmt::format("servo {} stopped answering: no frame of it for {:.0f} ms (limit {} ms)",
                                       i == 0 ? "x" : "y", static_cast<double>(now_ns - last_servo_ns[i]) * 1e-6,
                                       o.link_lost_ms)};
    return std::nullopt;
  }

  // Called with `m` held.
  void handle(const FrameView& f, std::int64_t now_ns) {
    const std::int16_t prev_seq = last_seq[f.type];
    last_seq[f.type] = f.seq;
    const bool had_reset = reset_fault.has_value();
    struct FreezeAtReset {  // runs after the frame was handled
      Impl& s;
      bool had;
      std::int16_t prev;
      std::uint8_t seq;
      ~FreezeAtReset() {
        if (had || !s.reset_fault) return;
        DecoderStats d = s.decoder.stats();
        if (prev >= 0) d.dropped -= std::min<std::uint64_t>(d.dropped, static_cast<std::uint8_t>(seq - prev - 1));
        s.decoder_at_reset = d;
      }
    } freeze{*this, had_reset, prev_seq, f.seq};
    auto msg = decode_message(f);
    if (!msg) {
      ++unknown;
      return;
    }
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, GatewayInfo>) {
            info = v;
          } else if constexpr (std::is_same_v<T, Ack>) {
            acks.push_back(v);
            if (acks.size() > kRecentAcks) acks.pop_front();
          } else if constexpr (std::is_same_v<T, ImuCalibrationReadback>) {
            readbacks.push_back(v);
            if (readbacks.size() > kRecentAcks) readbacks.pop_front();
          } else if constexpr (std::is_same_v<T, WatchdogStatus>) {
            if (reset_fault) return;
            // A trip after this session drove the servos: it stalled past the timeout.
            const bool new_trip = v.state == WatchdogState::tripped &&
                                  (!wd_status || wd_status->state != WatchdogState::tripped || wd_status->trips != v.trips);
            if (new_trip && sent_reference.load()) ++faults.watchdog_trips;
            wd_status = v;
          } else if constexpr (std::is_same_v<T, ImuOutputStatus>) {
            imu_output = v;
            ++imu_output_reports;
          } else if constexpr (std::is_same_v<T, ImuCalibrated>) {
            if (!reset_fault) assembler.feed(v);
          } else if constexpr (std::is_same_v<T, GatewayStatus>) {
            if (!clock_went_back(v.t_gateway_us) && !reset_fault) gw_status = v;
          } else if constexpr (std::is_same_v<T, ServoTelemetry> || std::is_same_v<T, ImuData> ||
                               std::is_same_v<T, ReducedSample>) {
            last_telemetry_ns = now_ns;
            if (clock_went_back(v.t_gateway_us) || reset_fault) return;  // a new time base: not this session's
            if constexpr (std::is_same_v<T, ServoTelemetry>) {
              last_servo_ns[static_cast<std::size_t>(v.servo)] = now_ns;
            } else if constexpr (std::is_same_v<T, ReducedSample>) {
              last_servo_ns = {now_ns, now_ns};
            }
            assembler.feed(v);
          }
        },
        *msg);
  }

  // Called with `m` held; returns samples completed.
  std::size_t collect(std::int64_t now_ns) {
    scratch.clear();
    const std::size_t n = assembler.take(scratch);
    if (!scratch.empty()) last_sample_t_s = scratch.back().t_device_s;
    for (auto& s : scratch) queue.push_back(std::move(s));
    while (queue.size() > o.max_queued_samples) {
      queue.pop_front();
      ++discarded;
    }
    if (snapshots.empty() || now_ns - snapshots.back().t_ns >= kSnapshotEveryNs) {
      snapshots.push_back({now_ns, decoder.stats().good, assembler.stats().samples, assembler.stats().imu_samples,
                           last_sample_t_s});
      while (snapshots.size() > 2 && now_ns - snapshots[1].t_ns >= kRateWindowNs) snapshots.pop_front();
    }
    return n;
  }

  Result<void> pump(std::int64_t deadline_ns, bool until_sample) {
    std::array<std::uint8_t, 4096> buf{};
    // A fake clock's pipe wakes a reader only at its deadline: read in 1 ms slices so
    // arrival times (link-lost timing, rates) keep millisecond resolution in tests.
    const bool slice = !clock.advances_by_itself();
    for (;;) {
      const std::int64_t start_ns = clock.now_ns();
      if (start_ns >= deadline_ns) return {};
      const std::int64_t until = slice ? std::min(deadline_ns, start_ns + kNsPerMs) : deadline_ns;
      auto got = stream->read(buf, until);
      const std::int64_t now_ns = clock.now_ns();
      keep_alive(now_ns);
      std::unique_lock lock(m);
      if (!got) {
        if (!lost) {
          ++faults.hangups;
          lost = true;
          lost_reason = got.error().code == Errc::link_lost ? "the link hung up (" + got.error().message + ")"
                                                            : "the link failed (" + got.error().message + ")";
        }
        cv.notify_all();
        return std::unexpected(got.error());
      }
      if (*got > 0) {
        decoder.feed(std::span<const std::uint8_t>(buf.data(), *got), [&](const FrameView& f) { handle(f, now_ns); });
        const std::size_t done = collect(now_ns);
        evaluate(now_ns);
        cv.notify_all();
        if (until_sample && done > 0) return {};
      } else {
        evaluate(now_ns);
      }
    }
  }

  bool has_ack(MessageType type, std::uint8_t seq, Ack& out) const {
    for (const auto& a : acks)
      if (a.acked_type == type && a.acked_seq == seq) {
        out = a;
        return true;
      }
    return false;
  }

  // A request with retries: sends make() and waits request_timeout_ms for answered(seq)
  // (checked with `m` held), retries + 1 times. true when answered, false when never.
  template <class Make, class Answered>
  Result<bool> exchange(Make make, Answered answered) {
    for (int a = 0; a <= o.retries; ++a) {
      const std::int64_t deadline = clock.now_ns() + o.request_timeout_ms * kNsPerMs;
      std::uint8_t seq = 0;
      if (auto r = send(make(), deadline, &seq); !r) return std::unexpected(r.error());
      auto got = wait_for(deadline, [&] { return answered(seq); });
      if (!got || *got) return got;
    }
    return false;
  }

  // Waits for `ready` (checked with `m` held) until deadline_ns, pumping when no receiver runs.
  template <class Pred>
  Result<bool> wait_for(std::int64_t deadline_ns, Pred ready) {
    for (;;) {
      {
        std::unique_lock lock(m);
        if (ready()) return true;
        if (lost) return imucal::fail(Errc::link_lost, lost_reason);
        if (running && clock.advances_by_itself()) {
          const std::int64_t left = deadline_ns - clock.now_ns();
          if (left <= 0) return false;
          cv.wait_for(lock, std::chrono::nanoseconds(std::min<std::int64_t>(left, 5 * kNsPerMs)));
          continue;
        }
      }
      if (clock.now_ns() >= deadline_ns) {
        std::unique_lock lock(m);
        return ready();
      }
      if (running) {
        clock.sleep_until(std::min(deadline_ns, clock.now_ns() + kNsPerMs));
      } else if (auto r = pump(std::min(deadline_ns, clock.now_ns() + kNsPerMs), false); !r) {
        return std::unexpected(r.error());
      }
    }
  }

  // Called with write_mutex held.
  Result<void> write_locked(const Message& msg, std::int64_t deadline_ns, std::uint8_t* seq_out) {
    FrameBuffer frame{};
    if (seq_out) *seq_out = encoder.next_seq(message_type(msg));
    const std::size_t n = encoder.encode(msg, frame);
    if (const auto* ref = std::get_if<Reference>(&msg)) {
      reference_counter = ref->config_counter;
      sent_reference = true;
    }
    last_tx_ns = clock.now_ns();
    return stream->write(std::span<const std::uint8_t>(frame.data(), n), deadline_ns);
  }

  // From the reading thread: a KeepAlive when this session's controller is idle.
  // Never waits for a writer (whoever holds the lock is sending anyway).
  void keep_alive(std::int64_t now_ns) {
    if (streaming.load() || !o.reference_timeout_ms || *o.reference_timeout_ms == 0) return;
    std::unique_lock lock(write_mutex, std::try_to_lock);
    if (!lock.owns_lock() || !reference_counter || now_ns - last_tx_ns < o.keep_alive_ms * kNsPerMs) return;
    if (write_locked(KeepAlive{*reference_counter}, now_ns + o.keep_alive_ms * kNsPerMs, nullptr)) ++keep_alives;
  }

  Result<void> send(const Message& msg, std::int64_t deadline_ns, std::uint8_t* seq_out = nullptr) {
    Result<void> r;
    {
      std::lock_guard lock(write_mutex);
      r = write_locked(msg, deadline_ns, seq_out);
    }
    if (!r && r.error().code == Errc::link_lost) {
      std::lock_guard lock(m);
      if (!lost) {
        ++faults.hangups;
        lost = true;
        lost_reason = "the link hung up (" + r.error().message + ")";
      }
    }
    return r;
  }

  void receiver_loop() {
    while (!stop.load()) {
      if (auto r = pump(clock.now_ns() + 20 * kNsPerMs, false); !r) break;
    }
    running = false;
    cv.notify_all();
  }
};

Session::Session(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Session::~Session() { close(); }

Result<std::unique_ptr<Session>> Session::connect(std::unique_ptr<ByteStream> stream, const SessionOptions& options) {
  if (!stream) throw std::invalid_argument("Session::connect: no stream");
  if (auto e = options.validate()) throw std::invalid_argument("SessionOptions: " + *e);
  auto impl = std::make_unique<Impl>(std::move(stream), options);
  Impl& s = *impl;
  const int attempts = options.retries + 1;
  bool answered = false;
  for (int a = 0; a < attempts && !answered; ++a) {
    const std::int64_t deadline = s.clock.now_ns() + options.request_timeout_ms * kNsPerMs;
    if (auto r = s.send(Hello{}, deadline); !r) return std::unexpected(r.error());
    auto got = s.wait_for(deadline, [&] { return s.info.has_value(); });
    if (!got) return std::unexpected(got.error());
    answered = *got;
  }
  if (!answered)
    return imucal::fail(Errc::timeout, fmt::format("no answer to hello from the gateway ({} attempts of {} ms)",
                                                   attempts, options.request_timeout_ms));
  if (s.info->protocol_version != kProtocolVersion)
    return imucal::fail(Errc::unsupported, fmt::format("the gateway speaks protocol version {}, this program {}",
                                                       s.info->protocol_version, kProtocolVersion));
  s.mode = s.info->telemetry;
  std::unique_ptr<Session> session(new Session(std::move(impl)));
  std::optional<TelemetryMode> want = options.telemetry;
  if (!want && options.full_telemetry_min_baud > 0 && s.info->baud_bps > 0)
    want = s.info->baud_bps >= options.full_telemetry_min_baud ? TelemetryMode::full : TelemetryMode::reduced;
  if (want && *want != session->impl_->mode) {
    if (auto r = session->request(LinkConfig{session->impl_->info->baud_bps, *want}); !r)
      return std::unexpected(r.error());
    session->impl_->mode = *want;
  }
  // Drivers set the watchdog and need it; watchers only ask and take any answer.
  const bool drives = options.reference_timeout_ms.has_value();
  auto wd = session->request(WatchdogConfig{options.reference_timeout_ms.value_or(kWatchdogQuery)});
  if (!wd && drives) {
    if (wd.error().code == Errc::device_nack && wd.error().message.find("unsupported") != std::string::npos)
      return imucal::fail(Errc::unsupported,
                          "the gateway has no reference watchdog (it refused watchdog_config as unsupported): "
                          "nothing would stop the servos if this program died; a reference timeout of 0 "
                          "connects without it");
    return std::unexpected(wd.error());
  }
  if (!wd && wd.error().code == Errc::link_lost) return std::unexpected(wd.error());
  {
    std::lock_guard lock(session->impl_->m);
    session->impl_->last_telemetry_ns = session->impl_->clock.now_ns();
    session->impl_->last_servo_ns.fill(session->impl_->last_telemetry_ns);
  }
  return session;
}

const GatewayInfo& Session::gateway_info() const noexcept { return *impl_->info; }
TelemetryMode Session::telemetry_mode() const noexcept { return impl_->mode; }
Clock& Session::clock() const noexcept { return impl_->clock; }
ByteStream& Session::stream() noexcept { return *impl_->stream; }

Result<void> Session::send(const Message& m, std::int64_t deadline_ns) { return impl_->send(m, deadline_ns); }

void Session::set_streaming(bool on) noexcept { impl_->streaming = on; }
std::uint16_t Session::reference_timeout_ms() const noexcept {
  return impl_->o.reference_timeout_ms.value_or(0);
}

Result<void> Session::request(const Message& msg) {
  Impl& s = *impl_;
  const MessageType type = message_type(msg);
  Ack ack;
  auto got = s.exchange([&]() -> const Message& { return msg; },
                        [&](std::uint8_t seq) { return s.has_ack(type, seq, ack); });
  if (!got) return std::unexpected(got.error());
  if (!*got)
    return imucal::fail(Errc::timeout, fmt::format("no ack for {} from the gateway ({} attempts of {} ms)",
                                                   to_string(type), s.o.retries + 1, s.o.request_timeout_ms));
  if (ack.status != AckStatus::ok)
    return imucal::fail(Errc::device_nack, fmt::format("the gateway refused {}: {}", to_string(type),
                                                       to_string(ack.status)));
  return {};
}

Result<ImuCalibrationReadback> Session::read_imu_calibration(std::uint16_t offset, std::uint8_t length) {
  Impl& s = *impl_;
  ImuCalibrationRead q{0, offset, length};
  ImuCalibrationReadback back;
  auto got = s.exchange(
      [&]() -> Message {
        q.transfer_id = s.next_read_id++;  // each attempt its own id: a late answer is not taken for the next
        return q;
      },
      [&](std::uint8_t) {
        for (const auto& b : s.readbacks)
          if (b.transfer_id == q.transfer_id && b.offset == offset) {
            back = b;
            return true;
          }
        return false;
      });
  if (!got) return std::unexpected(got.error());
  if (!*got)
    return imucal::fail(Errc::timeout, fmt::format("no imu_calibration_readback from the gateway ({} attempts of {} ms)",
                                                   s.o.retries + 1, s.o.request_timeout_ms));
  return back;
}

Result<ImuOutputStatus> Session::set_imu_output(const ImuOutputConfig& config) {
  Impl& s = *impl_;
  std::uint64_t before = 0;
  {
    std::lock_guard lock(s.m);
    before = s.imu_output_reports;
  }
  if (auto r = request(config); !r) return std::unexpected(r.error());
  // The gateway sends the status right after its ack.
  const std::int64_t deadline = s.clock.now_ns() + s.o.request_timeout_ms * kNsPerMs;
  auto got = s.wait_for(deadline, [&] { return s.imu_output_reports > before; });
  if (!got) return std::unexpected(got.error());
  std::lock_guard lock(s.m);
  if (!*got || !s.imu_output)
    return imucal::fail(Errc::timeout, fmt::format("the gateway acked imu_output_config but sent no "
                                                   "imu_output_status within {} ms",
                                                   s.o.request_timeout_ms));
  return *s.imu_output;
}

Result<void> Session::pump(std::int64_t deadline_ns, bool until_sample) {
  if (impl_->running) throw std::logic_error("Session::pump while the receiver thread runs");
  return impl_->pump(deadline_ns, until_sample);
}

void Session::start_receiver() {
  if (impl_->running) return;
  impl_->stop = false;
  impl_->running = true;
  impl_->rx = std::thread([this] { impl_->receiver_loop(); });
}

void Session::stop_receiver() noexcept {
  impl_->stop = true;
  if (impl_->rx.joinable()) impl_->rx.join();
  impl_->running = false;
}

bool Session::receiver_running() const noexcept { return impl_->running; }

void Session::wait_until(std::int64_t t_ns) {
  if (impl_->running) {
    impl_->clock.sleep_until(t_ns);
    return;
  }
  while (impl_->clock.now_ns() < t_ns) {
    if (!impl_->pump(t_ns, false)) {
      impl_->clock.sleep_until(t_ns);
      return;
    }
  }
}

std::size_t Session::take_samples(std::vector<TelemetrySample>& out) {
  std::lock_guard lock(impl_->m);
  const std::size_t n = impl_->queue.size();
  out.insert(out.end(), std::make_move_iterator(impl_->queue.begin()), std::make_move_iterator(impl_->queue.end()));
  impl_->queue.clear();
  return n;
}

std::optional<TelemetrySample> Session::latest() const {
  std::lock_guard lock(impl_->m);
  return impl_->assembler.latest();
}

LinkHealth Session::health() const {
  const Impl& s = *impl_;
  const std::int64_t now_ns = s.clock.now_ns();
  std::lock_guard lock(s.m);
  LinkHealth h;
  h.since_telemetry_s = static_cast<double>(now_ns - s.last_telemetry_ns) * 1e-9;
  h.decoder = s.decoder_at_reset ? *s.decoder_at_reset : s.decoder.stats();
  h.assembler = s.assembler.stats();
  h.samples_discarded = s.discarded;
  h.unknown_frames = s.unknown;
  h.gateway = s.gw_status;
  h.watchdog = s.wd_status;
  h.imu_output = s.imu_output;
  h.keep_alives_sent = s.keep_alives.load();
  h.device_fault = s.device_fault(now_ns);
  h.faults = s.faults;
  if (s.snapshots.size() >= 2) {
    const auto& a = s.snapshots.front();
    const auto& b = s.snapshots.back();
    // The gateway's sample clock once samples flow; the host's only for a link that
    // carries no samples (status frames alone), where no backlog of samples can be.
    const double dt_gateway = b.t_gateway_s - a.t_gateway_s;  // NaN without samples
    const double dt = dt_gateway > 0 ? dt_gateway : static_cast<double>(b.t_ns - a.t_ns) * 1e-9;
    if (dt > 0) {
      h.frames_per_s = static_cast<double>(b.good - a.good) / dt;
      h.samples_per_s = static_cast<double>(b.samples - a.samples) / dt;
      h.imu_samples_per_s = static_cast<double>(b.imu - a.imu) / dt;
    }
  }
  if (s.lost) {
    h.down_reason = s.lost_reason;
  } else if (now_ns - s.last_telemetry_ns > s.o.link_lost_ms * kNsPerMs) {
    h.down_reason = fmt::format("no telemetry for {:.0f} ms (limit {} ms)", h.since_telemetry_s * 1e3, s.o.link_lost_ms);
  }
  h.up = h.down_reason.empty();
  return h;
}

Result<void> Session::check_link() const {
  const Impl& s = *impl_;
  const std::int64_t now_ns = s.clock.now_ns();
  std::lock_guard lock(s.m);
  s.evaluate(now_ns);
  if (s.lost) return imucal::fail(Errc::link_lost, s.lost_reason);
  if (now_ns - s.last_telemetry_ns > s.o.link_lost_ms * kNsPerMs)
    return imucal::fail(Errc::link_lost,
                        fmt::format("no telemetry for {:.0f} ms (limit {} ms)",
                                    static_cast<double>(now_ns - s.last_telemetry_ns) * 1e-6, s.o.link_lost_ms));
  return {};
}

std::optional<DeviceFault> Session::device_fault() const {
  std::lock_guard lock(impl_->m);
  return impl_->device_fault(impl_->clock.now_ns());
}

std::string_view to_string(DeviceFaultKind k) noexcept {
  switch (k) {
    case DeviceFaultKind::gateway_reset: return "gateway_reset";
    case DeviceFaultKind::servo_silent: return "servo_silent";
  }
  return "?";
}

void Session::close() noexcept {
  if (!impl_) return;
  impl_->stop = true;
  if (impl_->stream) impl_->stream->close();
  if (impl_->rx.joinable()) impl_->rx.join();
  impl_->running = false;
}

}  // namespace gimbal
