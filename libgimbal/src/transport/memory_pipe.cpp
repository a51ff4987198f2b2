#include <gimbal/memory_pipe.hpp>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

namespace gimbal {
namespace {

constexpr std::int64_t kBitsPerByte = 10;  // 8N1: start + 8 data + stop

bool is_probability(double p) { return p >= 0.0 && p <= 1.0; }

// Bytes that arrive together at release_ns.
struct Segment {
  std::size_t count;
  std::int64_t release_ns;
};

// One direction of the pipe.
struct Channel {
  Channel(const FaultSchedule& f, std::int64_t baud_bit_s, int chunk, std::int64_t latency_timer_ns)
      : faults(f), rng(f.seed), baud(baud_bit_s), chunk_bytes(chunk), latency_ns(latency_timer_ns) {}

  FaultSchedule faults;
  std::mt19937_64 rng;
  std::int64_t baud;
  int chunk_bytes;
  std::int64_t latency_ns;

  std::deque<std::uint8_t> bytes;
  std::deque<Segment> segments;
  // The line is busy until base_ns + bits * 1e9 / baud (kept as a bit count, so
  // no rounding accumulates: 1000 bytes at 115200 take exactly 86805556 ns).
  std::int64_t line_base_ns = 0;
  std::int64_t line_bits = 0;
  bool chunk_open = false;
  std::int64_t chunk_first_ns = 0;
  std::uint64_t bytes_in = 0;
  bool stalled = false;
  std::uint64_t dropped = 0, flipped = 0, inserted = 0;

  std::int64_t line_free_ns() const {
    if (baud == 0) return line_base_ns;
    return line_base_ns + (line_bits * 1'000'000'000 + baud - 1) / baud;
  }

  bool chance(double p) {
    if (p <= 0.0) return false;
    return std::uniform_real_distribution<double>(0.0, 1.0)(rng) < p;
  }

  void put_on_line(std::uint8_t b, std::int64_t now_ns) {
    if (line_free_ns() <= now_ns) {
      line_base_ns = now_ns;
      line_bits = 0;
    }
    line_bits += kBitsPerByte;
    const std::int64_t arrive_ns = line_free_ns();
    bytes.push_back(b);
    if (chunk_bytes <= 0) {
      if (!segments.empty() && segments.back().release_ns == arrive_ns)
        ++segments.back().count;
      else
        segments.push_back({1, arrive_ns});
      return;
    }
    if (chunk_open && arrive_ns > chunk_first_ns + latency_ns) chunk_open = false;  // timer already fired
    if (!chunk_open) {
      segments.push_back({0, arrive_ns + latency_ns});
      chunk_open = true;
      chunk_first_ns = arrive_ns;
    }
    if (++segments.back().count == static_cast<std::size_t>(chunk_bytes)) {
      segments.back().release_ns = arrive_ns;  // a full packet goes out at once
      chunk_open = false;
    }
  }

  // Returns false when the injected hangup is reached at this byte.
  bool accept(std::uint8_t b, std::int64_t now_ns) {
    const auto index = static_cast<std::int64_t>(bytes_in++);
    if (faults.hangup_at_byte >= 0 && index >= faults.hangup_at_byte) return false;
    if (!stalled && faults.stall_at_byte >= 0 && index >= faults.stall_at_byte) {
      stalled = true;
      line_base_ns = std::max(line_free_ns(), now_ns) + faults.stall_ms * 1'000'000;
      line_bits = 0;
    }
    if (chance(faults.drop_prob)) {
      ++dropped;
      return true;
    }
    if (chance(faults.flip_prob)) {
      b ^= static_cast<std::uint8_t>(1u << std::uniform_int_distribution<int>(0, 7)(rng));
      ++flipped;
    }
    put_on_line(b, now_ns);
    if (chance(faults.insert_prob)) {
      put_on_line(static_cast<std::uint8_t>(std::uniform_int_distribution<int>(0, 255)(rng)), now_ns);
      ++inserted;
    }
    return true;
  }
};

struct PipeState {
  explicit PipeState(const MemoryPipeOptions& o)
      : clock(o.clock ? *o.clock : steady_clock()),
        to_device(o.host_to_device, o.baud, 0, 0),
        to_host(o.device_to_host, o.baud, o.chunk_bytes, std::int64_t{o.latency_ms} * 1'000'000) {}

  Clock& clock;
  std::mutex mutex;
  std::condition_variable changed;
  Channel to_device;
  Channel to_host;
  bool closed[2] = {false, false};  // [0] host, [1] device
  bool hung_up = false;
  std::uint64_t rx[2] = {0, 0}, tx[2] = {0, 0};
};

class PipeEnd final : public ByteStream {
 public:
  PipeEnd(std::shared_ptr<PipeState> s, int side) : s_(std::move(s)), side_(side) {}
  ~PipeEnd() override { close(); }

  Result<std::size_t> read(std::span<std::uint8_t> buf, std::int64_t deadline_ns) override {
    std::unique_lock lock(s_->mutex);
    Channel& in = side_ == 0 ? s_->to_host : s_->to_device;
    for (;;) {
      if (s_->closed[side_]) return imucal::fail(Errc::io_error, "read on a closed stream", name());
      const std::int64_t now_ns = s_->clock.now_ns();
      std::size_t got = 0;
      while (got < buf.size() && !in.segments.empty() && in.segments.front().release_ns <= now_ns) {
        Segment& seg = in.segments.front();
        const std::size_t n = std::min(seg.count, buf.size() - got);
        std::copy_n(in.bytes.begin(), n, buf.begin() + static_cast<std::ptrdiff_t>(got));
        in.bytes.erase(in.bytes.begin(), in.bytes.begin() + static_cast<std::ptrdiff_t>(n));
        got += n;
        seg.count -= n;
        if (seg.count == 0) {
          if (in.segments.size() == 1) in.chunk_open = false;
          in.segments.pop_front();
        }
      }
      if (got > 0) {
        s_->rx[side_] += got;
        return got;
      }
      if (in.segments.empty() && (s_->hung_up || s_->closed[1 - side_]))
        return imucal::fail(Errc::link_lost, s_->hung_up ? "hangup (injected fault)" : "hangup: the other end closed",
                            name());
      if (buf.empty() || now_ns >= deadline_ns) return std::size_t{0};
      const std::int64_t wake_ns =
          in.segments.empty() ? deadline_ns : std::min(deadline_ns, in.segments.front().release_ns);
      if (s_->clock.advances_by_itself()) {
        s_->changed.wait_for(lock, std::chrono::nanoseconds(wake_ns - now_ns));
      } else {
        lock.unlock();
        s_->clock.sleep_until(wake_ns);
        lock.lock();
      }
    }
  }

  Result<void> write(std::span<const std::uint8_t> data, std::int64_t /*deadline_ns: never blocks*/) override {
    std::unique_lock lock(s_->mutex);
    if (s_->closed[side_]) return imucal::fail(Errc::io_error, "write on a closed stream", name());
    if (s_->hung_up || s_->closed[1 - side_])
      return imucal::fail(Errc::link_lost, s_->hung_up ? "hangup (injected fault)" : "hangup: the other end closed",
                          name());
    Channel& out = side_ == 0 ? s_->to_device : s_->to_host;
    const std::int64_t now_ns = s_->clock.now_ns();
    std::size_t sent = 0;
    for (std::uint8_t b : data) {
      if (!out.accept(b, now_ns)) {
        s_->hung_up = true;
        s_->tx[side_] += sent;
        lock.unlock();
        s_->changed.notify_all();
        return imucal::fail(Errc::link_lost, fmt::format("hangup (injected fault) after {} bytes", out.bytes_in - 1),
                            name());
      }
      ++sent;
    }
    s_->tx[side_] += sent;
    lock.unlock();
    s_->changed.notify_all();
    return {};
  }

  void close() noexcept override {
    {
      std::lock_guard lock(s_->mutex);
      s_->closed[side_] = true;
    }
    s_->changed.notify_all();
  }

  ByteStreamStats stats() const override {
    std::lock_guard lock(s_->mutex);
    const Channel& in = side_ == 0 ? s_->to_host : s_->to_device;
    ByteStreamStats st;
    st.rx_bytes = s_->rx[side_];
    st.tx_bytes = s_->tx[side_];
    st.faults_dropped = in.dropped;
    st.faults_flipped = in.flipped;
    st.faults_inserted = in.inserted;
    return st;
  }

  Clock& clock() const override { return s_->clock; }

 private:
  std::string name() const { return side_ == 0 ? "memory pipe (host end)" : "memory pipe (device end)"; }
  std::shared_ptr<PipeState> s_;
  int side_;
};

}  // namespace

std::optional<std::string> FaultSchedule::validate() const {
  if (!is_probability(drop_prob) || !is_probability(flip_prob) || !is_probability(insert_prob))
    return "fault probabilities must lie in [0, 1]";
  if (stall_ms < 0) return "stall_ms must not be negative";
  if (stall_at_byte < -1 || hangup_at_byte < -1) return "byte indices must be >= 0, or -1 for never";
  return std::nullopt;
}

std::optional<std::string> MemoryPipeOptions::validate() const {
  if (baud < 0) return "baud must be >= 0 (0: unlimited)";
  if (chunk_bytes < 0) return "chunk_bytes must be >= 0 (0: no chunking)";
  if (latency_ms < 0) return "latency_ms must be >= 0";
  if (auto p = host_to_device.validate()) return "host_to_device: " + *p;
  if (auto p = device_to_host.validate()) return "device_to_host: " + *p;
  return std::nullopt;
}

MemoryPipe make_memory_pipe(const MemoryPipeOptions& options) {
  if (auto problem = options.validate()) throw std::invalid_argument("MemoryPipeOptions: " + *problem);
  auto state = std::make_shared<PipeState>(options);
  return {std::make_unique<PipeEnd>(state, 0), std::make_unique<PipeEnd>(state, 1)};
}

}  // namespace gimbal
