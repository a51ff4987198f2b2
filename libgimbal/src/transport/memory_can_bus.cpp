#include <gimbal/memory_can_bus.hpp>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <stdexcept>

namespace gimbal {

namespace detail {
struct MemoryCanBusState {
  explicit MemoryCanBusState(const MemoryCanBusOptions& o) : clock(o.clock ? *o.clock : steady_clock()), queue_max(o.rx_queue_frames) {}

  struct Endpoint {
    MemoryCanEndpointOptions options;
    std::deque<CanFrame> queue;
    FrameBusStats stats;
    bool closed = false;
  };

  Clock& clock;
  std::size_t queue_max;
  mutable std::mutex mutex;
  std::condition_variable changed;
  std::vector<Endpoint*> endpoints;

  void deliver(Endpoint& to, const CanFrame& f) {
    if (to.closed || !passes(to.options.filters, f)) return;
    if (to.queue.size() >= queue_max) {
      ++to.stats.rx_overflow_drops;
      return;
    }
    to.queue.push_back(f);
  }
};
}  // namespace detail

namespace {

class MemoryCanEndpoint final : public FrameBus {
 public:
  using State = detail::MemoryCanBusState;

  MemoryCanEndpoint(std::shared_ptr<State> s, const MemoryCanEndpointOptions& o) : s_(std::move(s)) {
    self_.options = o;
    std::lock_guard lock(s_->mutex);
    s_->endpoints.push_back(&self_);
  }
  ~MemoryCanEndpoint() override {
    close();
    std::lock_guard lock(s_->mutex);
    std::erase(s_->endpoints, &self_);
  }

  Result<void> send(const CanFrame& frame) override {
    check_frame(frame);
    {
      std::lock_guard lock(s_->mutex);
      if (self_.closed) return imucal::fail(Errc::io_error, "send on a closed CAN endpoint");
      CanFrame f = frame;
      f.t_ns = s_->clock.now_ns();
      for (State::Endpoint* e : s_->endpoints) {
        if (e == &self_ ? self_.options.receive_own : self_.options.loopback) s_->deliver(*e, f);
      }
      ++self_.stats.tx_frames;
    }
    s_->changed.notify_all();
    return {};
  }

  Result<std::optional<CanFrame>> receive(std::int64_t deadline_ns) override {
    std::unique_lock lock(s_->mutex);
    for (;;) {
      if (self_.closed) return imucal::fail(Errc::io_error, "receive on a closed CAN endpoint");
      if (!self_.queue.empty()) {
        CanFrame f = self_.queue.front();
        self_.queue.pop_front();
        ++self_.stats.rx_frames;
        return f;
      }
      const std::int64_t now_ns = s_->clock.now_ns();
      if (now_ns >= deadline_ns) return std::optional<CanFrame>{};
      if (s_->clock.advances_by_itself()) {
        s_->changed.wait_for(lock, std::chrono::nanoseconds(deadline_ns - now_ns));
      } else {
        lock.unlock();
        s_->clock.sleep_until(deadline_ns);
        lock.lock();
      }
    }
  }

  Result<void> set_filters(std::span<const CanFilter> filters) override {
    std::lock_guard lock(s_->mutex);
    if (self_.closed) return imucal::fail(Errc::io_error, "set_filters on a closed CAN endpoint");
    self_.options.filters.assign(filters.begin(), filters.end());
    return {};
  }

  FrameBusStats stats() const override {
    std::lock_guard lock(s_->mutex);
    return self_.stats;
  }

  Clock& clock() const override { return s_->clock; }

  void close() noexcept override {
    {
      std::lock_guard lock(s_->mutex);
      self_.closed = true;
      self_.queue.clear();
    }
    s_->changed.notify_all();
  }

 private:
  std::shared_ptr<State> s_;
  State::Endpoint self_;
};

}  // namespace

std::optional<std::string> MemoryCanBusOptions::validate() const {
  if (rx_queue_frames == 0) return "rx_queue_frames must be at least 1";
  return std::nullopt;
}

MemoryCanBus::MemoryCanBus(const MemoryCanBusOptions& options) {
  if (auto problem = options.validate()) throw std::invalid_argument("MemoryCanBusOptions: " + *problem);
  state_ = std::make_shared<detail::MemoryCanBusState>(options);
}

MemoryCanBus::~MemoryCanBus() = default;

std::unique_ptr<FrameBus> MemoryCanBus::attach(const MemoryCanEndpointOptions& options) {
  return std::make_unique<MemoryCanEndpoint>(state_, options);
}

void MemoryCanBus::inject_error(CanErrorClass c) {
  std::lock_guard lock(state_->mutex);
  for (detail::MemoryCanBusState::Endpoint* e : state_->endpoints)
    if (!e->closed) ++e->stats.errors[c];
}

std::size_t MemoryCanBus::endpoint_count() const {
  std::lock_guard lock(state_->mutex);
  return state_->endpoints.size();
}

}  // namespace gimbal
