// update: LoopInputs → a command u = (v, ω) inside U and what the drives should do. Odometry,
// the state machine, the reference, the control law and the rate limiter; no frames.
#include <algorithm>
#include <cmath>

#include "tclf/core/angle.hpp"
#include "tclf/core/constraints/constraint.hpp"
#include "tclf/firmware/fault_reactions.hpp"
#include "tclf/firmware/localization/localization_config.hpp"
#include "tclf/firmware/loop_stages.hpp"

namespace tclf::firmware {

namespace {

// At rest: what the odometry may still show when the wheels stand (tick quantisation).
constexpr double kRestSpeedMps = 0.02;
constexpr double kRestYawRateRadps = 0.05;

// Found after the state machine's step, so they can only be FAULT at once (StateMachine::
// fault_now).
static_assert(reaction_of(FaultId::non_finite).reaction == FaultReaction::fault_now);
static_assert(reaction_of(FaultId::command_check).reaction == FaultReaction::fault_now);

}  // namespace

bool ReverseTrackingMonitor::held(bool tracking, hal::TimeNs now_ns, double e3) {
  if (!tracking || !(std::abs(e3) > heading_rad_)) {
    active_ = false;
    return false;
  }
  if (!active_) {
    active_ = true;
    since_ns_ = now_ns;
    return false;
  }
  return now_ns - since_ns_ >= hold_ns_;
}

UpdateStage UpdateStage::create(const ValidatedConfig& validated, const Plant& plant,
                                std::uint16_t challenge_seed) {
  const FirmwareConfig& config = validated.config();
  OdometryParams odometry;
  odometry.wheel_radius_m = config.chair.wheel_radius_m;
  odometry.track_m = config.chair.track_m;
  odometry.max_wheel_speed_radps = config.limits.wheel_speed_radps;
  // The profile's position stream: how fine and how often the drives sample the wheel angles.
  std::visit(
      [&odometry](const drive::DriveProfile auto& p) {
        odometry.position_resolution_rad = p.position_resolution_rad();
        odometry.sample_period_s = static_cast<double>(p.position_sample_period_ns()) * 1e-9;
      },
      plant.drive());

  StateMachineConfig sm;
  sm.challenge_seed = challenge_seed;
  return UpdateStage(config, plant, odometry, sm);
}

UpdateStage::UpdateStage(const FirmwareConfig& config, const Plant& plant,
                         const OdometryParams& odometry, const StateMachineConfig& sm)
    : config_(config),
      trajectory_(plant.trajectory()),
      channel_(std::make_unique<ReferenceChannel>()),
      switch_(*channel_),
      constraint_(plant.constraint()),
      controller_(plant.controller()),
      odometry_(odometry),
      localization_(config.localization.mode == LocalizationMode::off
                        ? nullptr
                        : std::make_unique<LoopLocalization>(
                              localization_params(config.localization, config.loop.period_ms))),
      sm_(sm),
      reverse_(config.safety.reverse_heading_rad, hal::ms_to_ns(config.safety.reverse_hold_ms)),
      lag_predictor_(config.controller.motor_lag_s),  // [controller] motor_lag_s
      duration_s_(duration_of(trajectory_)),
      period_s_(static_cast<double>(config.loop.period_ms) * 1e-3),
      cycle_dt_s_(period_s_),
      odometry_fault_ns_(hal::ms_to_ns(config.timeouts.odometry_fault_ms)) {
  const auto& p = config.trajectory.initial_pose;
  odometry_.reset({p[0], p[1], p[2]});
  pose_ = odometry_.pose();
  if (localization_) localization_->rebase(pose_);
  publish_snapshot(UpdateOutput{}, 0);  // the service sees IDLE at the initial pose until then
}

Reference<3, 2> UpdateStage::reference(double t_s) const {
  const RuntimeTrajectory* runtime = switch_.active();
  return runtime != nullptr ? runtime->reference(t_s) : reference_at(trajectory_, t_s);
}

// At the cycle boundary: a run-time reference the service published takes over (an index
// swap). Time runs from the switch: from now for a replace, from the join time for an append
// or cancel (the old reference's t at the switch becomes the new one's 0, so x_d is continuous).
void UpdateStage::switch_reference(hal::TimeNs now_ns, ControllerState state, bool running) {
  const double t_s = running ? static_cast<double>(now_ns - t0_ns_) * 1e-9 : 0.0;
  const ReferenceSwitch::Change change = switch_.poll(state, running, t_s);
  if (!change.changed) return;
  if (change.mode == StartMode::replace) {
    t0_ns_ = now_ns;
  } else {
    t0_ns_ += static_cast<hal::TimeNs>(std::llround(change.start_at_s * 1e9));
  }
  duration_s_ = switch_.active()->duration_s();
}

void UpdateStage::publish_snapshot(const UpdateOutput& out, hal::TimeNs now_ns) {
  const Pose2d& pose = pose_;
  LoopSnapshot s;
  s.now_ns = now_ns;
  s.state = sm_.state();  // as this cycle's step left it (out.state is after_write's)
  s.pose = {pose.x_m, pose.y_m, pose.theta_rad};
  s.t_s = out.t_s;
  s.duration_s = duration_s_;
  switch_.publish(s);
}

void UpdateStage::integrate_odometry(const drive::DriveInputs& drive) {
  odometry_implausible_ = false;
  for (std::size_t i = 0; i < drive.sample_count; ++i) {
    const drive::WheelAngles& sample = drive.samples[i];
    const double dt_s = static_cast<double>(sample.stamp_ns - last_sample_ns_) * 1e-9;
    const double span_s = static_cast<double>(sample.stamp_ns - last_first_sample_ns_) * 1e-9;
    last_sample_ns_ = sample.stamp_ns;
    last_first_sample_ns_ = sample.first_stamp_ns != 0 ? sample.first_stamp_ns : sample.stamp_ns;
    const OdometryUpdate result = odometry_.update(
        sample.position_rad[drive::kLeft], sample.position_rad[drive::kRight], dt_s, span_s);
    if (result == OdometryUpdate::implausible) odometry_implausible_ = true;
  }
}

void UpdateStage::localize(hal::TimeNs now_ns) {
  pose_ = localization_ ? localization_->step(now_ns, odometry_.pose()) : odometry_.pose();
}

// [localization] mode stop: refusals in a row stop the chair. In any mode, a correction accepted
// inside W that takes V beyond alpha_max (the cycle it is accepted or while it is blended in)
// stops it too: the pose was re-estimated out of W, and steering back hard is not safe. A chair
// already outside W (a start transient) is reported as everywhere else.
void UpdateStage::localization_inputs(StateMachineInputs& m, const UpdateOutput& out) {
  if (!localization_) return;
  m.raised.set(FaultId::localization_refused,
               config_.localization.mode == LocalizationMode::stop && localization_->degraded());
  const double alpha_max = alpha_max_of_active_reference();
  const bool tracking = sm_.state() == ControllerState::tracking;
  const double v = UnicycleTclf::V(out.e, out.ref);
  if (localization_->accepted_now()) correction_from_inside_ = inside_w_;
  m.raised.set(FaultId::localization_outside_region,
               localization_->correcting() && correction_from_inside_ && alpha_max > 0.0 &&
                   tracking && v > alpha_max);
  inside_w_ = tracking && alpha_max > 0.0 && v <= alpha_max;
}

// Where the loop raises the faults of kFaultTable (tclf/protocol/faults.hpp) from this cycle's
// inputs (the rest: step_machine, localization_inputs, Cycle::loop_faults; stale_challenge is the
// state machine's, which owns the challenge); the state machine applies the reactions
// (fault_reactions.hpp).
StateMachineInputs UpdateStage::machine_inputs(const LoopInputs& in) const {
  const drive::DriveInputs& d = in.drive;
  const SupervisorRequests& rq = in.supervisor;
  const ControllerState before = sm_.state();
  StateMachineInputs m;
  m.enable_request = rq.enable;
  m.enable_challenge = rq.enable_challenge;
  m.fault_reset_request = rq.fault_reset;
  m.fault_reset_challenge = rq.fault_reset_challenge;
  m.challenge_used = rq.challenge_used;
  FaultSet& f = m.raised;
  f.set(FaultId::disabled, rq.disable || internal_stop_);
  f.set(FaultId::estop, rq.estop);
  f.set(FaultId::supervisor_e2e, in.supervisor_stream.tripped);
  f.set(FaultId::trajectory, rq.trajectory_invalid);
  f.set(FaultId::odometry_timeout, !d.position.fresh);
  f.set(FaultId::odometry_lost, d.position.age_ns > odometry_fault_ns_);
  f.set(FaultId::odometry_e2e, d.position.tripped);  // a bad-frame rule fired this cycle
  f.set(FaultId::odometry_implausible, odometry_implausible_);
  f.set(FaultId::drive_status_timeout, !d.status.fresh);
  f.set(FaultId::drive_status_e2e, d.status.tripped);
  f.set(FaultId::drive_fault, d.fault != drive::DriveFault::none);
  f.set(FaultId::drive_not_neutral, d.moving || !(u_prev_.array() == 0.0).all());
  f.set(FaultId::bus_off, !in.bus_ok);
  f.set(FaultId::trajectory_end, before == ControllerState::tracking &&
                                     static_cast<double>(in.now_ns - t0_ns_) * 1e-9 >= duration_s_);
  m.blocks_enable.set(FaultId::odometry_e2e, d.position.fresh && !d.position.healthy);
  m.blocks_enable.set(FaultId::drive_status_e2e, d.status.fresh && !d.status.healthy);
  m.stopped = (u_prev_.array() == 0.0).all() && std::abs(odometry_.linear_mps()) < kRestSpeedMps &&
              std::abs(odometry_.angular_radps()) < kRestYawRateRadps &&
              !(d.status.fresh && d.moving);
  return m;
}

ControlOutput<2> UpdateStage::control(double t_s, const Vec<3>& x,
                                      const Reference<3, 2>& ref) const {
  return std::visit(
      [&](const auto& c) -> ControlOutput<2> {
        if constexpr (std::is_same_v<std::decay_t<decltype(c)>, std::monostate>) {
          return {};
        } else if (lag_predictor_.enabled()) {
          // Drive lag (lag_predictor.hpp): the law at the state and reference one lag ahead.
          const double t_ahead = std::min(t_s + lag_predictor_.lag_s(), duration_s_);
          const Reference<3, 2> ref_ahead = reference(t_ahead);
          Vec<3> x_ahead = lag_predictor_.predict(x, u_prev_);
          x_ahead(2) = ref_ahead.x_d(2) + wrap_angle(x_ahead(2) - ref_ahead.x_d(2));
          return c.compute(t_ahead, x_ahead, ref_ahead);
        } else {
          return c.compute(t_s, x, ref);
        }
      },
      controller_);
}

// The acceleration (and jerk) limiter. The result is a point on the segment from the previous
// command to the target; both are in U, which is convex, so the result is in U too.
Vec<2> UpdateStage::rate_limited(const Vec<3>& x, const Vec<2>& target) const {
  Vec<2> from = u_prev_;
  if (!(constraint_value(constraint_, x, from) <= 0.0)) {
    // U depends on x in general: pull the previous command radially toward 0 until inside.
    const SegmentPoint<2> inside =
        std::visit([&](const auto& c) { return feasible_on_segment(c, x, Vec<2>::Zero(), from); },
                   constraint_);
    from = inside.ok ? inside.u : Vec<2>::Zero();
  }
  const LimitsConfig& limits = config_.limits;
  const Vec<2> delta = target - from;
  double s = 1.0;
  const double dv_max = limits.accel_mps2 * cycle_dt_s_;
  const double dw_max = limits.yaw_accel_radps2 * cycle_dt_s_;
  if (std::abs(delta(0)) > dv_max) s = std::min(s, dv_max / std::abs(delta(0)));
  if (std::abs(delta(1)) > dw_max) s = std::min(s, dw_max / std::abs(delta(1)));
  if (limits.jerk_mps3 > 0.0 && std::abs(delta(0)) > 0.0) {
    // s·Δv/dt must stay within accel_prev ± jerk·dt. s stays in [0, 1], so convexity holds; when
    // the jerk band cannot be met on this segment, the acceleration limit alone applies.
    const double accel_full = delta(0) / cycle_dt_s_;
    double s_lo = (accel_prev_mps2_ - limits.jerk_mps3 * cycle_dt_s_) / accel_full;
    double s_hi = (accel_prev_mps2_ + limits.jerk_mps3 * cycle_dt_s_) / accel_full;
    if (s_lo > s_hi) std::swap(s_lo, s_hi);
    const double lo = std::max(0.0, s_lo);
    const double hi = std::min(s, s_hi);
    if (lo <= hi) s = hi;
  }
  return from + s * delta;
}

UpdateOutput UpdateStage::update(const LoopInputs& in, FaultSet loop_faults) {
  UpdateOutput out;
  cycle_dt_s_ = cycle_interval_s(in.now_ns);
  integrate_odometry(in.drive);
  localize(in.now_ns);
  const double e3 = locate(in.now_ns, out);
  const StateMachineOutput step = step_machine(in, loop_faults, e3, out);

  // Arming: a drive that needs an enable sequence (CiA 402, ODrive) follows only once it reports
  // ready. Until then the command is 0 and the trajectory clock stays at 0 (t0 follows now, see
  // locate); a drive that never gets there faults through its profile's enable timeout.
  if (step.entered_tracking) arming_ = !in.drive.ready;
  if (arming_ && (sm_.state() != ControllerState::tracking || in.drive.ready)) arming_ = false;

  run_law(step.entered_tracking, out);
  set_cycle_status(in, step, out);
  select_command(out);
  request_drives(in, step, out);
  publish_snapshot(out, in.now_ns);
  out.reference = switch_.status(out.t_s, duration_s_);
  if (localization_) out.localization = localization_->status();
  return out;
}

// Where the trajectory is now (time runs from the enable, or from the drives' ready): t, x_d,
// u_r, x and e. Returns e3, the heading error in (−π, π].
double UpdateStage::locate(hal::TimeNs now_ns, UpdateOutput& out) {
  if (arming_) t0_ns_ = now_ns;
  const ControllerState before = sm_.state();
  const bool active = before == ControllerState::tracking || before == ControllerState::stopping;
  switch_reference(now_ns, before, active);
  out.t_s = active ? static_cast<double>(now_ns - t0_ns_) * 1e-9 : 0.0;
  out.t_s = std::min(out.t_s, duration_s_);

  const Pose2d& pose = pose_;
  out.ref = reference(out.t_s);
  // x3 unwrapped next to x3d: V and the controller see e3 in (−π, π].
  const double e3 = wrap_angle(pose.theta_rad - out.ref.x_d(2));
  out.x = Vec<3>(pose.x_m, pose.y_m, out.ref.x_d(2) + e3);
  out.e = out.x - out.ref.x_d;
  out.e(2) = e3;
  return e3;
}

StateMachineOutput UpdateStage::step_machine(const LoopInputs& in, FaultSet loop_faults, double e3,
                                             UpdateOutput& out) {
  const ControllerState before = sm_.state();
  StateMachineInputs m = machine_inputs(in);
  m.raised |= loop_faults;
  m.raised.set(FaultId::non_finite,
               !(out.x.allFinite() && out.ref.x_d.allFinite() && out.ref.u_r.allFinite()));
  m.raised.set(FaultId::reverse_tracking,
               reverse_.held(before == ControllerState::tracking, in.now_ns, e3));
  localization_inputs(m, out);
  const StateMachineOutput step = sm_.step(m);
  out.enable_requested = in.supervisor.enable && before == ControllerState::idle;
  out.entered_tracking = step.entered_tracking;
  if (step.entered_tracking) start_run(in.now_ns);
  return step;
}

// A fresh run. The config's [trajectory] is written in a frame that starts at the chair (the
// bench's convention): the odometry restarts at its initial_pose. A run-time reference is in
// the map frame the planner saw the chair in, so the odometry carries on: REP 105 wants the odom
// frame continuous, and a path planned from the chair's pose must find the chair there.
void UpdateStage::start_run(hal::TimeNs now_ns) {
  if (switch_.active() == nullptr) {
    const auto& p = config_.trajectory.initial_pose;
    odometry_.reset({p[0], p[1], p[2]});
    if (localization_) localization_->rebase(odometry_.pose());
    pose_ = localization_ ? localization_->corrector().map_pose() : odometry_.pose();
  }
  t0_ns_ = now_ns;
  accel_prev_mps2_ = 0.0;
  lag_predictor_.reset();
  internal_stop_ = false;
}

// The control law, only while tracking (not in the cycle that entered it, nor while arming); the
// TCLF values are reported in every state.
void UpdateStage::run_law(bool entered_tracking, UpdateOutput& out) {
  out.lyapunov_v = UnicycleTclf::V(out.e, out.ref);
  if (sm_.state() == ControllerState::tracking && !entered_tracking && !arming_) {
    const ControlOutput<2> law = control(out.t_s, out.x, out.ref);
    out.u_raw = law.u;
    last_mu_ = law.diag.mu;
    if (!out.u_raw.allFinite() || !std::isfinite(law.diag.V)) {
      sm_.fault_now(FaultSet{FaultId::non_finite});
      out.u_raw = Vec<2>::Zero();
    } else {
      out.lyapunov_v = law.diag.V;
    }
  }
  out.mu = last_mu_;
}

// W's level for the reference being tracked: [safety] alpha_max certifies the configured
// trajectory, [envelope] alpha_max(E) every run-time reference inside E (0: W unknown).
double UpdateStage::alpha_max_of_active_reference() const {
  return switch_.active() != nullptr ? config_.envelope.alpha_max : config_.safety.alpha_max;
}

// The status bits of this cycle but the write's (after_write). The certified region is
// reported, never a reason to stop by itself.
void UpdateStage::set_cycle_status(const LoopInputs& in, const StateMachineOutput& step,
                                   const UpdateOutput& out) {
  const double alpha_max = alpha_max_of_active_reference();
  const bool outside_w =
      sm_.state() == ControllerState::tracking && (out.e.norm() > config_.safety.max_error_norm ||
                                                   (alpha_max > 0.0 && out.lyapunov_v > alpha_max));
  const bool enable_rejected =
      step.enable_reject != fault_bit::none && in.supervisor.enable && !step.entered_tracking;
  status_ = (outside_w ? status_bit::outside_certified_region : 0U) |
            (localization_ && localization_->degraded() ? status_bit::localization_degraded : 0U) |
            (enable_rejected ? status_bit::enable_rejected : 0U);
}

// The command by state: the law's, pulled into U, rate limited while tracking; a rate-limited
// ramp to 0 while stopping; 0 otherwise.
void UpdateStage::select_command(UpdateOutput& out) {
  const ControllerState state = sm_.state();
  if (state == ControllerState::tracking) {
    Vec<2> target = out.u_raw;
    if (!(constraint_value(constraint_, out.x, target) <= 0.0)) {
      const SegmentPoint<2> pulled = std::visit(
          [&](const auto& c) { return pull_into_constraint(c, out.x, out.ref.u_r, target); },
          constraint_);
      target = pulled.ok ? pulled.u : Vec<2>::Zero();
    }
    out.u_cmd = rate_limited(out.x, target);
  } else if (state == ControllerState::stopping) {
    out.u_cmd = rate_limited(out.x, Vec<2>::Zero());  // (the segment to 0 is a radial scaling)
  }
  if (!out.u_cmd.allFinite()) {
    sm_.fault_now(FaultSet{FaultId::non_finite});
    out.u_cmd = Vec<2>::Zero();
  }
}

// What the drives should do in the state after this cycle's step.
void UpdateStage::request_drives(const LoopInputs& in, const StateMachineOutput& step,
                                 UpdateOutput& out) const {
  out.drive.enable =
      sm_.state() == ControllerState::tracking || sm_.state() == ControllerState::stopping;
  // STOPPING ramps with the loop's own limiter (inside U, within the accelerations); FAULT uses
  // the drive's quick stop (CiA 402 controlword bit 2 = 0, reaction per 0x605A; ODrive IDLE),
  // and an e-stop also the drive's own (ODrive Estop).
  out.drive.quick_stop = sm_.state() == ControllerState::fault;
  out.drive.estop = out.drive.quick_stop && (sm_.reasons() & fault_bit::estop) != 0;
  out.drive.fault_reset = step.fault_cleared;
  out.drive_fault = in.drive.fault;
  out.drive_fault_code = in.drive.fault_code;
  out.drive_fault_node = in.drive.fault_node;
}

void UpdateStage::report_machine(UpdateOutput& out) const {
  out.state = sm_.state();
  out.reasons = sm_.reasons();
  out.challenge = sm_.challenge();
  out.status = status_;
}

// At least half a period (no step of nothing after a late wake-up, no division by zero), at
// most kMaxCycleSteps periods; one period exactly when on time.
double UpdateStage::cycle_interval_s(hal::TimeNs now_ns) {
  const hal::TimeNs since_ns = now_ns - last_cycle_ns_;
  const bool first = last_cycle_ns_ < 0;
  last_cycle_ns_ = now_ns;
  if (first || since_ns == hal::ms_to_ns(config_.loop.period_ms)) return period_s_;
  return std::clamp(static_cast<double>(since_ns) * 1e-9, 0.5 * period_s_,
                    kMaxCycleSteps * period_s_);
}

void UpdateStage::after_write(const WriteOutput& sent, UpdateOutput& out) {
  if (sent.check_failed) sm_.fault_now(FaultSet{FaultId::command_check});
  commit(sent.u_sent);
  report_machine(out);
  if (sent.shrunk) out.status |= status_bit::command_shrunk;
}

// The command as the drives apply it (inside U): the limiter's and the lag predictor's start.
void UpdateStage::commit(const Vec<2>& u_sent) {
  accel_prev_mps2_ = (u_sent(0) - u_prev_(0)) / cycle_dt_s_;
  u_prev_ = u_sent;
  lag_predictor_.advance(u_sent, cycle_dt_s_);
}

}  // namespace tclf::firmware
