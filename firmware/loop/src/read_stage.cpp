// read: the bus → LoopInputs. Drive frames belong to the drive profile; SupervisorCommand is the
// loop's own (E2E checked here, one StreamHealth); anything else is counted and ignored.
#include <limits>

#include "tclf/firmware/loop_stages.hpp"

namespace tclf::firmware {

hal::IoStatus BusWriter::try_send(const hal::CanFrame& frame) {
  const hal::IoResult result = bus_->send(frame);
  if (result.ok()) {
    ++stats_->frames_sent;
  } else {
    ++stats_->send_failures;
    if (result.status == hal::IoStatus::error) error_ = true;
  }
  return result.status;
}

protocol::StreamHealthConfig ReadStage::supervisor_stream_config(const FirmwareConfig& config) {
  // SupervisorCommand is sent on events: silence is normal, so there is no reception timeout,
  // and no gap between two frames resynchronises the alive counter (the sender keeps it).
  const protocol::E2EConfig event = protocol::e2e_config_for_period(
      protocol::message_info(protocol::MessageKind::supervisor_command).period_ms);
  return drive::stream_health_config(drive::e2e_stream_rules(config.safety, event.timeout_ns));
}

ReadStage::ReadStage(const FirmwareConfig& config, hal::CanBus& bus, LoopStats& stats)
    : bus_(&bus), stats_(&stats), supervisor_health_(supervisor_stream_config(config)) {}

void ReadStage::on_supervisor(const protocol::SupervisorCommand& msg, std::uint8_t counter,
                              hal::TimeNs now_ns, std::uint16_t challenge,
                              SupervisorRequests& out) {
  const protocol::E2EStatus e2e = supervisor_health_.on_frame(counter, now_ns);
  // An e-stop that passed the CRC is obeyed whatever its counter says: stopping is always safe.
  if (msg.action == protocol::SupervisorAction::estop) {
    out.estop = true;
    return;
  }
  // Any enable / fault_reset that passed the CRC uses up the challenge, even if dropped below.
  const bool current = msg.challenge == challenge;
  if (msg.action == protocol::SupervisorAction::enable) {
    if (!out.enable || current) out.enable_challenge = msg.challenge;
    out.challenge_used = true;
  } else if (msg.action == protocol::SupervisorAction::fault_reset) {
    if (!out.fault_reset || current) out.fault_reset_challenge = msg.challenge;
    out.challenge_used = true;
  }
  if (!protocol::is_usable(e2e) && e2e != protocol::E2EStatus::timeout) {
    if (e2e == protocol::E2EStatus::repeated) ++own_.repeated;
    if (e2e == protocol::E2EStatus::wrong_sequence) ++own_.wrong_sequence;
    return;
  }
  switch (msg.action) {
    case protocol::SupervisorAction::enable:
      out.enable = true;
      break;
    case protocol::SupervisorAction::disable:
      out.disable = true;
      break;
    case protocol::SupervisorAction::fault_reset:
      out.fault_reset = true;
      break;
    case protocol::SupervisorAction::select_trajectory:
      // One trajectory is configured: index 0. Any other is a latched `trajectory` fault; the
      // valid selection stays.
      if (msg.trajectory_index != 0) out.trajectory_invalid = true;
      break;
    case protocol::SupervisorAction::estop:
      break;
  }
}

LoopInputs ReadStage::read(hal::TimeNs now_ns, std::uint16_t challenge,
                           drive::DriveProfileVariant& drive) {
  LoopInputs in;
  in.now_ns = now_ns;
  // The first cycle starts the profile's configuration (its boot timeouts run from here); the
  // write stage drives the rest of its lifecycle.
  std::visit([now_ns](drive::DriveProfile auto& p) { drive::configure_if_unconfigured(p, now_ns); },
             drive);
  bus_->service(now_ns);
  bool receive_error = false;
  const auto supervisor_id =
      protocol::message_info(protocol::MessageKind::supervisor_command).can_id;
  for (int i = 0; i < kMaxFramesPerCycle; ++i) {
    hal::CanFrame frame;
    const hal::IoResult result = bus_->receive(frame, 0);
    if (result.status == hal::IoStatus::would_block) break;
    if (result.status == hal::IoStatus::error) {
      receive_error = true;
      break;
    }
    ++stats_->frames_received;
    if (std::visit([&](auto& profile) { return profile.on_frame(frame, now_ns); }, drive)) {
      continue;
    }
    if (frame.id != supervisor_id) {
      ++stats_->frames_ignored;  // our own kinds echoed back, ground truth, foreign ids
      continue;
    }
    const auto decoded = protocol::decode_supervisor_command(frame);
    if (!decoded) {
      ++own_.decode_errors;
      if (decoded.error() == protocol::DecodeError::wrong_crc) ++own_.wrong_crc;
      (void)supervisor_health_.on_bad_frame(now_ns);  // counted against the sender's E2E state
      continue;
    }
    on_supervisor(decoded->msg, decoded->alive_counter, now_ns, challenge, in.supervisor);
  }
  // Every frame was judged as it arrived; this reads the result once for the cycle.
  in.drive = std::visit([&](auto& profile) { return profile.poll(now_ns); }, drive);
  in.supervisor_stream = supervisor_health_.poll(now_ns);
  const hal::BusState bus_state = bus_->stats().bus_state;
  in.bus_ok =
      !receive_error && bus_state != hal::BusState::bus_off && bus_state != hal::BusState::down;

  // The loop's counters: its own frames plus the profile's.
  const drive::RxCounters& profile = std::visit(
      [](const drive::DriveProfile auto& p) -> const drive::RxCounters& { return p.rx_counters(); },
      drive);
  stats_->decode_errors = own_.decode_errors + profile.decode_errors;
  stats_->e2e_wrong_crc = own_.wrong_crc + profile.wrong_crc;
  stats_->e2e_repeated = own_.repeated + profile.repeated;
  stats_->e2e_wrong_sequence = own_.wrong_sequence + profile.wrong_sequence;
  stats_->e2e_lost = own_.lost + profile.lost;
  return in;
}

}  // namespace tclf::firmware
