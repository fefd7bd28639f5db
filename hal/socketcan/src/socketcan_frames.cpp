#include "tclf/hal/socketcan_frames.hpp"

#include <linux/can/error.h>

#include <cstring>

namespace tclf::hal {

ReadVerdict classify_read(long n_bytes, const can_frame& raw) {
  if (n_bytes == static_cast<long>(CANFD_MTU)) {
    return ReadVerdict::rejected_fd;
  }
  if (n_bytes != static_cast<long>(CAN_MTU)) {
    return ReadVerdict::rejected_length;
  }
  if ((raw.can_id & CAN_ERR_FLAG) != 0U) {
    return ReadVerdict::error_frame;
  }
  if (raw.len > CAN_MAX_DLEN) {
    return ReadVerdict::rejected_dlc;
  }
  return ReadVerdict::data_frame;
}

CanFrame from_raw(const can_frame& raw) {
  CanFrame frame;
  frame.extended = (raw.can_id & CAN_EFF_FLAG) != 0U;
  frame.rtr = (raw.can_id & CAN_RTR_FLAG) != 0U;
  frame.id = raw.can_id & (frame.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  frame.dlc = raw.len > CAN_MAX_DLEN ? std::uint8_t{CAN_MAX_DLEN} : raw.len;
  std::memcpy(frame.data.data(), raw.data, frame.dlc);
  return frame;
}

can_frame to_raw(const CanFrame& frame) {
  can_frame raw{};
  raw.can_id =
      frame.extended ? ((frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (frame.id & CAN_SFF_MASK);
  if (frame.rtr) {
    raw.can_id |= CAN_RTR_FLAG;
  }
  raw.len = frame.dlc > CAN_MAX_DLEN ? std::uint8_t{CAN_MAX_DLEN} : frame.dlc;
  std::memcpy(raw.data, frame.data.data(), raw.len);
  return raw;
}

BusState bus_state_after_error_frame(std::uint32_t can_id, const std::array<std::uint8_t, 8>& data,
                                     BusState current) {
  if (current == BusState::down) {
    return current;
  }
  if ((can_id & CAN_ERR_BUSOFF) != 0U) {
    return BusState::bus_off;
  }
  if ((can_id & CAN_ERR_RESTARTED) != 0U) {
    return BusState::error_active;
  }
  if ((can_id & CAN_ERR_CRTL) != 0U) {
    const std::uint8_t crtl = data[1];
    if ((crtl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0U) {
      return BusState::error_passive;
    }
    if ((crtl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0U) {
      return BusState::error_warning;
    }
    if ((crtl & CAN_ERR_CRTL_ACTIVE) != 0U) {
      return BusState::error_active;
    }
  }
  if ((can_id & CAN_ERR_CNT) != 0U && current != BusState::bus_off) {
    // ISO 11898-1: error passive from 128, warning (controller convention) from 96.
    const std::uint8_t worst = data[6] > data[7] ? data[6] : data[7];
    if (worst >= 128U) {
      return BusState::error_passive;
    }
    return worst >= 96U ? BusState::error_warning : BusState::error_active;
  }
  return current;
}

TimeNs realtime_to_monotonic_ns(TimeNs rx_realtime_ns, TimeNs realtime_now_ns,
                                TimeNs monotonic_now_ns) {
  constexpr TimeNs kMaxAgeNs = 1'000'000'000;
  TimeNs age_ns = realtime_now_ns - rx_realtime_ns;
  if (age_ns < 0) {
    age_ns = 0;
  } else if (age_ns > kMaxAgeNs) {
    age_ns = kMaxAgeNs;
  }
  return monotonic_now_ns - age_ns;
}

bool LatestWinsSlots::add_id(const CyclicId& cyclic_id) {
  if (count_ >= kMaxCyclicIds) {
    return false;
  }
  ids_[count_] = cyclic_id;
  held_[count_] = false;
  ++count_;
  return true;
}

std::size_t LatestWinsSlots::find(const CanFrame& frame) const {
  for (std::size_t i = 0; i < count_; ++i) {
    if (ids_[i].id == frame.id && ids_[i].extended == frame.extended) {
      return i;
    }
  }
  return count_;
}

void LatestWinsSlots::supersede(const CanFrame& frame) {
  const std::size_t i = find(frame);
  if (i < count_ && held_[i]) {
    held_[i] = false;
    ++superseded_;
  }
}

void LatestWinsSlots::hold(const CanFrame& frame) {
  const std::size_t i = find(frame);
  if (i >= count_) {
    return;
  }
  if (held_[i]) {
    ++superseded_;
  }
  frames_[i] = frame;
  held_[i] = true;
}

void LatestWinsSlots::clear() { held_.fill(false); }

std::size_t LatestWinsSlots::held_count() const {
  std::size_t n = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    n += held_[i] ? 1U : 0U;
  }
  return n;
}

}  // namespace tclf::hal
