#include "tclf/firmware/drive/tclf_profile.hpp"

#include <numbers>

#include "tclf/firmware/drive/drive_rules.hpp"

namespace tclf::firmware::drive {

protocol::StreamHealthConfig stream_health_config(const StreamHealthRules& rules) {
  protocol::StreamHealthConfig stream;
  stream.e2e.timeout_ns = rules.timeout_ns;
  stream.e2e.bad_to_fault = rules.bad_in_row;
  stream.window_frames = rules.window_frames;
  stream.window_bad_to_fault = rules.window_bad;
  return stream;
}

std::expected<void, tclf::Error> TclfProfile::validate(const FirmwareConfig& config) {
  return check_wheel_signs(config.drive);
}

TclfProfileParams TclfProfile::params_from(const FirmwareConfig& config) {
  return {.encoder_ticks_per_rev = config.chair.encoder_ticks_per_rev,
          .streams = {.position = e2e_stream_rules(config.safety,
                                                   hal::ms_to_ns(config.timeouts.odometry_ms)),
                      .status = e2e_stream_rules(config.safety,
                                                 hal::ms_to_ns(config.timeouts.drive_status_ms))}};
}

TclfProfile::TclfProfile(const Params& params)
    : rad_per_tick_(2.0 * std::numbers::pi / static_cast<double>(params.encoder_ticks_per_rev)),
      streams_{params.streams},
      odometry_health_(stream_health_config(streams_.position)),
      status_health_(stream_health_config(streams_.status)) {}

hal::TimeNs TclfProfile::position_sample_period_ns() const {
  return hal::ms_to_ns(protocol::message_info(protocol::MessageKind::wheel_odometry).period_ms);
}

void TclfProfile::count(protocol::E2EStatus status) {
  if (status == protocol::E2EStatus::repeated) ++counters_.repeated;
  if (status == protocol::E2EStatus::wrong_sequence) ++counters_.wrong_sequence;
  if (status == protocol::E2EStatus::ok_some_lost) ++counters_.lost;
}

bool TclfProfile::on_frame(const hal::CanFrame& frame, hal::TimeNs now_ns) {
  using protocol::MessageKind;
  const bool odometry = frame.id == protocol::message_info(MessageKind::wheel_odometry).can_id;
  const bool status = frame.id == protocol::message_info(MessageKind::drive_status).can_id;
  if (!odometry && !status) return false;
  ++counters_.frames;
  protocol::StreamHealth& health = odometry ? odometry_health_ : status_health_;
  const hal::TimeNs rx_ns = frame.rx_time_ns != 0 ? frame.rx_time_ns : now_ns;
  if (odometry) {
    const auto decoded = protocol::decode_wheel_odometry(frame);
    if (!decoded) {
      ++counters_.decode_errors;
      if (decoded.error() == protocol::DecodeError::wrong_crc) ++counters_.wrong_crc;
      (void)health.on_bad_frame(now_ns);  // counted against the sender's E2E state
      return true;
    }
    on_odometry(decoded->msg, decoded->alive_counter, rx_ns, now_ns);
    return true;
  }
  const auto decoded = protocol::decode_drive_status(frame);
  if (!decoded) {
    ++counters_.decode_errors;
    if (decoded.error() == protocol::DecodeError::wrong_crc) ++counters_.wrong_crc;
    (void)health.on_bad_frame(now_ns);
    return true;
  }
  const protocol::E2EStatus e2e = health.on_frame(decoded->alive_counter, now_ns);
  count(e2e);
  if (protocol::is_usable(e2e)) status_ = decoded->msg;
  return true;
}

void TclfProfile::on_odometry(const protocol::WheelOdometry& msg, std::uint8_t counter,
                              hal::TimeNs rx_ns, hal::TimeNs now_ns) {
  const protocol::E2EStatus e2e = odometry_health_.on_frame(counter, now_ns);
  count(e2e);
  if (!protocol::is_usable(e2e)) return;
  const std::array<std::uint32_t, kWheelCount> ticks{msg.left_ticks, msg.right_ticks};
  for (std::size_t i = 0; i < kWheelCount; ++i) {
    if (have_ticks_) {
      // The counters are absolute: lost frames only lengthen the interval, they lose no motion.
      angle_rad_[i] += static_cast<double>(protocol::wrapped_tick_delta(ticks[i], last_ticks_[i])) *
                       rad_per_tick_;
    }
    last_ticks_[i] = ticks[i];
  }
  have_ticks_ = true;
  // A cycle that sees more samples than fit keeps the newest in the last slot: the angles are
  // absolute, so only the interval between samples grows.
  const std::size_t slot = pending_.sample_count < DriveInputs::kMaxSamples
                               ? pending_.sample_count++
                               : DriveInputs::kMaxSamples - 1;
  pending_.samples[slot] = {angle_rad_, rx_ns};
}

DriveInputs TclfProfile::poll(hal::TimeNs now_ns) {
  DriveInputs in = pending_;
  pending_.sample_count = 0;
  const auto to_state = [](const protocol::StreamHealthSnapshot& s) {
    return StreamState{s.fresh, s.healthy, s.tripped, s.age_ns};
  };
  in.position = to_state(odometry_health_.poll(now_ns));
  in.status = to_state(status_health_.poll(now_ns));
  // The native drive follows a DriveCommand with enable set at once: ready once configured
  // and not stopped (the state machine checks the status stream's freshness and the drive's
  // faults itself).
  in.ready = state_ == LifecycleState::active || state_ == LifecycleState::inactive;
  in.moving = status_.moving;
  const bool fault = status_.state == protocol::DriveState::fault || status_.fault_bits != 0;
  in.fault = fault ? DriveFault::drive_reported : DriveFault::none;
  in.fault_code = status_.fault_bits;
  return in;
}

std::array<double, kWheelCount> TclfProfile::as_applied(
    const std::array<double, kWheelCount>& wheel_radps) const {
  return {protocol::quantized_wheel_speed_radps(wheel_radps[kLeft]),
          protocol::quantized_wheel_speed_radps(wheel_radps[kRight])};
}

void TclfProfile::write_cycle(const std::array<double, kWheelCount>& wheel_radps,
                              hal::TimeNs /*now_ns*/, FrameSink& out) {
  if (state_ == LifecycleState::unconfigured) return;
  // The native drive has no quick stop of its own: STOPPING ramps by the setpoints, and without
  // enable it brings both wheels to rest (DriveCommand.enable = false is neutral).
  const bool enable = state_ == LifecycleState::active;
  const protocol::DriveCommand command{enable ? wheel_radps[kLeft] : 0.0,
                                       enable ? wheel_radps[kRight] : 0.0, enable};
  (void)send_with_alive_counter(out, command_counter_, [&command](std::uint8_t counter) {
    return protocol::encode(command, counter);
  });
}

std::size_t TclfProfile::receive_ids(std::span<std::uint32_t> out) const {
  const std::array<std::uint32_t, 2> ids{
      protocol::message_info(protocol::MessageKind::wheel_odometry).can_id,
      protocol::message_info(protocol::MessageKind::drive_status).can_id};
  std::size_t n = 0;
  for (; n < ids.size() && n < out.size(); ++n) out[n] = ids[n];
  return n;
}

}  // namespace tclf::firmware::drive
