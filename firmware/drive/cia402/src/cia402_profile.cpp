#include "tclf/firmware/drive/cia402_profile.hpp"

#include <algorithm>

#include "tclf/firmware/drive/drive_rules.hpp"

namespace tclf::firmware::drive {

namespace {

using Unexpected = std::unexpected<tclf::Error>;

// The PDO COB-IDs inside the PDO range, and a node ID of the firmware's own.
std::expected<void, tclf::Error> check_cob_id_ranges(const DriveConfig& d) {
  if (d.rpdo_cob_id_base + d.left_node_id > 0x57F || d.rpdo_cob_id_base + d.right_node_id > 0x57F ||
      d.tpdo_cob_id_base + d.left_node_id > 0x57F || d.tpdo_cob_id_base + d.right_node_id > 0x57F) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.rpdo_cob_id_base = 0x%X / drive.tpdo_cob_id_base = 0x%X "
                                  "plus the node IDs leave the PDO range 0x181..0x57F",
                                  static_cast<unsigned>(d.rpdo_cob_id_base),
                                  static_cast<unsigned>(d.tpdo_cob_id_base)));
  }
  if (d.master_node_id == d.left_node_id || d.master_node_id == d.right_node_id) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.master_node_id = %d is a drive's node ID: the firmware's "
                                  "heartbeat needs an ID of its own",
                                  d.master_node_id));
  }
  return {};
}

// The drive-side monitoring of the firmware's heartbeat, and the SYNC period of cyclic
// synchronous velocity.
std::expected<void, tclf::Error> check_monitoring(const DriveConfig& d, const LoopConfig& loop) {
  if (d.master_node_id == 0 && d.cia402_monitoring == Cia402Monitoring::required) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.master_node_id = 0 produces no heartbeat, so no drive "
                                  "could stop by itself when the firmware dies: set an unused "
                                  "node ID (127 by default), or drive.cia402_monitoring = "
                                  "\"allow_unmonitored\" to run the drives unmonitored"));
  }
  const std::int32_t sync_ms = d.sync_period_ms == 0 ? loop.period_ms : d.sync_period_ms;
  if (d.cia402_mode == Cia402Mode::cyclic_sync_velocity && sync_ms > 255) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.sync_period_ms = %d ms does not fit 0x60C2:01 "
                                  "interpolation time period (UNSIGNED8 ms) of "
                                  "cyclic_sync_velocity: use at most 255 ms",
                                  sync_ms));
  }
  return {};
}

// A COB-ID has one producer (CiA 301 §7.3.5): no drive's RPDO1 may be another's TPDO1.
std::expected<void, tclf::Error> check_cob_ids_apart(const DriveConfig& d) {
  for (const std::int32_t rx : {d.left_node_id, d.right_node_id}) {
    for (const std::int32_t tx : {d.left_node_id, d.right_node_id}) {
      if (d.rpdo_cob_id_base + rx == d.tpdo_cob_id_base + tx) {
        return Unexpected(Error::make(
            ErrorCode::invalid_argument,
            "drive.rpdo_cob_id_base = 0x%X + node %d and drive.tpdo_cob_id_base = 0x%X + node "
            "%d are the same COB-ID 0x%X: choose bases that keep RPDOs and TPDOs apart",
            static_cast<unsigned>(d.rpdo_cob_id_base), rx,
            static_cast<unsigned>(d.tpdo_cob_id_base), tx,
            static_cast<unsigned>(d.rpdo_cob_id_base + rx)));
      }
    }
  }
  return {};
}

using cia402::ConfigSequencer;
using cia402::FaultCause;
using cia402::FaultRecord;
using cia402::PowerStateMachine;
using Kind = cia402::SequencerFailure::Kind;

FaultRecord record(DriveFault fault, FaultCause cause, std::uint32_t code) {
  FaultRecord r;
  r.fault = fault;
  r.cause = cause;
  r.code = code;
  return r;
}

// The DriveFault and fault code of a failed configuration step.
FaultRecord configuration_fault(const cia402::SequencerFailure& f, const cia402::ConfigRow& row,
                                std::int32_t sdo_timeout_ms) {
  FaultRecord r = record(DriveFault::sdo_abort, FaultCause::configuration, f.abort_code);
  r.row = &row;
  r.failure = f;
  r.sdo_timeout_ms = sdo_timeout_ms;
  switch (f.kind) {
    case Kind::timeout:
      r.fault = DriveFault::sdo_timeout;
      r.code = canopen::kAbortProtocolTimedOut;
      break;
    case Kind::protocol:
      r.code = canopen::kAbortCommandSpecifier;
      break;
    case Kind::mismatch:
      // The drive holds another value than the one the firmware needs: the value it reports.
      r.fault = DriveFault::drive_reported;
      r.code = row.size >= 4 ? f.read : f.read & ((1U << (8 * row.size)) - 1);
      break;
    case Kind::abort:
    case Kind::none:
      break;
  }
  return r;
}

}  // namespace

std::expected<void, tclf::Error> Cia402Profile::validate(const FirmwareConfig& config) {
  const DriveConfig& d = config.drive;
  if (auto signs = check_wheel_signs(d); !signs) return signs;
  // CiA 301 node IDs 1..127 (0 is the NMT broadcast).
  if (auto ids = check_node_ids(d, 1, 127, "cia402"); !ids) return ids;
  if (auto periods = check_drive_periods(d, config.loop); !periods) return periods;
  if (auto ranges = check_cob_id_ranges(d); !ranges) return ranges;
  if (auto monitoring = check_monitoring(d, config.loop); !monitoring) return monitoring;
  return check_cob_ids_apart(d);
}

Cia402Params Cia402Profile::params_from(const FirmwareConfig& config) {
  const DriveConfig& d = config.drive;
  return {.node_ids = {d.left_node_id, d.right_node_id},
          .signs = {d.left_sign, d.right_sign},
          .units = cia402::unit_params(d),
          .boot_timeout_ms = d.boot_timeout_ms,
          .sdo_timeout_ms = d.sdo_timeout_ms,
          .sdo_retries = d.sdo_retries,
          .heartbeat_timeout_ms = d.heartbeat_timeout_ms,
          .shutdown_timeout_ms = d.shutdown_timeout_ms,
          .switch_on_timeout_ms = d.switch_on_timeout_ms,
          .enable_operation_timeout_ms = d.enable_operation_timeout_ms,
          .monitoring = d.cia402_monitoring,
          .values = cia402::config_values(config),
          .odometry_timeout_ms = config.timeouts.odometry_ms,
          .drive_status_timeout_ms = config.timeouts.drive_status_ms};
}

Cia402Profile::Cia402Profile(const Params& params)
    : boot_timeout_ms_(params.boot_timeout_ms),
      sdo_timeout_ms_(params.sdo_timeout_ms),
      heartbeat_timeout_ms_(params.heartbeat_timeout_ms),
      shutdown_timeout_ms_(params.shutdown_timeout_ms),
      units_(params.units),
      values_(params.values) {
  const std::int32_t t_ms = values_.monitoring.loop_period_ms;  // T, [loop] period_ms
  // S, drive.sync_period_ms or T: a SYNC with every write_cycle() when S = T.
  const std::int32_t s_ms = values_.monitoring.sync_period_ms;
  const hal::TimeNs s_ns = hal::ms_to_ns(s_ms);
  sync_period_ns_ = s_ms == t_ms ? 0 : s_ns;
  // A TPDO is expected after every SYNC: stale after the odometry timeout, but never sooner than
  // two SYNC periods.
  streams_.position.timeout_ns = std::max(hal::ms_to_ns(params.odometry_timeout_ms), 2 * s_ns);
  streams_.status.timeout_ns = std::max(hal::ms_to_ns(params.drive_status_timeout_ms), 2 * s_ns);
  // A SYNC goes out with a write_cycle(), on a loop period: an S that is no multiple of T
  // alternates the multiples of T around it, and the shortest is the period the positions are
  // sampled at.
  sync_sample_ns_ = t_ms > 0 && s_ms >= t_ms ? hal::ms_to_ns(s_ms / t_ms * t_ms) : s_ns;
  producer_.setup(values_.master_node_id, hal::ms_to_ns(values_.monitoring.producer_period_ms));

  const PowerStateMachine::Timeouts timeouts{hal::ms_to_ns(params.shutdown_timeout_ms),
                                             hal::ms_to_ns(params.switch_on_timeout_ms),
                                             hal::ms_to_ns(params.enable_operation_timeout_ms)};
  const bool allow_unmonitored = params.monitoring == Cia402Monitoring::allow_unmonitored;
  for (std::size_t w = 0; w < kWheelCount; ++w) {
    Node& node = nodes_[w];
    node.id = static_cast<std::uint8_t>(params.node_ids[w]);
    node.sign = params.signs[w] < 0 ? -1 : 1;
    node.heartbeat.setup(node.id, hal::ms_to_ns(params.heartbeat_timeout_ms));
    node.emcy.setup(node.id);
    node.power.setup(timeouts);
    std::array<cia402::PlannedStep, kMaxConfigSteps> plan{};
    const std::size_t steps = cia402::build_plan(values_, node.id, plan);
    node.config.setup(node.id, std::span(plan.data(), steps), hal::ms_to_ns(sdo_timeout_ms_),
                      params.sdo_retries, allow_unmonitored);
  }
}

const char* Cia402Profile::to_string(NodePhase phase) {
  switch (phase) {
    case NodePhase::reset_due:
      return "reset communication due";
    case NodePhase::wait_boot:
      return "waiting for boot-up";
    case NodePhase::configuring:
      return "configuring by SDO";
    case NodePhase::operational:
      return "operational";
    case NodePhase::lost:
      return "lost (re-initialised after fault reset)";
  }
  return "unknown";
}

std::string_view Cia402Profile::fault_message() const {
  const std::size_t n = cia402::format_fault(fault_, fault_text_);
  return {fault_text_.data(), n};
}

Cia402Profile::Monitoring Cia402Profile::monitoring(std::size_t wheel) const {
  const ConfigSequencer& config = nodes_[wheel].config;
  return {config.outcome_of(0x1016, 0x01), config.outcome_of(0x6007, 0x00),
          config.outcome_of(0x1400, 0x05)};
}

// ---- life cycle -------------------------------------------------------------------------------

LifecycleState Cia402Profile::state() const {
  using S = LifecycleState;
  if (requested_ == S::unconfigured) return S::unconfigured;
  if (fault_.fault != DriveFault::none || requested_ == S::error) return S::error;
  const bool started = std::all_of(nodes_.begin(), nodes_.end(), [](const Node& n) {
    return n.phase == NodePhase::operational && !n.nmt_start_due;
  });
  if (!started) return S::configuring;
  if (requested_ == S::active) return all_operation_enabled() ? S::active : S::activating;
  const bool any_enabled = std::any_of(nodes_.begin(), nodes_.end(),
                                       [](const Node& n) { return n.power.operation_enabled(); });
  return any_enabled ? S::deactivating : S::inactive;
}

void Cia402Profile::on_configure(hal::TimeNs now_ns) {
  if (requested_ != LifecycleState::unconfigured) return;
  requested_ = LifecycleState::inactive;
  start_ns_ = now_ns;
  producer_.restart();
  for (std::size_t w = 0; w < kWheelCount; ++w) set_phase(w, NodePhase::reset_due, now_ns);
}

void Cia402Profile::on_activate(hal::TimeNs /*now_ns*/) {
  if (requested_ == LifecycleState::unconfigured) return;
  requested_ = LifecycleState::active;
  walk_start_due_ = true;
}

void Cia402Profile::on_deactivate(hal::TimeNs /*now_ns*/) {
  if (requested_ == LifecycleState::unconfigured) return;
  requested_ = LifecycleState::inactive;
}

void Cia402Profile::on_error(hal::TimeNs /*now_ns*/, bool /*estop*/) {
  // CiA 402 has one stop of its own, quick stop (0x605A): an e-stop uses it too (the drives'
  // safe torque off is wired outside the bus).
  if (requested_ == LifecycleState::unconfigured) return;
  requested_ = LifecycleState::error;
}

void Cia402Profile::on_fault_reset(hal::TimeNs now_ns) {
  if (requested_ == LifecycleState::unconfigured) return;
  fault_ = {};
  for (std::size_t w = 0; w < kWheelCount; ++w) {
    Node& node = nodes_[w];
    if (node.phase == NodePhase::lost) {
      // Full re-initialisation: reset communication, boot-up, configuration, start.
      ++stats_.reinitialisations;
      node.position.rebase();
      set_phase(w, NodePhase::reset_due, now_ns);
    } else if (node.phase == NodePhase::operational) {
      node.power.fault_reset(now_ns);
    }
  }
}

void Cia402Profile::raise(const FaultRecord& r, std::size_t wheel) {
  if (fault_.fault != DriveFault::none) return;  // the first cause wins
  fault_ = r;
  fault_.node = nodes_[wheel].id;
}

void Cia402Profile::raise(DriveFault fault, FaultCause cause, std::size_t wheel,
                          std::uint32_t code) {
  FaultRecord r = record(fault, cause, code);
  r.statusword = nodes_[wheel].power.statusword();
  r.power = nodes_[wheel].power.state();
  raise(r, wheel);
}

void Cia402Profile::set_phase(std::size_t wheel, NodePhase phase, hal::TimeNs now_ns) {
  Node& node = nodes_[wheel];
  node.phase = phase;
  node.phase_since_ns = now_ns;
  switch (phase) {
    case NodePhase::reset_due:
      node.heartbeat.disarm();
      node.config.cancel();
      return;
    case NodePhase::configuring:
      node.nmt_start_due = false;
      node.heartbeat.disarm();  // armed again once 0x1017 is written (reset communication)
      node.config.start();
      return;
    case NodePhase::operational:
      node.nmt_start_due = true;
      node.heartbeat.forget_operational();
      node.tpdo_seen = false;
      pairing_.forget(wheel);
      node.power.restart(now_ns);
      return;
    case NodePhase::lost:
      if (node.config.state() == ConfigSequencer::State::running) node.config.cancel();
      return;
    case NodePhase::wait_boot:
      return;
  }
}

// ---- read stage -------------------------------------------------------------------------------

bool Cia402Profile::on_frame(const hal::CanFrame& frame, hal::TimeNs now_ns) {
  if (frame.extended || frame.rtr) return false;
  for (std::size_t w = 0; w < kWheelCount; ++w) {
    const Node& node = nodes_[w];
    if (frame.id == canopen::kSdoResponseBase + node.id) {
      on_sdo_response(w, frame, now_ns);
    } else if (frame.id == node.heartbeat.cob_id()) {
      on_heartbeat(w, frame, now_ns);
    } else if (frame.id == node.emcy.cob_id()) {
      on_emergency(w, frame, now_ns);
    } else if (frame.id == values_.tpdo_cob_id_base + node.id) {
      on_tpdo(w, frame, now_ns);
    } else {
      continue;
    }
    return true;
  }
  return false;
}

void Cia402Profile::on_sdo_response(std::size_t wheel, const hal::CanFrame& frame,
                                    hal::TimeNs now_ns) {
  Node& node = nodes_[wheel];
  if (node.phase != NodePhase::configuring) {
    ++sdo_outside_configuration_;
    return;
  }
  on_config_event(wheel, node.config.on_response(frame, now_ns), now_ns);
}

void Cia402Profile::on_config_event(std::size_t wheel, ConfigSequencer::Event event,
                                    hal::TimeNs now_ns) {
  Node& node = nodes_[wheel];
  switch (event) {
    case ConfigSequencer::Event::none:
      return;
    case ConfigSequencer::Event::step_done:
    case ConfigSequencer::Event::finished:
      // 0x1017 written: the node produces heartbeats from now on, the consumer runs.
      if (node.config.planned(node.config.completed_step()).row->index == 0x1017) {
        node.heartbeat.arm(now_ns);
      }
      if (event == ConfigSequencer::Event::finished) {
        set_phase(wheel, NodePhase::operational, now_ns);
      }
      return;
    case ConfigSequencer::Event::failed: {
      const cia402::SequencerFailure& f = node.config.failure();
      raise(configuration_fault(f, *node.config.planned(f.step).row, sdo_timeout_ms_), wheel);
      set_phase(wheel, NodePhase::lost, now_ns);
      return;
    }
  }
}

void Cia402Profile::on_heartbeat(std::size_t wheel, const hal::CanFrame& frame,
                                 hal::TimeNs now_ns) {
  Node& node = nodes_[wheel];
  const auto event = node.heartbeat.on_frame(frame, now_ns);
  if (event == canopen::HeartbeatConsumer::Event::bad_frame) {
    ++bad_frames_;
    return;
  }
  const bool boot_up = event == canopen::HeartbeatConsumer::Event::boot_up;
  switch (node.phase) {
    case NodePhase::reset_due:
    case NodePhase::lost:
      return;
    case NodePhase::wait_boot:
      set_phase(wheel, NodePhase::configuring, now_ns);  // boot-up or any heartbeat
      return;
    case NodePhase::configuring:
      // A boot-up now: the node reset (e.g. our reset communication after an old heartbeat):
      // its configuration is gone, start over.
      if (boot_up) set_phase(wheel, NodePhase::configuring, now_ns);
      return;
    case NodePhase::operational:
      if (boot_up) {
        raise(DriveFault::rebooted, FaultCause::rebooted, wheel, 0);
        set_phase(wheel, NodePhase::lost, now_ns);
      } else if (node.heartbeat.nmt_state() != canopen::kNmtOperational &&
                 node.heartbeat.operational_seen()) {
        raise(DriveFault::left_operation, FaultCause::nmt_state, wheel, node.heartbeat.nmt_state());
      }
      return;
  }
}

void Cia402Profile::on_emergency(std::size_t wheel, const hal::CanFrame& frame,
                                 hal::TimeNs now_ns) {
  Node& node = nodes_[wheel];
  const auto event = node.emcy.on_frame(frame, now_ns);
  if (event == canopen::EmcyConsumer::Event::bad_frame) {
    ++bad_frames_;
    return;
  }
  if (event != canopen::EmcyConsumer::Event::error) return;  // 0x0000: error reset
  FaultRecord r = record(DriveFault::emergency, FaultCause::emergency, node.emcy.last().error_code);
  r.error_register = node.emcy.last().error_register;
  raise(r, wheel);
}

void Cia402Profile::on_tpdo(std::size_t wheel, const hal::CanFrame& frame, hal::TimeNs now_ns) {
  Node& node = nodes_[wheel];
  if (node.phase != NodePhase::operational) return;
  const std::optional<cia402::Tpdo1> tpdo = cia402::decode_tpdo1(frame);
  if (!tpdo) {
    ++bad_frames_;
    return;
  }
  node.tpdo_ns = now_ns;
  node.tpdo_seen = true;
  node.position.update(tpdo->position_actual);
  pairing_.on_tpdo(wheel, units_.position_to_wheel(node.position.count(), node.sign),
                   frame.rx_time_ns);
  switch (node.power.on_statusword(tpdo->statusword, now_ns, walking())) {
    case PowerStateMachine::Event::fault:
      raise(DriveFault::drive_reported, FaultCause::statusword_fault, wheel, tpdo->statusword);
      return;
    case PowerStateMachine::Event::left_operation:
      raise(DriveFault::left_operation, FaultCause::left_operation, wheel, tpdo->statusword);
      return;
    default:
      return;
  }
}

// ---- supervision ------------------------------------------------------------------------------

bool Cia402Profile::walking() const { return walk_commanded_ && fault_.fault == DriveFault::none; }

void Cia402Profile::supervise(hal::TimeNs now_ns) {
  for (std::size_t w = 0; w < kWheelCount; ++w) {
    Node& node = nodes_[w];
    if (node.phase == NodePhase::wait_boot &&
        now_ns - node.phase_since_ns > hal::ms_to_ns(boot_timeout_ms_)) {
      FaultRecord r = record(DriveFault::boot_timeout, FaultCause::boot_timeout, 0);
      r.number = boot_timeout_ms_;
      raise(r, w);
      set_phase(w, NodePhase::lost, now_ns);
      continue;
    }
    const bool monitored =
        node.phase == NodePhase::configuring || node.phase == NodePhase::operational;
    if (monitored &&
        node.heartbeat.process(now_ns) == canopen::HeartbeatConsumer::Event::timed_out) {
      FaultRecord r = record(DriveFault::heartbeat_timeout, FaultCause::heartbeat_timeout, 0);
      r.number = heartbeat_timeout_ms_;
      raise(r, w);
      set_phase(w, NodePhase::lost, now_ns);
      continue;
    }
    if (node.phase == NodePhase::operational) supervise_power(w, now_ns);
  }
}

void Cia402Profile::supervise_power(std::size_t wheel, hal::TimeNs now_ns) {
  Node& node = nodes_[wheel];
  const cia402::TransitionTimeout pending = node.power.pending_timeout();
  switch (node.power.process(now_ns, walking())) {
    case PowerStateMachine::Event::reset_failed: {
      FaultRecord r =
          record(DriveFault::drive_reported, FaultCause::reset_failed, node.power.statusword());
      r.statusword = node.power.statusword();
      r.number = shutdown_timeout_ms_;
      raise(r, wheel);
      return;
    }
    case PowerStateMachine::Event::transition_timeout: {
      FaultRecord r = record(DriveFault::state_timeout, FaultCause::transition_timeout,
                             node.power.statusword());
      r.statusword = node.power.statusword();
      r.power = node.power.state();
      r.timeout = pending;
      r.number = static_cast<std::int32_t>(node.power.timeout_ns(pending) / hal::kNsPerMs);
      raise(r, wheel);
      return;
    }
    default:
      return;
  }
}

bool Cia402Profile::all_operation_enabled() const {
  return std::all_of(nodes_.begin(), nodes_.end(), [](const Node& n) {
    return n.phase == NodePhase::operational && n.power.operation_enabled();
  });
}

// ---- write stage ------------------------------------------------------------------------------

void Cia402Profile::service_node(std::size_t wheel, hal::TimeNs now_ns, FrameSink& out) {
  Node& node = nodes_[wheel];
  switch (node.phase) {
    case NodePhase::reset_due:
      // Reset communication: the node sends its boot-up and comes back with its communication
      // defaults, pre-operational, whatever state a previous run left it in.
      out.send(canopen::nmt_frame(canopen::NmtCommand::reset_communication, node.id));
      set_phase(wheel, NodePhase::wait_boot, now_ns);
      return;
    case NodePhase::configuring:
      on_config_event(wheel, node.config.process(now_ns, out), now_ns);
      return;
    case NodePhase::operational:
      if (node.nmt_start_due) {
        out.send(canopen::nmt_frame(canopen::NmtCommand::start, node.id));
        node.nmt_start_due = false;
      }
      return;
    case NodePhase::wait_boot:
    case NodePhase::lost:
      node.config.process(now_ns, out);  // flushes a pending client abort
      return;
  }
}

bool Cia402Profile::send_rpdos(const std::array<double, kWheelCount>& radps, hal::TimeNs now_ns,
                               FrameSink& out) {
  const LifecycleState state = this->state();
  const bool active = state == LifecycleState::active;
  const PowerStateMachine::Request request =
      state == LifecycleState::error         ? PowerStateMachine::Request::quick_stop
      : requested_ == LifecycleState::active ? PowerStateMachine::Request::enable
                                             : PowerStateMachine::Request::disable;
  const bool walk_starts = walk_start_due_;
  walk_start_due_ = false;
  bool any = false;
  for (std::size_t w = 0; w < kWheelCount; ++w) {
    Node& node = nodes_[w];
    // A node lost while running (heartbeat timeout) may still be powered and turning: it keeps
    // getting quick stop and target velocity 0 (and the SYNC that applies them) until reset.
    const bool lost_running = node.phase == NodePhase::lost && node.tpdo_seen;
    if (node.phase != NodePhase::operational && !lost_running) continue;
    any = true;
    cia402::Rpdo1 rpdo;
    rpdo.controlword = node.power.controlword(request, walk_starts, now_ns);
    rpdo.target_velocity = active ? units_.velocity_to_drive(radps[w], node.sign) : 0;
    out.send(cia402::encode_rpdo1(values_.rpdo_cob_id_base + node.id, rpdo));
  }
  return any;
}

void Cia402Profile::send_sync(hal::TimeNs now_ns, FrameSink& out) {
  if (sync_period_ns_ != 0 && now_ns < next_sync_ns_) return;
  const hal::TimeNs sent_ns = out.send_time_ns(now_ns);
  out.send(canopen::sync_frame());
  pairing_.on_sync(sent_ns);
  next_sync_ns_ = sync_period_ns_ == 0 || now_ns - next_sync_ns_ >= sync_period_ns_
                      ? now_ns + sync_period_ns_
                      : next_sync_ns_ + sync_period_ns_;
}

void Cia402Profile::write_cycle(const std::array<double, kWheelCount>& radps, hal::TimeNs now_ns,
                                FrameSink& out) {
  if (requested_ == LifecycleState::unconfigured) return;
  supervise(now_ns);
  // The firmware's heartbeat first: the boot-up before it commands anything, then 05.
  producer_.process(now_ns, out);
  for (std::size_t w = 0; w < kWheelCount; ++w) service_node(w, now_ns, out);
  // SYNC after the RPDOs: the drives apply them and sample their TPDOs at this SYNC.
  if (send_rpdos(radps, now_ns, out)) send_sync(now_ns, out);
  walk_commanded_ = requested_ == LifecycleState::active;
}

// ---- poll -------------------------------------------------------------------------------------

void Cia402Profile::fill_streams(DriveInputs& in, hal::TimeNs now_ns) {
  bool position_fresh = true;
  bool status_fresh = true;
  hal::TimeNs position_age = 0;
  hal::TimeNs status_age = 0;
  bool moving = false;
  for (const Node& node : nodes_) {
    const bool running = node.phase == NodePhase::operational && node.tpdo_seen;
    const hal::TimeNs tpdo_age = running ? now_ns - node.tpdo_ns : now_ns - start_ns_;
    const bool armed = node.heartbeat.armed();
    const hal::TimeNs hb_age = armed ? now_ns - node.heartbeat.last_ns() : now_ns - start_ns_;
    position_fresh = position_fresh && running && tpdo_age <= streams_.position.timeout_ns;
    status_fresh = status_fresh && running && armed && hb_age <= node.heartbeat.timeout_ns() &&
                   tpdo_age <= streams_.status.timeout_ns;
    position_age = std::max(position_age, tpdo_age);
    status_age = std::max({status_age, tpdo_age, hb_age});
    // More than one increment per SYNC (one is encoder dither).
    const std::int64_t step = node.position.last_step();
    moving =
        moving || (running && tpdo_age <= streams_.position.timeout_ns && (step > 1 || step < -1));
  }
  in.position = {
      .fresh = position_fresh, .healthy = true, .tripped = false, .age_ns = position_age};
  // A heartbeat timeout is a drive fault (fault_) and a stale status (fresh); as `tripped` it
  // would hold the reset that clears it (fault_reset_when_gone) and FAULT could never be left.
  in.status = {.fresh = status_fresh, .healthy = true, .tripped = false, .age_ns = status_age};
  in.moving = moving;
}

DriveInputs Cia402Profile::poll(hal::TimeNs now_ns) {
  if (requested_ != LifecycleState::unconfigured) supervise(now_ns);
  DriveInputs in;
  in.sample_count = pairing_.take(in.samples);
  fill_streams(in, now_ns);
  in.ready = state() == LifecycleState::active;
  in.fault = fault_.fault;
  in.fault_code = fault_.code;
  in.fault_node = fault_.node;

  std::uint32_t stale_sdo = 0;
  std::uint32_t retries = 0;
  std::uint32_t emcy = 0;
  for (const Node& node : nodes_) {
    stale_sdo += node.config.sdo().stale_responses();
    retries += node.config.sdo().retries_used();
    emcy += node.emcy.received();
  }
  stats_.sdo_retries = retries;
  stats_.stale_sdo_responses = sdo_outside_configuration_ + stale_sdo;
  stats_.emcy_received = emcy;
  stats_.bad_frames = bad_frames_;
  stats_.syncs_sent = pairing_.syncs_sent();
  return in;
}

std::array<double, kWheelCount> Cia402Profile::as_applied(
    const std::array<double, kWheelCount>& radps) const {
  std::array<double, kWheelCount> applied{};
  for (std::size_t w = 0; w < kWheelCount; ++w) {
    const std::int32_t sign = nodes_[w].sign;
    applied[w] = units_.velocity_to_wheel(units_.velocity_to_drive(radps[w], sign), sign);
  }
  return applied;
}

std::size_t Cia402Profile::receive_ids(std::span<std::uint32_t> out) const {
  std::size_t n = 0;
  for (const Node& node : nodes_) {
    const std::array<std::uint32_t, 4> ids{node.emcy.cob_id(), values_.tpdo_cob_id_base + node.id,
                                           canopen::kSdoResponseBase + node.id,
                                           node.heartbeat.cob_id()};
    for (const std::uint32_t id : ids) {
      if (n < out.size()) out[n++] = id;
    }
  }
  return n;
}

}  // namespace tclf::firmware::drive
