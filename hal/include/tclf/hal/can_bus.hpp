#pragma once
// CAN bus interface (classic CAN 2.0, 8-byte payloads). One object per interface/endpoint.
// Every call is non-blocking except receive() with a positive timeout, returns an IoResult,
// never throws and never allocates after open.
#include <array>
#include <cstdint>

#include "tclf/hal/clock.hpp"
#include "tclf/hal/io_result.hpp"

namespace tclf::hal {

struct CanFrame {
  std::uint32_t id = 0;          // 11-bit standard or 29-bit extended identifier
  bool extended = false;         // 29-bit identifier
  bool rtr = false;              // remote transmission request
  std::uint8_t dlc = 0;          // data length code, 0..8
  std::array<std::uint8_t, 8> data{};
  TimeNs rx_time_ns = 0;         // receive timestamp on the monotonic clock (0 on frames we send)
};

// Fault confinement state (ISO 11898-1), decoded from error frames by the backend.
enum class BusState : std::uint8_t {
  error_active,   // normal
  error_warning,  // an error counter passed 96
  error_passive,  // an error counter passed 127: still talking, but degraded
  bus_off,        // TEC passed 255: this node is off the bus
  down,           // the interface is down or gone (ENETDOWN/ENODEV); the backend is reopening it
};

constexpr const char* to_string(BusState state) {
  switch (state) {
    case BusState::error_active: return "error-active";
    case BusState::error_warning: return "error-warning";
    case BusState::error_passive: return "error-passive";
    case BusState::bus_off: return "bus-off";
    case BusState::down: return "down";
  }
  return "unknown";
}

struct CanStats {
  std::uint64_t frames_in = 0;
  std::uint64_t frames_out = 0;
  std::uint64_t tx_queue_full = 0;     // ENOBUFS/EAGAIN on send: the frame was not queued
  std::uint64_t rx_overflow_drops = 0; // frames the kernel (or virtual bus) dropped before we read
  std::uint64_t error_frames = 0;
  std::uint64_t rejected_frames = 0;   // bad length / CAN FD on a classic socket / bad DLC
  std::uint64_t reopen_count = 0;      // successful reopen after the interface came back
  BusState bus_state = BusState::error_active;
};

// An acceptance filter, as in CAN_RAW_FILTER: accept when (frame.id & mask) == (id & mask).
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
  bool extended = false;
};

// True when frame passes filter (CAN_RAW_FILTER semantics; standard and extended kept apart).
[[nodiscard]] constexpr bool filter_accepts(const CanFilter& filter, const CanFrame& frame) {
  return filter.extended == frame.extended && (frame.id & filter.mask) == (filter.id & filter.mask);
}

// True for a frame a classic CAN controller can send: DLC 0..8, 11-bit or 29-bit identifier.
[[nodiscard]] constexpr bool is_valid_classic_frame(const CanFrame& frame) {
  const std::uint32_t id_limit = frame.extended ? 0x1FFF'FFFFU : 0x7FFU;
  return frame.dlc <= 8 && frame.id <= id_limit;
}

class CanBus {
 public:
  virtual ~CanBus() = default;

  // Queue one frame. would_block when the TX queue is full (counted in stats().tx_queue_full).
  virtual IoResult send(const CanFrame& frame) = 0;

  // Receive one frame, waiting at most timeout_ns (0 = poll). would_block on timeout.
  virtual IoResult receive(CanFrame& frame, TimeNs timeout_ns) = 0;

  // Periodic housekeeping from the control loop: retries a lost interface with bounded backoff.
  // Cheap when the bus is healthy.
  virtual void service(TimeNs now_ns) = 0;

  [[nodiscard]] virtual const CanStats& stats() const = 0;
};

}  // namespace tclf::hal
