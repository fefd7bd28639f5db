#include "tclf/hal/virtual_can.hpp"

#include <cerrno>

namespace tclf::hal {

// ---------------------------------------------------------------------------------------------
// VirtualCanEndpoint

bool VirtualCanEndpoint::accepts(const CanFrame& frame) const {
  if (config_.filter_count == 0) {
    return true;
  }
  for (std::size_t i = 0; i < config_.filter_count; ++i) {
    if (filter_accepts(config_.filters[i], frame)) {
      return true;
    }
  }
  return false;
}

bool VirtualCanEndpoint::push_rx(const CanFrame& frame) {
  if (rx_count_ >= config_.rx_queue_length) {
    ++stats_.rx_overflow_drops;
    return false;
  }
  rx_[(rx_head_ + rx_count_) % kVirtualCanRxCapacity] = frame;
  ++rx_count_;
  return true;
}

void VirtualCanEndpoint::prune_in_flight(TimeNs now_ns) {
  while (in_flight_count_ > 0 && in_flight_due_ns_[in_flight_head_] <= now_ns) {
    in_flight_head_ = (in_flight_head_ + 1) % kVirtualCanTxCapacity;
    --in_flight_count_;
  }
}

IoResult VirtualCanEndpoint::send(const CanFrame& frame) {
  if (stats_.bus_state == BusState::down) {
    return IoResult::failure(ENETDOWN,
                             "virtual CAN endpoint is down (test hook set_bus_state(down))");
  }
  if (stats_.bus_state == BusState::bus_off) {
    return IoResult::failure(ENETDOWN,
                             "virtual CAN endpoint is bus-off (test hook set_bus_state(bus_off))");
  }
  if (!is_valid_classic_frame(frame)) {
    ++stats_.rejected_frames;
    return IoResult::failure(EINVAL,
                             "CAN frame rejected: DLC > 8 or identifier wider than 11/29 bits");
  }
  const TimeNs now_ns = bus_->clock_.now_ns();
  prune_in_flight(now_ns);
  if (tx_blocked_ || in_flight_count_ >= config_.tx_queue_length) {
    ++stats_.tx_queue_full;
    return IoResult::would_block();
  }
  const TimeNs due_ns = now_ns + bus_->config_.latency_ns;
  if (due_ns > now_ns) {
    in_flight_due_ns_[(in_flight_head_ + in_flight_count_) % kVirtualCanTxCapacity] = due_ns;
    ++in_flight_count_;
  }
  bus_->deliver_from(*this, frame, due_ns);
  ++stats_.frames_out;
  return IoResult::success();
}

IoResult VirtualCanEndpoint::receive(CanFrame& frame, TimeNs timeout_ns) {
  if (stats_.bus_state == BusState::down) {
    return IoResult::failure(ENETDOWN,
                             "virtual CAN endpoint is down (test hook set_bus_state(down))");
  }
  if (rx_count_ == 0) {
    return IoResult::would_block();
  }
  const CanFrame& next = rx_[rx_head_];
  const TimeNs now_ns = bus_->clock_.now_ns();
  if (next.rx_time_ns > now_ns) {
    // Lock-step: only a frame already in flight can arrive while we wait (see the header).
    if (timeout_ns <= 0 || next.rx_time_ns > now_ns + timeout_ns) {
      return IoResult::would_block();
    }
    bus_->clock_.sleep_until_ns(next.rx_time_ns);
  }
  frame = next;
  rx_head_ = (rx_head_ + 1) % kVirtualCanRxCapacity;
  --rx_count_;
  ++stats_.frames_in;
  return IoResult::success();
}

void VirtualCanEndpoint::service(TimeNs now_ns) {
  prune_in_flight(now_ns);
  if (stats_.bus_state == BusState::down && requested_state_ != BusState::down) {
    // The "interface" is back: same bookkeeping as a SocketCAN reopen.
    stats_.bus_state = requested_state_;
    ++stats_.reopen_count;
  }
}

void VirtualCanEndpoint::set_bus_state(BusState state) {
  requested_state_ = state;
  if (state == BusState::down) {
    // Frames queued before the interface vanished are gone, as with a closed socket.
    rx_head_ = 0;
    rx_count_ = 0;
    stats_.bus_state = state;
  } else if (stats_.bus_state != BusState::down) {
    stats_.bus_state = state;
  }
}

// ---------------------------------------------------------------------------------------------
// VirtualCanBus

VirtualCanBus::VirtualCanBus(Clock& clock, const VirtualCanConfig& config)
    : clock_(clock),
      config_(config),
      faults_enabled_(!(config.loss_probability <= 0.0 && config.corruption_probability <= 0.0 &&
                        config.duplication_probability <= 0.0)),
      rng_(config.seed) {}

std::expected<VirtualCanEndpoint*, IoResult> VirtualCanBus::attach(
    const VirtualCanEndpointConfig& config) {
  if (endpoint_count_ >= kVirtualCanMaxEndpoints) {
    return std::unexpected(IoResult::failure(
        ENOSPC, "virtual CAN bus is full: raise kVirtualCanMaxEndpoints in virtual_can.hpp"));
  }
  if (config.rx_queue_length > kVirtualCanRxCapacity ||
      config.tx_queue_length > kVirtualCanTxCapacity ||
      config.filter_count > kVirtualCanMaxFilters) {
    return std::unexpected(IoResult::failure(
        EINVAL, "virtual CAN endpoint config exceeds kVirtualCanRxCapacity/TxCapacity/MaxFilters"));
  }
  VirtualCanEndpoint& endpoint = endpoints_[endpoint_count_++];
  endpoint.bus_ = this;
  endpoint.config_ = config;
  return &endpoint;
}

void VirtualCanBus::set_bus_state(BusState state) {
  for (std::size_t i = 0; i < endpoint_count_; ++i) {
    endpoints_[i].set_bus_state(state);
  }
}

void VirtualCanBus::deliver_from(const VirtualCanEndpoint& sender, const CanFrame& frame,
                                 TimeNs due_ns) {
  for (std::size_t i = 0; i < endpoint_count_; ++i) {
    VirtualCanEndpoint& receiver = endpoints_[i];
    if (&receiver == &sender || receiver.stats_.bus_state == BusState::down ||
        receiver.stats_.bus_state == BusState::bus_off || !receiver.accepts(frame)) {
      continue;
    }
    // Four draws per delivery, always in the same order, so the trace depends only on the seed
    // and the sequence of calls. A fault-free bus skips them: no draw can be below 0, and the
    // generator's state is seen only through these draws.
    bool lost = false;
    bool corrupted = false;
    bool duplicated = false;
    std::uint64_t bit_draw = 0;
    if (faults_enabled_) {
      lost = rng_.uniform01() < config_.loss_probability;
      corrupted = rng_.uniform01() < config_.corruption_probability;
      duplicated = rng_.uniform01() < config_.duplication_probability;
      bit_draw = rng_.next();
    }
    if (lost) {
      ++fault_stats_.lost;
      continue;
    }
    CanFrame copy = frame;
    // A CAN bus is serial: a frame never overtakes one sent before it, whatever the latency.
    const TimeNs last_due_ns =
        receiver.rx_count_ > 0
            ? receiver.rx_[(receiver.rx_head_ + receiver.rx_count_ - 1) % kVirtualCanRxCapacity]
                  .rx_time_ns
            : due_ns;
    copy.rx_time_ns = due_ns > last_due_ns ? due_ns : last_due_ns;
    if (corrupted && copy.dlc > 0) {
      const std::uint64_t bit = bit_draw % (static_cast<std::uint64_t>(copy.dlc) * 8U);
      const auto byte = static_cast<std::size_t>(bit / 8U);  // size_t: 32-bit targets too
      copy.data[byte] = static_cast<std::uint8_t>(copy.data[byte] ^ (1U << (bit % 8U)));
      ++fault_stats_.corrupted;
    }
    if (receiver.push_rx(copy)) {
      ++fault_stats_.deliveries;
    }
    if (duplicated) {
      ++fault_stats_.duplicated;
      if (receiver.push_rx(copy)) {
        ++fault_stats_.deliveries;
      }
    }
  }
}

}  // namespace tclf::hal
