#include <gimbal/fault_injection.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <mutex>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

namespace gimbal {

namespace {

constexpr std::array<std::pair<FaultKind, std::string_view>, 6> kKinds{{
    {FaultKind::drop, "drop"},
    {FaultKind::flip, "flip"},
    {FaultKind::garbage, "garbage"},
    {FaultKind::unplug, "unplug"},
    {FaultKind::reset, "reset"},
    {FaultKind::silent, "silent"},
}};

std::optional<double> to_number(std::string_view s) {
  double v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || p != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

imucal::Error spec_error(std::string_view item, std::string_view why) {
  return imucal::Error{Errc::parse_error, fmt::format("fault \"{}\": {}", item, why), "", 0, 0};
}

}  // namespace

std::string_view to_string(FaultKind k) noexcept {
  for (const auto& [v, n] : kKinds)
    if (v == k) return n;
  return "?";
}

std::optional<FaultKind> parse_fault_kind(std::string_view s) noexcept {
  for (const auto& [v, n] : kKinds)
    if (n == s) return v;
  return std::nullopt;
}

FaultPlan FaultPlan::link_faults() const {
  FaultPlan p{seed, {}};
  for (const auto& e : events)
    if (is_link_fault(e.kind)) p.events.push_back(e);
  return p;
}

FaultPlan FaultPlan::device_faults() const {
  FaultPlan p{seed, {}};
  for (const auto& e : events)
    if (!is_link_fault(e.kind)) p.events.push_back(e);
  return p;
}

std::string FaultPlan::to_text() const {
  std::string out = fmt::format("seed={}", seed);
  for (const auto& e : events) {
    out += fmt::format(",{}@{:g}", to_string(e.kind), static_cast<double>(e.at_ns) * 1e-9);
    switch (e.kind) {
      case FaultKind::drop:
      case FaultKind::flip:
      case FaultKind::garbage: out += fmt::format(":{}", e.bytes); break;
      case FaultKind::unplug:
        if (e.outage_ns >= 0) out += fmt::format(":{:g}", static_cast<double>(e.outage_ns) * 1e-9);
        break;
      case FaultKind::silent: out += fmt::format(":{}", to_string(e.servo)); break;
      case FaultKind::reset: break;
    }
  }
  return out;
}

std::optional<std::string> FaultPlan::validate() const {
  for (const auto& e : events) {
    if (e.at_ns < 0) return fmt::format("{}: the time must be >= 0", to_string(e.kind));
    if ((e.kind == FaultKind::drop || e.kind == FaultKind::flip || e.kind == FaultKind::garbage) && e.bytes == 0)
      return fmt::format("{}: the byte count must be > 0", to_string(e.kind));
    if (e.kind == FaultKind::unplug && e.outage_ns < -1) return "unplug: the outage must be >= 0 (or -1: for good)";
  }
  return std::nullopt;
}

Result<FaultPlan> FaultPlan::parse(std::string_view text) {
  FaultPlan plan;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t comma = std::min(text.find(',', pos), text.size());
    const std::string_view item = trim(text.substr(pos, comma - pos));
    pos = comma + 1;
    if (item.empty()) {
      if (comma >= text.size()) break;
      continue;
    }
    if (item.starts_with("seed=")) {
      const auto v = to_number(item.substr(5));
      if (!v || *v < 0 || *v != std::floor(*v)) return std::unexpected(spec_error(item, "expected seed=N (N >= 0)"));
      plan.seed = static_cast<std::uint64_t>(*v);
      continue;
    }
    const std::size_t at = item.find('@');
    const auto kind = parse_fault_kind(item.substr(0, std::min(at, item.size())));
    if (!kind)
      return std::unexpected(spec_error(item, "expected KIND@SECONDS[:ARG] with KIND drop, flip, garbage, unplug, "
                                              "reset or silent, or seed=N"));
    if (at == std::string_view::npos) return std::unexpected(spec_error(item, "missing @SECONDS"));
    const std::string_view rest = item.substr(at + 1);
    const std::size_t colon = rest.find(':');
    const auto t_s = to_number(rest.substr(0, std::min(colon, rest.size())));
    if (!t_s || *t_s < 0) return std::unexpected(spec_error(item, "expected a time in seconds >= 0 after @"));
    FaultEvent e;
    e.kind = *kind;
    e.at_ns = std::llround(*t_s * 1e9);
    const std::optional<std::string_view> arg =
        colon == std::string_view::npos ? std::nullopt : std::optional(rest.substr(colon + 1));
    switch (*kind) {
      case FaultKind::drop:
      case FaultKind::flip:
      case FaultKind::garbage: {
        const auto n = arg ? to_number(*arg) : std::optional<double>(1.0);
        if (!n || *n < 1 || *n > 1e9 || *n != std::floor(*n))
          return std::unexpected(spec_error(item, "expected a byte count >= 1 after ':'"));
        e.bytes = static_cast<std::uint32_t>(*n);
        break;
      }
      case FaultKind::unplug:
        if (arg) {
          const auto d = to_number(*arg);
          if (!d || *d < 0) return std::unexpected(spec_error(item, "expected an outage in seconds >= 0 after ':'"));
          e.outage_ns = std::llround(*d * 1e9);
        }
        break;
      case FaultKind::silent: {
        const auto s = arg ? parse_servo_id(*arg) : std::nullopt;
        if (!s) return std::unexpected(spec_error(item, "expected the servo after ':' (x or y)"));
        e.servo = *s;
        break;
      }
      case FaultKind::reset:
        if (arg) return std::unexpected(spec_error(item, "reset takes no argument"));
        break;
    }
    plan.events.push_back(e);
  }
  std::stable_sort(plan.events.begin(), plan.events.end(),
                   [](const FaultEvent& a, const FaultEvent& b) { return a.at_ns < b.at_ns; });
  return plan;
}

struct FaultInjectingStream::Impl {
  struct Pending {
    FaultEvent e;
    std::uint32_t left;  // bytes still to hit (drop, flip, garbage)
  };

  Impl(std::unique_ptr<ByteStream> in, FaultPlan p, ReplugFn r)
      : inner(std::move(in)), clock(inner->clock()), rng(p.seed), replug(std::move(r)) {
    t0_ns = clock.now_ns();
    for (const auto& e : p.events)
      if (is_link_fault(e.kind)) pending.push_back({e, e.bytes});
    std::stable_sort(pending.begin(), pending.end(),
                     [](const Pending& a, const Pending& b) { return a.e.at_ns < b.e.at_ns; });
  }

  std::shared_ptr<ByteStream> inner;
  Clock& clock;
  std::int64_t t0_ns = 0;
  std::mt19937_64 rng;
  ReplugFn replug;
  mutable std::mutex m;
  std::vector<Pending> pending;
  FaultCounters c;
  bool plugged = true;
  bool gone = false;                  // unplugged for good: the caller sees link_lost
  std::int64_t replug_at_ns = -1;     // absolute, while unplugged with an outage
  bool closed = false;
  std::uint64_t tx = 0, rx = 0;

  // With `m` held: plays the unplug/replug events due by now.
  void advance(std::int64_t now_ns) {
    if (!plugged && !gone && replug_at_ns >= 0 && now_ns >= replug_at_ns) {
      std::unique_ptr<ByteStream> next = replug ? replug() : nullptr;
      if (next) {
        inner = std::shared_ptr<ByteStream>(std::move(next));
        plugged = true;
        ++c.replugs;
      } else {
        gone = true;
      }
      replug_at_ns = -1;
    }
    if (!plugged) return;
    for (auto it = pending.begin(); it != pending.end(); ++it) {
      if (it->e.kind != FaultKind::unplug || t0_ns + it->e.at_ns > now_ns) continue;
      const FaultEvent e = it->e;
      pending.erase(it);
      inner->close();
      plugged = false;
      ++c.unplugs;
      if (e.outage_ns < 0 || !replug)
        gone = true;
      else
        replug_at_ns = t0_ns + e.at_ns + e.outage_ns;
      return;
    }
  }

  // With `m` held: the bytes that go on the line for `data`; cum[k] = caller bytes
  // fully represented once k output bytes went.
  void damage(std::span<const std::uint8_t> data, std::int64_t now_ns, std::vector<std::uint8_t>& out,
              std::vector<std::size_t>& cum) {
    out.clear();
    cum.assign(1, 0);
    for (auto& p : pending) {
      if (p.e.kind != FaultKind::garbage || p.left == 0 || t0_ns + p.e.at_ns > now_ns) continue;
      for (; p.left > 0; --p.left) {
        out.push_back(static_cast<std::uint8_t>(std::uniform_int_distribution<int>(0, 255)(rng)));
        cum.push_back(0);
        ++c.garbage_bytes;
      }
    }
    for (std::size_t i = 0; i < data.size(); ++i) {
      std::uint8_t b = data[i];
      bool dropped = false;
      for (auto& p : pending) {
        if (p.left == 0 || t0_ns + p.e.at_ns > now_ns) continue;
        if (p.e.kind == FaultKind::drop && !dropped) {
          --p.left;
          ++c.bytes_dropped;
          dropped = true;
        } else if (p.e.kind == FaultKind::flip && !dropped) {
          --p.left;
          ++c.bits_flipped;
          b ^= static_cast<std::uint8_t>(1u << std::uniform_int_distribution<int>(0, 7)(rng));
        }
      }
      if (dropped) {
        cum.back() = i + 1;
        continue;
      }
      out.push_back(b);
      cum.push_back(i + 1);
    }
    if (out.empty()) cum.back() = data.size();
    std::erase_if(pending, [](const Pending& p) { return p.e.kind != FaultKind::unplug && p.left == 0; });
  }
};

FaultInjectingStream::FaultInjectingStream(std::unique_ptr<ByteStream> inner, FaultPlan plan, ReplugFn replug) {
  if (!inner) throw std::invalid_argument("FaultInjectingStream: no stream");
  if (auto e = plan.validate()) throw std::invalid_argument("FaultPlan: " + *e);
  impl_ = std::make_unique<Impl>(std::move(inner), std::move(plan), std::move(replug));
}

FaultInjectingStream::~FaultInjectingStream() { close(); }

Result<std::size_t> FaultInjectingStream::read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) {
  std::shared_ptr<ByteStream> in;
  std::int64_t wake_ns = deadline_ns;
  {
    std::lock_guard lock(impl_->m);
    if (impl_->closed) return imucal::fail(Errc::io_error, "read on a closed stream", "fault injector");
    impl_->advance(impl_->clock.now_ns());
    if (impl_->gone) return imucal::fail(Errc::link_lost, "hangup (injected: cable pulled)", "fault injector");
    if (impl_->plugged) {
      in = impl_->inner;
      // Wake in time for the next unplug.
      for (const auto& p : impl_->pending)
        if (p.e.kind == FaultKind::unplug) wake_ns = std::min(wake_ns, impl_->t0_ns + p.e.at_ns);
    } else if (impl_->replug_at_ns >= 0) {
      wake_ns = std::min(wake_ns, impl_->replug_at_ns);
    }
  }
  if (!in) {  // the cable is out: nothing arrives
    impl_->clock.sleep_until(std::max(wake_ns, impl_->clock.now_ns()));
    return std::size_t{0};
  }
  auto r = in->read(buf, std::max(wake_ns, impl_->clock.now_ns()));
  std::lock_guard lock(impl_->m);
  if (!r && (!impl_->plugged || impl_->inner != in)) return std::size_t{0};  // our own unplug closed it
  if (r) impl_->rx += *r;
  return r;
}

Result<void> FaultInjectingStream::write(std::span<const std::uint8_t> data, std::int64_t deadline_ns) {
  std::vector<std::uint8_t> out;
  std::vector<std::size_t> cum;
  std::shared_ptr<ByteStream> in;
  {
    std::lock_guard lock(impl_->m);
    if (impl_->closed) return imucal::fail(Errc::io_error, "write on a closed stream", "fault injector");
    const std::int64_t now_ns = impl_->clock.now_ns();
    impl_->advance(now_ns);
    if (impl_->gone) return imucal::fail(Errc::link_lost, "hangup (injected: cable pulled)", "fault injector");
    if (!impl_->plugged) {
      impl_->c.bytes_lost_unplugged += data.size();
      impl_->tx += data.size();
      return {};
    }
    impl_->damage(data, now_ns, out, cum);
    in = impl_->inner;
  }
  const std::uint64_t before = in->stats().tx_bytes;
  auto r = out.empty() ? Result<void>{} : in->write(out, deadline_ns);
  std::lock_guard lock(impl_->m);
  if (r) {
    impl_->tx += data.size();
    return r;
  }
  if (!impl_->plugged || impl_->inner != in) {  // unplugged meanwhile: the bytes are gone
    impl_->tx += data.size();
    return {};
  }
  const std::uint64_t went = std::min<std::uint64_t>(in->stats().tx_bytes - before, out.size());
  impl_->tx += cum[static_cast<std::size_t>(went)];
  return r;
}

void FaultInjectingStream::close() noexcept {
  std::shared_ptr<ByteStream> in;
  {
    std::lock_guard lock(impl_->m);
    impl_->closed = true;
    in = impl_->inner;
  }
  if (in) in->close();
}

ByteStreamStats FaultInjectingStream::stats() const {
  std::shared_ptr<ByteStream> in;
  ByteStreamStats s;
  {
    std::lock_guard lock(impl_->m);
    in = impl_->inner;
    s.tx_bytes = impl_->tx;
    s.rx_bytes = impl_->rx;
    s.faults_dropped = impl_->c.bytes_dropped;
    s.faults_flipped = impl_->c.bits_flipped;
    s.faults_inserted = impl_->c.garbage_bytes;
  }
  return s;
}

Clock& FaultInjectingStream::clock() const { return impl_->clock; }

FaultCounters FaultInjectingStream::counters() const {
  std::lock_guard lock(impl_->m);
  return impl_->c;
}

bool FaultInjectingStream::plugged() const {
  std::lock_guard lock(impl_->m);
  return impl_->plugged;
}

}  // namespace gimbal
