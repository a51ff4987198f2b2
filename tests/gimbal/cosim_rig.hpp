#pragma once
// The PC side (Session, Controller) and the in-process virtual gimbal on one fake
// time, in one thread: the host's clock runs the gimbal whenever the host sleeps
// (CoSimClock::sleep_until(t) serves the gimbal up to t), so a run goes as fast as
// the CPU allows, is exactly repeatable, and neither side can outrun the other.

#include <memory>
#include <optional>

#include <gimbal/clock.hpp>
#include <gimbal/fault_injection.hpp>
#include <gimbal/memory_pipe.hpp>
#include <gimbal/session.hpp>
#include <gimbal/virtual_gimbal.hpp>

namespace gimbal::testing {

class CoSimClock final : public Clock {
 public:
  std::int64_t now_ns() const override { return device_clock.now_ns(); }
  void sleep_until(std::int64_t t_ns) override {
    if (gimbal && device && !serving_ && t_ns > now_ns()) {
      serving_ = true;
      auto r = gimbal->serve_for(*device, t_ns - now_ns());
      serving_ = false;
      if (!r) {
        served = r;
        device = nullptr;  // the device end is gone: time just passes now
      }
    }
    if (t_ns > now_ns()) device_clock.set_ns(t_ns);
  }
  bool advances_by_itself() const noexcept override { return false; }

  FakeClock device_clock;  // the gimbal's own clock (it must not call back into this one)
  VirtualGimbal* gimbal = nullptr;
  ByteStream* device = nullptr;
  imucal::Result<void> served{};

 private:
  bool serving_ = false;
};

struct CoSimRig {
  explicit CoSimRig(VirtualGimbalOptions vo = {}, const FaultPlan& plan = {}, MemoryPipeOptions po = {}) {
    vo.clock = &clock.device_clock;
    po.clock = &clock;
    auto pipe = make_memory_pipe(po);
    host = std::move(pipe.host);
    device = std::move(pipe.device);
    if (!plan.link_faults().empty()) {
      auto f = std::make_unique<FaultInjectingStream>(std::move(device), plan.link_faults(), [this, po] {
        auto p = make_memory_pipe(po);
        replugged_host = std::move(p.host);
        return std::move(p.device);
      });
      injector = f.get();
      device = std::move(f);
    }
    gimbal = std::make_unique<VirtualGimbal>(vo);
    gimbal->schedule_faults(plan);
    clock.gimbal = gimbal.get();
    clock.device = device.get();
  }
  // Session over the host end (taken).
  imucal::Result<std::unique_ptr<Session>> connect(SessionOptions so = {}) {
    return Session::connect(std::move(host), so);
  }

  CoSimClock clock;
  std::unique_ptr<ByteStream> host, device, replugged_host;
  FaultInjectingStream* injector = nullptr;
  std::unique_ptr<VirtualGimbal> gimbal;
};

}  // namespace gimbal::testing
