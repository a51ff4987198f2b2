#pragma once
// An in-memory CAN bus for tests and the virtual gimbal. Each attach() is one
// endpoint, standing for one CAN_RAW socket on the same interface, with
// SocketCAN's defaults: a frame sent by one endpoint reaches every OTHER
// endpoint (CAN_RAW_LOOPBACK on) but not the sender (CAN_RAW_RECV_OWN_MSGS
// off); filters use SocketCAN's match rule; each endpoint has a finite receive
// queue and counts what it drops (as SO_RXQ_OVFL does).

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gimbal/clock.hpp>
#include <gimbal/export.hpp>
#include <gimbal/frame_bus.hpp>

namespace gimbal {
namespace detail {
struct MemoryCanBusState;
}

struct MemoryCanBusOptions {
  std::size_t rx_queue_frames = 256;  // per endpoint
  Clock* clock = nullptr;             // not owned, must outlive the bus; nullptr: steady_clock()
  GIMBAL_EXPORT std::optional<std::string> validate() const;
};

struct MemoryCanEndpointOptions {
  std::vector<CanFilter> filters{CanFilter{}};  // receive everything
  bool loopback = true;       // CAN_RAW_LOOPBACK: other endpoints see this one's frames
  bool receive_own = false;   // CAN_RAW_RECV_OWN_MSGS
};

// The bus state is shared: endpoints keep it alive, so they may outlive this
// object. Thread-safe: endpoints may be used from different threads.
class GIMBAL_EXPORT MemoryCanBus {
 public:
  // Throws std::invalid_argument when options fail validate().
  explicit MemoryCanBus(const MemoryCanBusOptions& options = {});
  ~MemoryCanBus();
  MemoryCanBus(const MemoryCanBus&) = delete;
  MemoryCanBus& operator=(const MemoryCanBus&) = delete;

  std::unique_ptr<FrameBus> attach(const MemoryCanEndpointOptions& options = {});
  // Delivers an error frame of class `c` to every endpoint (counted in their stats()).
  void inject_error(CanErrorClass c);
  std::size_t endpoint_count() const;

 private:
  std::shared_ptr<detail::MemoryCanBusState> state_;
};

}  // namespace gimbal
