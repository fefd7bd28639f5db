#pragma once
// In-process virtual CAN bus: several endpoints (each a CanBus) in one process. A frame sent by
// one endpoint reaches every other endpoint, in send order, after a fixed latency, with optional
// seeded loss / duplication / bit corruption. All storage is inside the objects (fixed-size ring
// buffers): nothing is allocated after construction.
//
// Lock-step semantics (read this before using a positive receive timeout):
//  - The bus is single-threaded: all endpoints are used from one thread (the SIL runner or the
//    test). Nothing can be sent while receive() waits, so receive(frame, timeout_ns > 0) only
//    waits for a frame that is already in flight: when one becomes due within the timeout it
//    calls clock.sleep_until_ns(due time) (on the SimulatedClock that jumps the time there) and
//    returns it; otherwise it returns would_block at once, without moving the clock. It never
//    blocks forever, and time passes only by the amount needed to deliver a frame.
//  - A frame's rx_time_ns is its delivery time (send time + latency).
#include <array>
#include <cstddef>
#include <cstdint>
#include <expected>
#include <span>

#include "tclf/hal/can_bus.hpp"
#include "tclf/hal/clock.hpp"

namespace tclf::hal {

inline constexpr std::size_t kVirtualCanMaxEndpoints = 8;
inline constexpr std::size_t kVirtualCanRxCapacity = 256;  // frames per endpoint receive queue
inline constexpr std::size_t kVirtualCanTxCapacity = 64;   // frames in flight per endpoint
inline constexpr std::size_t kVirtualCanMaxFilters = 16;   // as many as SocketCAN's table

struct VirtualCanConfig {
  TimeNs latency_ns = 0;                 // delivery time = send time + latency
  double loss_probability = 0.0;         // per frame and receiver
  double duplication_probability = 0.0;  // per frame and receiver: delivered twice
  double corruption_probability = 0.0;   // per frame and receiver: one random payload bit flipped
  std::uint64_t seed = 1;                // same seed + same calls -> same trace
};

struct VirtualCanEndpointConfig {
  // Frames sent but not yet delivered that the endpoint may have; more -> would_block.
  std::size_t tx_queue_length = kVirtualCanTxCapacity;
  // Receive queue length (<= kVirtualCanRxCapacity); a frame arriving at a full queue is dropped
  // and counted in rx_overflow_drops, as the kernel does with a full socket buffer.
  std::size_t rx_queue_length = kVirtualCanRxCapacity;
  std::array<CanFilter, kVirtualCanMaxFilters> filters{};
  std::size_t filter_count = 0;  // 0: accept every frame
};

// What the fault injection did, summed over all endpoints (for statistics tests).
struct VirtualCanFaultStats {
  std::uint64_t deliveries = 0;  // frame copies put into receive queues (duplicates included)
  std::uint64_t lost = 0;
  std::uint64_t duplicated = 0;
  std::uint64_t corrupted = 0;
};

// Deterministic PRNG (splitmix64): no std::random_device, same seed -> same sequence.
class SplitMix64 {
 public:
  explicit constexpr SplitMix64(std::uint64_t seed) : state_(seed) {}
  constexpr std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1) with 53 random bits.
  constexpr double uniform01() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

 private:
  std::uint64_t state_;
};

class VirtualCanBus;

class VirtualCanEndpoint final : public CanBus {
 public:
  VirtualCanEndpoint() = default;
  VirtualCanEndpoint(const VirtualCanEndpoint&) = delete;
  VirtualCanEndpoint& operator=(const VirtualCanEndpoint&) = delete;

  // would_block + tx_queue_full when tx_queue_length frames are still in flight or the TX hook
  // is set; error (ENETDOWN) when this endpoint is down or bus-off; error (EINVAL) for a frame
  // with DLC > 8 or an identifier out of range (counted in rejected_frames).
  IoResult send(const CanFrame& frame) override;
  // See the lock-step semantics at the top of this file.
  IoResult receive(CanFrame& frame, TimeNs timeout_ns) override;
  // Completes a "reopen" after the down hook was lifted (counts reopen_count), like SocketCanBus.
  void service(TimeNs now_ns) override;
  [[nodiscard]] const CanStats& stats() const override { return stats_; }

  // Test hooks for firmware fault tests.
  // down: send/receive fail with ENETDOWN until the state is set back and service() has run
  // (then reopen_count grows). bus_off: sends fail, nothing is received. error_warning /
  // error_passive: traffic flows, the state is only reported.
  void set_bus_state(BusState state);
  // true: every send returns would_block (counted in tx_queue_full), as a full socket would.
  void set_tx_blocked(bool blocked) { tx_blocked_ = blocked; }
  // Frames waiting in the receive queue (due or not).
  [[nodiscard]] std::size_t rx_pending() const { return rx_count_; }

 private:
  friend class VirtualCanBus;

  [[nodiscard]] bool accepts(const CanFrame& frame) const;
  bool push_rx(const CanFrame& frame);  // false: queue full, counted as an overflow drop
  void prune_in_flight(TimeNs now_ns);

  VirtualCanBus* bus_ = nullptr;
  VirtualCanEndpointConfig config_{};
  CanStats stats_{};
  BusState requested_state_ = BusState::error_active;  // set by the hook, applied by service()
  bool tx_blocked_ = false;

  std::array<CanFrame, kVirtualCanRxCapacity> rx_{};
  std::size_t rx_head_ = 0;
  std::size_t rx_count_ = 0;

  std::array<TimeNs, kVirtualCanTxCapacity> in_flight_due_ns_{};  // ring of delivery times
  std::size_t in_flight_head_ = 0;
  std::size_t in_flight_count_ = 0;
};

class VirtualCanBus {
 public:
  VirtualCanBus(Clock& clock, const VirtualCanConfig& config);
  VirtualCanBus(const VirtualCanBus&) = delete;
  VirtualCanBus& operator=(const VirtualCanBus&) = delete;

  // Attach a new endpoint (at most kVirtualCanMaxEndpoints). The endpoint lives inside the bus;
  // the pointer stays valid as long as the bus does.
  [[nodiscard]] std::expected<VirtualCanEndpoint*, IoResult> attach(
      const VirtualCanEndpointConfig& config = {});

  // Test hook: the same state for every endpoint (e.g. the whole bus down).
  void set_bus_state(BusState state);

  [[nodiscard]] const VirtualCanFaultStats& fault_stats() const { return fault_stats_; }
  [[nodiscard]] Clock& clock() const { return clock_; }

 private:
  friend class VirtualCanEndpoint;

  // Put frame into every other endpoint's receive queue, with fault injection.
  void deliver_from(const VirtualCanEndpoint& sender, const CanFrame& frame, TimeNs due_ns);

  Clock& clock_;
  VirtualCanConfig config_;
  bool faults_enabled_;  // any fault probability > 0 (or NaN): draw from rng_ per delivery
  SplitMix64 rng_;
  VirtualCanFaultStats fault_stats_{};
  std::array<VirtualCanEndpoint, kVirtualCanMaxEndpoints> endpoints_{};
  std::size_t endpoint_count_ = 0;
};

}  // namespace tclf::hal
