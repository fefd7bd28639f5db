#include "tclf/firmware/drive/odrive_profile.hpp"

#include <algorithm>
#include <bit>
#include <cinttypes>
#include <cmath>
#include <limits>
#include <numbers>

#include "tclf/firmware/drive/drive_rules.hpp"

namespace tclf::firmware::drive {

namespace {

using Unexpected = std::unexpected<tclf::Error>;

// The endpoint IDs read back name four different endpoints, and the versions they belong to are
// "a.b.c" (what Get_Version is compared with).
std::expected<void, tclf::Error> check_endpoints(const DriveConfig& d) {
  const std::array<std::int32_t, 4> ids{
      d.odrive_endpoint_enable_watchdog, d.odrive_endpoint_watchdog_timeout,
      d.odrive_endpoint_enable_vel_limit, d.odrive_endpoint_vel_limit};
  for (std::size_t i = 0; i < ids.size(); ++i) {
    for (std::size_t j = i + 1; j < ids.size(); ++j) {
      if (ids[i] == ids[j]) {
        return Unexpected(Error::make(ErrorCode::invalid_argument,
                                      "drive.odrive_endpoint_* name endpoint %d twice: take the "
                                      "four IDs from the firmware's flat_endpoints.json",
                                      ids[i]));
      }
    }
  }
  for (const auto* version : {&d.odrive_endpoints_fw_version, &d.odrive_endpoints_hw_version}) {
    if (!parse_dotted_version(version->data())) {
      return Unexpected(Error::make(ErrorCode::invalid_argument,
                                    "drive.odrive_endpoints_%s_version = \"%s\" is not a.b.c (the "
                                    "%s_version of flat_endpoints.json)",
                                    version == &d.odrive_endpoints_fw_version ? "fw" : "hw",
                                    version->data(),
                                    version == &d.odrive_endpoints_fw_version ? "fw" : "hw"));
    }
  }
  return {};
}

constexpr double kTwoPi = 2.0 * std::numbers::pi;
// |wheel speed| above which an axis's velocity estimate counts as moving (estimate noise of a
// standing ODrive axis is well below this).
constexpr double kMovingWheelRadps = 0.1;
// Unanswered RxSdo reads and Get_Version requests are sent again this often (a frame the axis
// dropped); the enable timeout bounds the whole check.
constexpr hal::TimeNs kReadRetryNs = 100'000'000;

constexpr const char* kStartupWatchdogReason =
    "WATCHDOG_TIMER_EXPIRED in IDLE before the first enable (the axis was powered before the "
    "controller, or the controller restarted): cleared with Clear_Errors";
constexpr const char* kVersionMismatch =
    "Get_Version reports another firmware or hardware than [drive] odrive_endpoints_fw_version / "
    "odrive_endpoints_hw_version: take the odrive_endpoint_* IDs from that firmware's "
    "flat_endpoints.json and set both versions";
constexpr const char* kNoReadReply =
    "no TxSdo reply to the RxSdo read of this endpoint: is it firmware 0.6 and the endpoint ID "
    "the one in flat_endpoints.json?";
constexpr const char* kNoVersionReply =
    "no Get_Version reply: is it firmware 0.6 (for 0.5 set [drive] odrive_firmware = \"0.5\")?";

bool node_id_valid(std::int32_t id) { return id >= 0 && id <= odrive::kMaxNodeId; }

std::array<std::uint8_t, 3> dotted(const std::array<char, 16>& text) {
  return parse_dotted_version(text.data()).value_or(std::array<std::uint8_t, 3>{});
}

std::uint16_t endpoint_id(std::int32_t id) {
  return static_cast<std::uint16_t>(std::clamp<std::int32_t>(id, 0, 0xFFFF));
}

DriveStreamHealth stream_rules(const FirmwareConfig& config) {
  const auto bad_in_row = static_cast<std::uint8_t>(
      std::clamp<std::int32_t>(config.safety.e2e_max_bad_in_row, 1, UINT8_MAX));
  return {.position = {.timeout_ns = hal::ms_to_ns(config.timeouts.odometry_ms),
                       .bad_in_row = bad_in_row},
          .status = {.timeout_ns = hal::ms_to_ns(config.drive.heartbeat_timeout_ms),
                     .bad_in_row = bad_in_row}};
}

}  // namespace

std::expected<void, tclf::Error> OdriveProfile::validate(const FirmwareConfig& config) {
  const DriveConfig& d = config.drive;
  if (auto signs = check_wheel_signs(d); !signs) return signs;
  if (auto ids = check_node_ids(d, 0, odrive::kMaxNodeId, "odrive"); !ids) return ids;
  if (auto periods = check_drive_periods(d, config.loop); !periods) return periods;
  return check_endpoints(d);
}

OdriveParams OdriveProfile::params_from(const FirmwareConfig& config) {
  const DriveConfig& d = config.drive;
  return {.firmware = d.odrive_firmware,
          .input_mode = d.odrive_input_mode,
          .node_ids = {d.left_node_id, d.right_node_id},
          .signs = {d.left_sign, d.right_sign},
          .gear_ratio = d.gear_ratio,
          .endpoint_ids = {d.odrive_endpoint_enable_watchdog, d.odrive_endpoint_watchdog_timeout,
                           d.odrive_endpoint_enable_vel_limit, d.odrive_endpoint_vel_limit},
          .endpoints_fw = dotted(d.odrive_endpoints_fw_version),
          .endpoints_hw = dotted(d.odrive_endpoints_hw_version),
          .heartbeat_timeout_ms = d.heartbeat_timeout_ms,
          .enable_operation_timeout_ms = d.enable_operation_timeout_ms,
          .boot_timeout_ms = d.boot_timeout_ms,
          .current_limit_a = odrive::current_limit_a(config),
          .check_limits = odrive::check_limits(config),
          .encoder_rate_ms =
              odrive::encoder_rate_ms(config.loop.period_ms, config.timeouts.odometry_ms),
          .streams = stream_rules(config)};
}

OdriveProfile::OdriveProfile(const Params& params)
    : version_(odrive::version_profile(params.firmware)),
      firmware_(params.firmware),
      input_mode_(params.input_mode == OdriveInputMode::vel_ramp ? odrive::kInputModeVelRamp
                                                                 : odrive::kInputModePassthrough),
      gear_ratio_(params.gear_ratio),
      vel_limit_turns_per_s_(params.check_limits.vel_limit_turns_per_s),
      current_limit_a_(params.current_limit_a),
      check_limits_(params.check_limits),
      endpoint_ids_{endpoint_id(params.endpoint_ids[0]), endpoint_id(params.endpoint_ids[1]),
                    endpoint_id(params.endpoint_ids[2]), endpoint_id(params.endpoint_ids[3])},
      endpoints_fw_(params.endpoints_fw),
      endpoints_hw_(params.endpoints_hw),
      heartbeat_timeout_ns_(hal::ms_to_ns(params.heartbeat_timeout_ms)),
      enable_timeout_ns_(hal::ms_to_ns(params.enable_operation_timeout_ms)),
      boot_timeout_ns_(hal::ms_to_ns(params.boot_timeout_ms)),
      encoder_period_ns_(hal::ms_to_ns(params.encoder_rate_ms)),
      streams_{params.streams} {
  const auto& ids = params.node_ids;
  const auto& signs = params.signs;
  valid_ = node_id_valid(ids[kLeft]) && node_id_valid(ids[kRight]) && ids[kLeft] != ids[kRight] &&
           (signs[kLeft] == 1 || signs[kLeft] == -1) &&
           (signs[kRight] == 1 || signs[kRight] == -1) && std::isfinite(params.gear_ratio) &&
           params.gear_ratio > 0.0 && std::isfinite(vel_limit_turns_per_s_) &&
           vel_limit_turns_per_s_ > 0.0F && std::isfinite(current_limit_a_) &&
           current_limit_a_ > 0.0F;
  for (const std::size_t wheel : {kLeft, kRight}) {
    axes_[wheel].node_id = static_cast<std::uint32_t>(ids[wheel] & odrive::kMaxNodeId);
    axes_[wheel].sign = signs[wheel] < 0 ? -1.0 : 1.0;
  }
  if (!valid_) gear_ratio_ = 1.0;
}

// --- Lifecycle (drive_profile.hpp) ------------------------------------------------------------

LifecycleState OdriveProfile::state() const {
  using S = LifecycleState;
  if (requested_ == S::unconfigured) return S::unconfigured;
  if (fault_ != DriveFault::none || requested_ == S::error) return S::error;
  const bool booted =
      phase_ != Phase::boot || (axes_[kLeft].heartbeat_seen && axes_[kRight].heartbeat_seen);
  if (!booted) return S::configuring;
  const bool running = phase_ == Phase::enabling || phase_ == Phase::enabled;
  if (requested_ == S::active) return phase_ == Phase::enabled ? S::active : S::activating;
  return running ? S::deactivating : S::inactive;  // IDLE goes out with the next write_cycle
}

void OdriveProfile::on_configure(hal::TimeNs now_ns) {
  // The boot timeout runs from here (construction has no clock).
  if (!valid_ || requested_ != LifecycleState::unconfigured) return;
  requested_ = LifecycleState::inactive;
  start_ns_ = now_ns;
}

void OdriveProfile::on_activate(hal::TimeNs /*now_ns*/) {
  if (requested_ == LifecycleState::unconfigured) return;
  requested_ = LifecycleState::active;  // begin_enable with the next write_cycle
  estop_latched_ = false;
}

void OdriveProfile::on_deactivate(hal::TimeNs /*now_ns*/) {
  if (requested_ == LifecycleState::unconfigured) return;
  requested_ = LifecycleState::inactive;  // IDLE with the next write_cycle
  estop_latched_ = false;
}

void OdriveProfile::on_error(hal::TimeNs /*now_ns*/, bool estop) {
  if (requested_ == LifecycleState::unconfigured) return;
  requested_ = LifecycleState::error;
  if (estop && !estop_latched_) estop_due_ = true;
  estop_latched_ = estop;
}

void OdriveProfile::on_fault_reset(hal::TimeNs /*now_ns*/) {
  if (requested_ == LifecycleState::unconfigured) return;
  fault_ = DriveFault::none;
  fault_code_ = 0;
  fault_node_ = 0;
  position_bad_ = {};
  status_bad_ = {};
  reset_due_ = true;  // Clear_Errors (and IDLE if running) with the next write_cycle
}

void OdriveProfile::update_phase() {
  if (phase_ == Phase::boot && axes_[kLeft].heartbeat_seen && axes_[kRight].heartbeat_seen) {
    phase_ = Phase::idle;
  }
}

float OdriveProfile::motor_turns_per_s(std::size_t wheel, double wheel_radps) const {
  const double turns_per_s = axes_[wheel].sign * wheel_radps * gear_ratio_ / kTwoPi;
  // Out of float range or NaN: never a frame that means "full speed"; send standstill.
  if (!std::isfinite(turns_per_s) ||
      std::abs(turns_per_s) > static_cast<double>(std::numeric_limits<float>::max())) {
    return 0.0F;
  }
  return static_cast<float>(turns_per_s);
}

std::array<double, kWheelCount> OdriveProfile::as_applied(
    const std::array<double, kWheelCount>& radps) const {
  std::array<double, kWheelCount> applied{};
  for (std::size_t i = 0; i < kWheelCount; ++i) {
    // sign is +-1, so sign * (sign * x) = x: the float32 rounding is all that remains.
    applied[i] =
        axes_[i].sign * static_cast<double>(motor_turns_per_s(i, radps[i])) * kTwoPi / gear_ratio_;
  }
  return applied;
}

std::size_t OdriveProfile::receive_ids(std::span<std::uint32_t> out) const {
  std::size_t n = 0;
  auto add = [&](std::uint32_t id) {
    if (n < out.size()) out[n++] = id;
  };
  for (const Axis& axis : axes_) {
    add(odrive::can_id(axis.node_id, odrive::kHeartbeat));
    add(odrive::can_id(axis.node_id, odrive::kGetEncoderEstimates));
    if (version_.endpoint_access) {
      add(odrive::can_id(axis.node_id, odrive::kGetVersion));
      add(odrive::can_id(axis.node_id, odrive::kTxSdo));
    }
  }
  return n;
}

// --- Read ----------------------------------------------------------------------------------

std::uint32_t OdriveProfile::counted_errors(const Axis& axis) const {
  std::uint32_t ignored = version_.transient_errors;
  if (axis.estop_sent) ignored |= version_.estop_error;  // our own Estop: expected
  return axis.heartbeat.axis_error & ~ignored;
}

void OdriveProfile::bad_frame(BadFrames& stream, const StreamHealthRules& rules) {
  ++stream.in_row;
  if (stream.in_row >= rules.bad_in_row) stream.tripped = true;
}

void OdriveProfile::push_sample(hal::TimeNs first_stamp_ns, hal::TimeNs stamp_ns) {
  if (sample_count_ == samples_.size()) {
    // A poll is overdue: keep the newest samples.
    std::shift_left(samples_.begin(), samples_.end(), 1);
    --sample_count_;
  }
  WheelAngles& s = samples_[sample_count_++];
  for (std::size_t i = 0; i < kWheelCount; ++i) {
    s.position_rad[i] =
        axes_[i].sign * static_cast<double>(axes_[i].estimate.pos_turns) * kTwoPi / gear_ratio_;
  }
  s.stamp_ns = stamp_ns;
  s.first_stamp_ns = first_stamp_ns;
}

OdriveProfile::Axis* OdriveProfile::axis_of(std::uint32_t node) {
  for (Axis& a : axes_) {
    if (a.node_id == node) return &a;
  }
  return nullptr;
}

bool OdriveProfile::on_frame(const hal::CanFrame& frame, hal::TimeNs now_ns) {
  if (!valid_ || frame.extended || frame.id > 0x7FFU) return false;
  const std::uint32_t cmd = frame.id & odrive::kCmdIdMask;
  const bool endpoint_frame = cmd == odrive::kGetVersion || cmd == odrive::kTxSdo;
  if (cmd != odrive::kHeartbeat && cmd != odrive::kGetEncoderEstimates &&
      !(endpoint_frame && version_.endpoint_access)) {
    return false;
  }
  Axis* axis = axis_of(frame.id >> odrive::kCmdIdBits);
  if (axis == nullptr) return false;
  const hal::TimeNs stamp_ns = frame.rx_time_ns != 0 ? frame.rx_time_ns : now_ns;
  switch (cmd) {
    case odrive::kHeartbeat:
      on_heartbeat(*axis, frame, stamp_ns);
      break;
    case odrive::kGetEncoderEstimates:
      on_estimates(*axis, frame, stamp_ns);
      break;
    case odrive::kGetVersion:
      on_version(*axis, frame);
      break;
    default:
      on_tx_sdo(*axis, frame);
      break;
  }
  return true;
}

void OdriveProfile::on_heartbeat(Axis& axis, const hal::CanFrame& frame, hal::TimeNs stamp_ns) {
  const std::optional<odrive::Heartbeat> hb = odrive::decode_heartbeat(frame, firmware_);
  if (!hb) {
    bad_frame(status_bad_, streams_.status);
    return;
  }
  status_bad_.in_row = 0;
  axis.heartbeat = *hb;
  axis.heartbeat_seen = true;
  axis.heartbeat_ns = stamp_ns;
  if (counted_errors(axis) == 0) axis.clear_pending = false;  // Clear_Errors took effect
}

void OdriveProfile::on_estimates(Axis& axis, const hal::CanFrame& frame, hal::TimeNs stamp_ns) {
  const std::optional<odrive::EncoderEstimates> e = odrive::decode_encoder_estimates(frame);
  if (!e) {
    bad_frame(position_bad_, streams_.position);
    return;
  }
  position_bad_.in_row = 0;
  axis.estimate = *e;
  axis.estimate_seen = true;
  axis.estimate_new = true;
  axis.estimate_ns = stamp_ns;
  // One WheelAngles sample once both axes have reported since the last one, stamped with the
  // later of the two (the axes send on their own clocks; a second estimate of one axis before
  // the other's replaces the first).
  if (axes_[kLeft].estimate_new && axes_[kRight].estimate_new) {
    push_sample(std::min(axes_[kLeft].estimate_ns, axes_[kRight].estimate_ns),
                std::max(axes_[kLeft].estimate_ns, axes_[kRight].estimate_ns));
    axes_[kLeft].estimate_new = false;
    axes_[kRight].estimate_new = false;
  }
}

void OdriveProfile::on_version(Axis& axis, const hal::CanFrame& frame) {
  if (frame.rtr) return;  // a request (another host's), not the axis's answer
  const std::optional<odrive::Version> v = odrive::decode_version(frame);
  if (!v) {
    bad_frame(status_bad_, streams_.status);
    return;
  }
  const std::size_t wheel = &axis == &axes_[kLeft] ? kLeft : kRight;
  notes_.version_seen[wheel] = true;
  notes_.version[wheel] = *v;
  axis.version_seen = true;
  axis.version_matches = v->fw == endpoints_fw_ && v->hw == endpoints_hw_;
}

void OdriveProfile::on_tx_sdo(Axis& axis, const hal::CanFrame& frame) {
  const std::optional<odrive::SdoReply> r = odrive::decode_tx_sdo(frame);
  if (!r) {
    bad_frame(status_bad_, streams_.status);
    return;
  }
  if (axis.step != Step::reading) return;  // not a read of ours (another host's, or late)
  for (std::size_t i = 0; i < odrive::kCheckCount; ++i) {
    if (r->endpoint_id == endpoint_ids_[i]) {
      axis.reply[i] = *r;
      axis.answered[i] = true;
    }
  }
}

// --- Supervision (poll) --------------------------------------------------------------------

void OdriveProfile::latch(DriveFault fault, std::uint32_t code, std::uint32_t node) {
  if (fault_ != DriveFault::none) return;  // the first cause stays until reset
  fault_ = fault;
  fault_code_ = code;
  fault_node_ = static_cast<std::uint8_t>(node);
}

void OdriveProfile::refuse(DriveFault fault, const Axis& axis, const char* why,
                           std::uint16_t endpoint, std::uint32_t value_bits) {
  if (fault_ != DriveFault::none) return;
  notes_.refusal = why;
  notes_.refusal_node = static_cast<std::uint8_t>(axis.node_id);
  notes_.refusal_endpoint = endpoint;
  notes_.refusal_value_bits = value_bits;
  // fault_code: the endpoint ID (0 for Get_Version; then the version the axis reported).
  latch(fault, endpoint != 0 ? endpoint : value_bits, axis.node_id);
}

bool OdriveProfile::is_startup_watchdog(const Axis& axis, std::uint32_t errors) const {
  // Only the watchdog bit, in IDLE, on an axis this profile never drove, and once per axis: a
  // second expiry while the profile feeds it every cycle is a real fault (frames not arriving,
  // or a timeout shorter than the loop period).
  return errors == version_.watchdog_error && axis.heartbeat.axis_state == odrive::kAxisStateIdle &&
         !axis.driven && !axis.startup_clear_used;
}

void OdriveProfile::supervise_axis(Axis& axis, hal::TimeNs now_ns) {
  if (!axis.heartbeat_seen) {
    if (now_ns - start_ns_ > boot_timeout_ns_) latch(DriveFault::boot_timeout, 0, axis.node_id);
    return;
  }
  if (now_ns - axis.heartbeat_ns > heartbeat_timeout_ns_) {
    latch(DriveFault::heartbeat_timeout, 0, axis.node_id);
    return;
  }
  if (axis.version_seen && !axis.version_matches) {
    const odrive::Version& v = notes_.version[&axis == &axes_[kLeft] ? kLeft : kRight];
    refuse(DriveFault::sdo_abort, axis, kVersionMismatch, 0,
           static_cast<std::uint32_t>(v.fw[0]) << 16 | v.fw[1] << 8 | v.fw[2]);
  }
  if (axis.clear_pending && now_ns > axis.clear_deadline_ns) axis.clear_pending = false;
  const std::uint32_t errors = counted_errors(axis);
  if (errors == 0 || axis.clear_pending || axis.startup_clear_due) return;
  if (is_startup_watchdog(axis, errors)) {
    axis.startup_clear_due = true;
    axis.startup_clear_used = true;
    ++notes_.startup_watchdog_clears;
    notes_.startup_watchdog_node = static_cast<std::uint8_t>(axis.node_id);
    notes_.startup_watchdog_reason = kStartupWatchdogReason;
    return;
  }
  latch((errors & version_.watchdog_error) != 0 ? DriveFault::watchdog : DriveFault::drive_reported,
        axis.heartbeat.axis_error, axis.node_id);
}

void OdriveProfile::evaluate_checks(Axis& axis) {
  if (axis.step != Step::reading || axis.checks_passed) return;
  if (!axis.version_seen) return;  // the IDs are only meaningful for the version they are from
  for (std::size_t i = 0; i < odrive::kCheckCount; ++i) {
    if (!axis.answered[i]) return;
  }
  for (std::size_t i = 0; i < odrive::kCheckCount; ++i) {
    const char* why =
        odrive::check_failure(static_cast<odrive::Check>(i), axis.reply[i], check_limits_);
    if (why != nullptr) {
      refuse(DriveFault::sdo_abort, axis, why, endpoint_ids_[i], axis.reply[i].value_bits);
      return;
    }
  }
  axis.checks_passed = axis.version_matches;
}

void OdriveProfile::latch_enable_timeout(const Axis& waiting) {
  // A read-back still unanswered says more than the axis state.
  for (const Axis& axis : axes_) {
    if (axis.step != Step::reading) continue;
    if (!axis.version_seen) {
      refuse(DriveFault::sdo_timeout, axis, kNoVersionReply, 0, 0);
      return;
    }
    for (std::size_t i = 0; i < odrive::kCheckCount; ++i) {
      if (!axis.answered[i]) {
        refuse(DriveFault::sdo_timeout, axis, kNoReadReply, endpoint_ids_[i], 0);
        return;
      }
    }
  }
  // fault_code: the axis state the late axis last reported.
  latch(DriveFault::state_timeout, waiting.heartbeat.axis_state, waiting.node_id);
}

void OdriveProfile::supervise_enabling(hal::TimeNs now_ns) {
  bool both = true;
  Axis* waiting = nullptr;
  for (Axis& axis : axes_) {
    evaluate_checks(axis);
    // Closed loop counts only after this profile asked for it (an axis that entered it by
    // itself has not passed the enable check).
    const bool closed_loop = axis.step == Step::closing && axis.heartbeat_ns >= axis.step_ns &&
                             axis.heartbeat.axis_state == odrive::kAxisStateClosedLoopControl &&
                             counted_errors(axis) == 0;
    if (closed_loop) axis.driven = true;
    if (!closed_loop && waiting == nullptr) waiting = &axis;
    both = both && closed_loop;
  }
  if (both) {
    phase_ = Phase::enabled;
  } else if (now_ns - enable_start_ns_ > enable_timeout_ns_) {
    latch_enable_timeout(*waiting);
  }
}

void OdriveProfile::supervise(hal::TimeNs now_ns) {
  if (!valid_ || requested_ == LifecycleState::unconfigured) return;
  update_phase();
  for (Axis& axis : axes_) supervise_axis(axis, now_ns);
  if (phase_ == Phase::enabling) {
    supervise_enabling(now_ns);
  } else if (phase_ == Phase::enabled) {
    for (const Axis& axis : axes_) {
      if (axis.heartbeat.axis_state != odrive::kAxisStateClosedLoopControl) {
        latch(DriveFault::left_operation, axis.heartbeat.axis_state, axis.node_id);
      }
    }
  }
}

DriveInputs OdriveProfile::poll(hal::TimeNs now_ns) {
  supervise(now_ns);
  DriveInputs in;
  in.sample_count = sample_count_;
  std::copy_n(samples_.begin(), sample_count_, in.samples.begin());
  sample_count_ = 0;

  const Axis& l = axes_[kLeft];
  const Axis& r = axes_[kRight];
  const bool estimates_seen = l.estimate_seen && r.estimate_seen;
  in.position.age_ns =
      now_ns - (estimates_seen ? std::min(l.estimate_ns, r.estimate_ns) : start_ns_);
  in.position.fresh =
      valid_ && estimates_seen && in.position.age_ns <= streams_.position.timeout_ns;
  in.position.tripped = position_bad_.tripped;
  in.position.healthy = position_bad_.in_row == 0 && !position_bad_.tripped;

  const bool heartbeats_seen = l.heartbeat_seen && r.heartbeat_seen;
  in.status.age_ns =
      now_ns - (heartbeats_seen ? std::min(l.heartbeat_ns, r.heartbeat_ns) : start_ns_);
  in.status.fresh = valid_ && heartbeats_seen && in.status.age_ns <= streams_.status.timeout_ns;
  in.status.tripped = status_bad_.tripped;
  in.status.healthy = status_bad_.in_row == 0 && !status_bad_.tripped;

  in.ready = valid_ && state() == LifecycleState::active && in.status.fresh;
  for (std::size_t i = 0; i < kWheelCount; ++i) {
    const double wheel_radps =
        static_cast<double>(axes_[i].estimate.vel_turns_per_s) * kTwoPi / gear_ratio_;
    in.moving = in.moving || axes_[i].commanded_turns_per_s != 0.0F ||
                std::abs(wheel_radps) > kMovingWheelRadps;
  }
  in.fault = fault_;
  in.fault_code = fault_code_;
  in.fault_node = fault_node_;
  return in;
}

// --- Write ---------------------------------------------------------------------------------

void OdriveProfile::send_clear_errors(Axis& axis, hal::TimeNs now_ns, FrameSink& out) {
  (void)out.send(odrive::encode_clear_errors(axis.node_id, firmware_));
  // Heartbeats already on their way may still carry the old errors: they count again once a
  // heartbeat without error arrived, or after one heartbeat timeout.
  axis.clear_pending = true;
  axis.clear_deadline_ns = now_ns + heartbeat_timeout_ns_;
  axis.estop_sent = false;
  axis.startup_clear_due = false;
}

void OdriveProfile::send_all_idle(FrameSink& out) {
  for (const Axis& axis : axes_) {
    (void)out.send(odrive::encode_set_axis_state(axis.node_id, odrive::kAxisStateIdle));
  }
}

void OdriveProfile::stop_enabling() {
  for (Axis& axis : axes_) {
    axis.step = Step::off;
    axis.checks_passed = false;
  }
}

bool OdriveProfile::reset_faults(hal::TimeNs now_ns, FrameSink& out) {
  for (Axis& axis : axes_) send_clear_errors(axis, now_ns, out);
  // After a reset the axes run again only through a complete enable sequence.
  if (phase_ == Phase::enabling || phase_ == Phase::enabled) {
    send_all_idle(out);
    stop_enabling();
    phase_ = Phase::idle;
    return true;
  }
  return false;
}

bool OdriveProfile::apply_estop(FrameSink& out) {
  if (!estop_due_) return false;
  estop_due_ = false;
  // Estop disarms the axis at once (and sets ESTOP_REQUESTED); IDLE keeps it off after the error
  // is cleared.
  for (Axis& axis : axes_) {
    (void)out.send(odrive::encode_estop(axis.node_id));
    axis.estop_sent = true;
  }
  send_all_idle(out);
  return true;
}

void OdriveProfile::begin_enable(hal::TimeNs now_ns, FrameSink& out) {
  // The axis executes its CAN messages in order: the limits are in place before closed loop.
  for (Axis& axis : axes_) {
    send_clear_errors(axis, now_ns, out);
    (void)out.send(odrive::encode_set_controller_mode(axis.node_id, odrive::kControlModeVelocity,
                                                      input_mode_));
    (void)out.send(
        odrive::encode_set_limits(axis.node_id, vel_limit_turns_per_s_, current_limit_a_));
    axis.answered = {};
    axis.checks_passed = false;
    axis.step_ns = now_ns;
    if (version_.endpoint_access) {
      axis.step = Step::limits_sent;  // read back in the next cycle, after the axis applied them
    } else {
      // 0.5: no endpoint access over CAN; the watchdog and limits are deploy steps
      // (docs/drives/odrive.md).
      (void)out.send(
          odrive::encode_set_axis_state(axis.node_id, odrive::kAxisStateClosedLoopControl));
      axis.step = Step::closing;
    }
  }
  enable_start_ns_ = now_ns;
  phase_ = Phase::enabling;
}

void OdriveProfile::send_reads(Axis& axis, hal::TimeNs now_ns, FrameSink& out) {
  for (std::size_t i = 0; i < odrive::kCheckCount; ++i) {
    if (!axis.answered[i]) {
      (void)out.send(odrive::encode_rx_sdo_read(axis.node_id, endpoint_ids_[i]));
    }
  }
  // Get_Version went out at start-up (send_housekeeping); again only if it was not answered.
  if (axis.step == Step::reading && !axis.version_seen) {
    (void)out.send(odrive::encode_get_version_request(axis.node_id));
  }
  axis.step_ns = now_ns;
}

void OdriveProfile::advance_enable(hal::TimeNs now_ns, FrameSink& out) {
  for (Axis& axis : axes_) {
    if (axis.step == Step::limits_sent) {
      send_reads(axis, now_ns, out);
      axis.step = Step::reading;
    } else if (axis.step == Step::reading && axis.checks_passed) {
      (void)out.send(
          odrive::encode_set_axis_state(axis.node_id, odrive::kAxisStateClosedLoopControl));
      axis.step = Step::closing;
      axis.step_ns = now_ns;
    } else if (axis.step == Step::reading && now_ns - axis.step_ns >= kReadRetryNs) {
      send_reads(axis, now_ns, out);
    }
  }
}

void OdriveProfile::send_setpoints(bool run, const std::array<double, kWheelCount>& radps,
                                   FrameSink& out) {
  // Every cycle, both axes: the setpoint when running, else 0 (it feeds the axis watchdog).
  for (std::size_t i = 0; i < kWheelCount; ++i) {
    Axis& axis = axes_[i];
    axis.commanded_turns_per_s =
        run && phase_ == Phase::enabled ? motor_turns_per_s(i, radps[i]) : 0.0F;
    (void)out.send(odrive::encode_set_input_vel(axis.node_id, axis.commanded_turns_per_s));
  }
}

void OdriveProfile::send_housekeeping(hal::TimeNs now_ns, FrameSink& out) {
  for (Axis& axis : axes_) {
    // After this cycle's Set_Input_Vel (which feeds the watchdog). Not before both axes were
    // heard: on 0.5 Clear_Errors clears the whole board, and the other axis's own errors must
    // have been seen first.
    if (axis.startup_clear_due && phase_ != Phase::boot && fault_ == DriveFault::none) {
      send_clear_errors(axis, now_ns, out);
    }
    if (version_.endpoint_access && axis.heartbeat_seen && !axis.version_requested) {
      (void)out.send(odrive::encode_get_version_request(axis.node_id));
      axis.version_requested = true;
    }
  }
}

void OdriveProfile::write_cycle(const std::array<double, kWheelCount>& radps, hal::TimeNs now_ns,
                                FrameSink& out) {
  if (!valid_ || requested_ == LifecycleState::unconfigured) return;
  update_phase();
  bool idle_sent = reset_due_ && reset_faults(now_ns, out);
  reset_due_ = false;
  idle_sent = apply_estop(out) || idle_sent;
  const bool running_phase = phase_ == Phase::enabling || phase_ == Phase::enabled;
  const bool run = requested_ == LifecycleState::active && fault_ == DriveFault::none;
  if (!run && running_phase) {
    if (!idle_sent) send_all_idle(out);
    stop_enabling();
    phase_ = Phase::idle;
  }
  if (run && phase_ == Phase::idle) {
    begin_enable(now_ns, out);
  } else if (run && phase_ == Phase::enabling) {
    advance_enable(now_ns, out);
  }
  send_setpoints(run, radps, out);
  send_housekeeping(now_ns, out);
}

double OdriveProfile::position_resolution_rad() const { return kTwoPi * 1e-4 / gear_ratio_; }

// --- Log (start-up and exit only) ----------------------------------------------------------

void OdriveProfile::print_notes(std::FILE* out) const {
  const OdriveNotes& n = notes_;
  if (n.startup_watchdog_clears != 0) {
    std::fprintf(out, "  odrive: %" PRIu32 " start-up watchdog expiry cleared (last node %u): %s\n",
                 n.startup_watchdog_clears, static_cast<unsigned>(n.startup_watchdog_node),
                 n.startup_watchdog_reason);
  }
  for (std::size_t i = 0; i < kWheelCount; ++i) {
    if (!n.version_seen[i]) continue;
    const odrive::Version& v = n.version[i];
    std::fprintf(out, "  odrive node %u: firmware %u.%u.%u%s, hardware %u.%u.%u\n",
                 static_cast<unsigned>(axes_[i].node_id), unsigned{v.fw[0]}, unsigned{v.fw[1]},
                 unsigned{v.fw[2]}, v.fw_unreleased != 0 ? " (unreleased)" : "", unsigned{v.hw[0]},
                 unsigned{v.hw[1]}, unsigned{v.hw[2]});
  }
  if (n.refusal == kVersionMismatch) {
    std::fprintf(out, "  odrive node %u refused: %s\n", static_cast<unsigned>(n.refusal_node),
                 n.refusal);
  } else if (n.refusal != nullptr) {
    std::fprintf(
        out, "  odrive node %u refused: %s (endpoint %u, read 0x%08" PRIX32 " = %g as float)\n",
        static_cast<unsigned>(n.refusal_node), n.refusal, static_cast<unsigned>(n.refusal_endpoint),
        n.refusal_value_bits, static_cast<double>(std::bit_cast<float>(n.refusal_value_bits)));
  }
}

}  // namespace tclf::firmware::drive
