#include <gimbal/virtual_gimbal.hpp>

#include <algorithm>
#include <atomic>
#include <functional>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "sim/gateway.hpp"

namespace gimbal {
namespace {

constexpr std::int64_t kTxServiceNs = 1'000'000;  // while bytes wait, hand them to the link every 1 ms
constexpr std::size_t kLinkBacklogBytes = 16384;     // ≈ 0.16 s at 1 Mbaud

std::string json_vec(const Eigen::Vector3d& v) { return fmt::format("[{:.17g}, {:.17g}, {:.17g}]", v.x(), v.y(), v.z()); }

}  // namespace

struct VirtualGimbal::Impl {
  explicit Impl(VirtualGimbalOptions o) : options(std::move(o)), gateway(options) {}

  const VirtualGimbalOptions options;  // the gateway keeps references into it
  mutable std::mutex mutex;            // guards gateway
  sim::Gateway gateway;
  std::mutex serve_mutex;              // one serve() at a time
  std::atomic<bool> stop_requested{false};
  std::thread thread;
  std::atomic<bool> thread_running{false};
  mutable std::mutex result_mutex;
  imucal::Result<void> result{};
  // Gateway time where the last serve() stopped: the next one goes on from there
  // (not from the next tick, which lies up to 4 ms ahead).
  std::int64_t served_until_ns = 0;

  Clock& clock() const { return options.clock ? *options.clock : steady_clock(); }
  imucal::Result<void> serve(ByteStream& link, std::int64_t duration_ns);
};

imucal::Result<void> VirtualGimbal::Impl::serve(ByteStream& link, std::int64_t duration_ns) {
  std::unique_lock serve_lock(serve_mutex, std::try_to_lock);
  if (!serve_lock.owns_lock()) throw std::logic_error("VirtualGimbal::serve: already serving");
  Clock& clk = clock();
  Clock& link_clk = link.clock();
  // Block in the link's read when its clock is ours, or both are real; else poll and sleep on ours.
  const bool blocking_read = &link_clk == &clk || (clk.advances_by_itself() && link_clk.advances_by_itself());

  const std::int64_t sim0 = served_until_ns;
  const std::int64_t clk0 = clk.now_ns();
  const auto sim_now = [&] { return clk.now_ns() - clk0 + sim0; };
  const std::int64_t end_sim =
      duration_ns < 0 ? std::numeric_limits<std::int64_t>::max() : sim0 + std::max<std::int64_t>(duration_ns, 0);

  std::vector<std::uint8_t> out;
  std::array<std::uint8_t, 512> in{};
  std::vector<std::uint8_t> backlog;
  struct Until {  // records where this serve stopped, on every way out
    Impl& impl;
    const std::function<std::int64_t()> now;
    std::int64_t end;
    ~Until() { impl.served_until_ns = std::max(impl.served_until_ns, std::min(now(), end)); }
  } until{*this, sim_now, end_sim};
  while (!stop_requested.load()) {
    std::int64_t now = sim_now();
    std::int64_t wake;
    bool late = false;
    {
      std::lock_guard lock(mutex);
      late = now - gateway.tick_ns() > sim::kTickNs && gateway.tick_ns() < end_sim;
    }
    if (late) {
      // After a stall of this process, what the host sent meanwhile waits in the link:
      // take it before the late ticks run, or the reference watchdog would see a
      // silence the host never left (a real gateway's UART and timer do not stall).
      for (;;) {
        auto got = link.read(in, link_clk.now_ns());
        if (!got) return std::unexpected(got.error());
        if (*got == 0) break;
        std::lock_guard lock(mutex);
        gateway.receive(std::span<const std::uint8_t>(in.data(), *got), now);
      }
    }
    {
      std::lock_guard lock(mutex);
      if (now >= gateway.tick_ns() && gateway.tick_ns() < end_sim) {
        if (now - gateway.tick_ns() > sim::kTickNs) gateway.count_late_tick();
        out.clear();
        gateway.take_tx(gateway.tick_ns(), out);  // what the UART sent before this (late) tick
        gateway.tick();
      } else {
        out.clear();
      }
      gateway.take_tx(now, out);
      wake = gateway.tick_ns();
      if (gateway.tx_pending()) wake = std::min(wake, now + kTxServiceNs);
    }
    if (!out.empty() || !backlog.empty()) {
      // Bytes the link does not take now wait in a bounded backlog (the USB-serial
      // driver's buffer); only beyond it are they lost — a reader that pauses loses
      // nothing, a PTY nobody reads costs no waiting.
      backlog.insert(backlog.end(), out.begin(), out.end());
      const std::uint64_t before = link.stats().tx_bytes;
      auto w = link.write(backlog, link_clk.now_ns());
      if (!w && w.error().code != Errc::timeout) return std::unexpected(w.error());
      const std::size_t went = w ? backlog.size() : std::min<std::size_t>(link.stats().tx_bytes - before, backlog.size());
      backlog.erase(backlog.begin(), backlog.begin() + static_cast<std::ptrdiff_t>(went));
      if (backlog.size() > kLinkBacklogBytes) {
        const std::size_t lost = backlog.size() - kLinkBacklogBytes;
        backlog.erase(backlog.begin(), backlog.begin() + static_cast<std::ptrdiff_t>(lost));
        std::lock_guard lock(mutex);
        gateway.count_link_loss(lost);
      }
      if (!backlog.empty()) wake = std::min(wake, now + kTxServiceNs);
    }
    if (now >= end_sim && wake >= end_sim) break;
    wake = std::min(wake, end_sim);
    now = sim_now();
    if (wake <= now) continue;

    Result<std::size_t> got = std::size_t{0};
    if (blocking_read) {
      got = link.read(in, link_clk.now_ns() + (wake - now));
    } else {
      got = link.read(in, link_clk.now_ns());
      if (got && *got == 0) clk.sleep_until(clk0 + (wake - sim0));
    }
    if (!got) return std::unexpected(got.error());
    if (*got > 0) {
      const std::int64_t t = sim_now();
      std::lock_guard lock(mutex);
      gateway.receive(std::span<const std::uint8_t>(in.data(), *got), t);
    }
  }
  return {};
}

VirtualGimbal::VirtualGimbal(VirtualGimbalOptions options) {
  if (auto e = options.validate()) throw std::invalid_argument("VirtualGimbalOptions: " + *e);
  impl_ = std::make_unique<Impl>(std::move(options));
}

VirtualGimbal::~VirtualGimbal() { stop(); }

imucal::Result<void> VirtualGimbal::serve(ByteStream& link) { return impl_->serve(link, -1); }

imucal::Result<void> VirtualGimbal::serve_for(ByteStream& link, std::int64_t duration_ns) {
  return impl_->serve(link, std::max<std::int64_t>(duration_ns, 0));
}

void VirtualGimbal::start(std::unique_ptr<ByteStream> link) {
  if (!link) throw std::invalid_argument("VirtualGimbal::start: null link");
  if (impl_->thread.joinable()) {
    if (impl_->thread_running.load()) throw std::logic_error("VirtualGimbal::start: already running");
    impl_->thread.join();  // the previous serve ended by itself (link lost)
  }
  impl_->stop_requested = false;
  impl_->thread_running = true;
  impl_->thread = std::thread([impl = impl_.get(), l = std::move(link)]() mutable {
    imucal::Result<void> r{};
    try {
      r = impl->serve(*l, -1);
    } catch (const std::exception& e) {
      r = imucal::fail(Errc::io_error, e.what(), "virtual gimbal");
    }
    l->close();
    {
      std::lock_guard lock(impl->result_mutex);
      impl->result = std::move(r);
    }
    impl->thread_running = false;
  });
}

void VirtualGimbal::stop() {
  if (!impl_) return;
  impl_->stop_requested = true;
  if (impl_->thread.joinable()) impl_->thread.join();
}

bool VirtualGimbal::running() const { return impl_->thread_running.load(); }

imucal::Result<void> VirtualGimbal::last_result() const {
  std::lock_guard lock(impl_->result_mutex);
  return impl_->result;
}

VirtualGimbalStats VirtualGimbal::stats() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->gateway.stats();
}

VirtualGimbalMotion VirtualGimbal::motion() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->gateway.motion();
}

void VirtualGimbal::schedule_faults(const FaultPlan& plan) {
  std::lock_guard lock(impl_->mutex);
  impl_->gateway.schedule_faults(plan);
}

std::vector<std::uint8_t> VirtualGimbal::imu_calibration_blob() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->gateway.imu_blob();
}

imucal::Calibration VirtualGimbal::truth() const {
  const VirtualGimbalOptions& o = impl_->options;
  imucal::Calibration c;
  c.gravity_m_s2 = o.gravity_m_s2;
  c.base_tilt_rad = o.base_tilt_rad;
  for (const auto& [name, s] : o.sensors) {
    imucal::SensorCalibration sc;
    sc.kind = s.kind;
    sc.unit = std::string(imucal::si_unit(s.kind));
    sc.model = "truth";
    sc.map = s.map;
    if (s.kind == imucal::SensorKind::accel) sc.lever_arm_m = s.lever_arm_m;
    sc.time_offset_s = o.imu_time_offset_s + s.time_offset_s;
    sc.extra["noise_sigma"] = fmt::format("{:.17g}", s.noise_sigma);
    c.sensors[name] = sc;
  }
  c.extra["field_base_uT"] = json_vec(o.field_base_uT);
  return c;
}

}  // namespace gimbal
