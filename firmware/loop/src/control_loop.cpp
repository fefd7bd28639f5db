#include "tclf/firmware/control_loop.hpp"

#include <sys/random.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <limits>
#include <numbers>
#include <variant>

#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/controllers/lag_predictor.hpp"
#include "tclf/core/controllers/norm_constrained.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/controllers/scaled_sontag.hpp"
#include "tclf/core/robots/unicycle.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/odometry.hpp"
#include "tclf/firmware/runner.hpp"
#include "tclf/protocol/protocol.hpp"

namespace tclf::firmware {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr std::int64_t kNsPerMs = 1'000'000;
constexpr int kMaxFramesPerCycle = 64;  // bounded drain: a babbling node cannot starve the loop
// At rest: what the odometry may still show when the wheels stand (tick quantisation).
constexpr double kRestSpeedMps = 0.02;
constexpr double kRestYawRateRadps = 0.05;

using Tclf = UnicycleTclf;
template <class C>
using Proposed = ProposedController<Tclf, C>;
template <class C>
using Scaled = ScaledSontagController<Tclf, C>;

// Every configured constraint × controller combination, chosen at start-up (no RTTI, no heap).
using ControllerVariant =
    std::variant<std::monostate, Proposed<BallU>, Proposed<EllipseU>, Proposed<AsymmetricU>,
                 Proposed<WheelSpeedU>, Proposed<WheelchairU>, Scaled<BallU>, Scaled<EllipseU>,
                 Scaled<AsymmetricU>, Scaled<WheelSpeedU>, Scaled<WheelchairU>,
                 NormConstrainedController<Tclf>>;

std::expected<ControllerVariant, Error> make_controller(const FirmwareConfig& config,
                                                        const ConstraintVariant& constraint) {
  Tclf::Params tclf_params;
  tclf_params.q_pos = config.controller.q_pos;
  tclf_params.q_head = config.controller.q_head;
  const Tclf tclf(tclf_params);
  // c_gain and the solver's iteration budget ([controller] solver_max_iterations).
  const ProposedParams params = proposed_params_of(config.controller);
  switch (config.controller.type) {
    case ControllerType::proposed:
      return std::visit(
          [&](const auto& c) {
            return ControllerVariant{Proposed<std::decay_t<decltype(c)>>(tclf, c, params)};
          },
          constraint);
    case ControllerType::scaled_sontag:
      return std::visit(
          [&](const auto& c) {
            return ControllerVariant{Scaled<std::decay_t<decltype(c)>>(tclf, c)};
          },
          constraint);
    case ControllerType::norm_constrained:
      if (const auto* ball = std::get_if<BallU>(&constraint); ball != nullptr) {
        return ControllerVariant{NormConstrainedController<Tclf>(tclf, ball->beta, params)};
      }
      return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                         "controller.type = \"norm_constrained\" needs "
                                         "constraint.model = \"ball\""));
  }
  return std::unexpected(Error::make(ErrorCode::invalid_argument, "unknown controller.type"));
}

double wrap_angle(double angle_rad) { return std::remainder(angle_rad, 2.0 * kPi); }

std::uint16_t to_bus_faults(std::uint32_t reasons) {
  namespace cf = protocol::controller_fault;
  std::uint16_t bits = 0;
  if ((reasons & (fault_bit::odometry_timeout | fault_bit::odometry_lost)) != 0)
    bits |= cf::odometry_timeout;
  if ((reasons & fault_bit::odometry_e2e) != 0) bits |= cf::odometry_e2e;
  if ((reasons & fault_bit::odometry_implausible) != 0) bits |= cf::odometry_implausible;
  if ((reasons & fault_bit::drive_status_timeout) != 0) bits |= cf::drive_status_timeout;
  if ((reasons & fault_bit::drive_status_e2e) != 0) bits |= cf::drive_status_e2e;
  if ((reasons & fault_bit::drive_fault) != 0) bits |= cf::drive_fault;
  if ((reasons & fault_bit::supervisor_e2e) != 0) bits |= cf::supervisor_e2e;
  if ((reasons & fault_bit::trajectory) != 0) bits |= cf::trajectory;
  if ((reasons & fault_bit::estop) != 0) bits |= cf::estop;
  if ((reasons & fault_bit::non_finite) != 0) bits |= cf::nonfinite;
  if ((reasons & fault_bit::command_check) != 0) bits |= cf::constraint_check;
  if ((reasons & fault_bit::overruns) != 0) bits |= cf::loop_overrun;
  if ((reasons & fault_bit::bus_off) != 0) bits |= cf::can_bus;
  if ((reasons & fault_bit::reverse_tracking) != 0) bits |= cf::reverse_tracking;
  return bits;
}

// Statuses are published as statuses: leaving W never shows up as a fault.
std::uint8_t to_bus_status(std::uint32_t status) {
  std::uint8_t bits = 0;
  if ((status & status_bit::outside_certified_region) != 0)
    bits |= protocol::controller_status_flag::outside_certified_region;
  return bits;
}

// The received stream's health rules from [timeouts] and [safety].
protocol::StreamHealthConfig stream_config(const FirmwareConfig& config, hal::TimeNs timeout_ns) {
  protocol::StreamHealthConfig stream;
  stream.e2e.timeout_ns = timeout_ns;
  stream.e2e.bad_to_fault = static_cast<std::uint8_t>(config.safety.e2e_max_bad_in_row);
  stream.window_frames = static_cast<std::uint8_t>(config.safety.e2e_window_frames);
  stream.window_bad_to_fault = static_cast<std::uint8_t>(config.safety.e2e_window_bad);
  return stream;
}

// Where this run's challenge sequence starts (FreshnessChallenge): the kernel's random pool,
// mixed with the start-up time in case the pool is not ready this early in boot.
std::uint16_t start_up_challenge_seed(hal::TimeNs now_ns) {
  std::uint16_t random = 0;
  if (getrandom(&random, sizeof random, GRND_NONBLOCK) != static_cast<ssize_t>(sizeof random)) {
    random = 0;
  }
  const auto t = static_cast<std::uint64_t>(now_ns);
  return static_cast<std::uint16_t>(random ^ t ^ (t >> 16U) ^ (t >> 32U) ^ (t >> 48U));
}

std::uint32_t saturate_u32(std::uint64_t value) {
  return value > std::numeric_limits<std::uint32_t>::max()
             ? std::numeric_limits<std::uint32_t>::max()
             : static_cast<std::uint32_t>(value);
}

}  // namespace

struct ControlLoop::Impl {
  Impl(const FirmwareConfig& cfg, hal::CanBus& can, hal::Clock& clk, TelemetrySink* telemetry,
       TrajectoryVariant traj, ConstraintVariant u_set, ControllerVariant ctrl,
       const OdometryParams& odom_params, const StateMachineConfig& sm_config,
       const protocol::StreamHealthConfig& odom_stream,
       const protocol::StreamHealthConfig& drive_stream,
       const protocol::StreamHealthConfig& supervisor_stream)
      : config(cfg),
        bus(&can),
        clock(&clk),
        sink(telemetry),
        trajectory(traj),
        constraint(u_set),
        controller(ctrl),
        odometry(odom_params),
        sm(sm_config),
        odom_health(odom_stream),
        drive_health(drive_stream),
        supervisor_health(supervisor_stream),
        odometry_fault_ns(static_cast<std::int64_t>(cfg.timeouts.odometry_fault_ms) * kNsPerMs),
        period_ns(static_cast<std::int64_t>(cfg.loop.period_ms) * kNsPerMs),
        status_period_ns(static_cast<std::int64_t>(cfg.loop.status_period_ms) * kNsPerMs) {
    const auto& p = cfg.trajectory.initial_pose;
    odometry.reset({p[0], p[1], p[2]});
  }

  FirmwareConfig config;
  hal::CanBus* bus;
  hal::Clock* clock;
  TelemetrySink* sink;
  TrajectoryVariant trajectory;
  ConstraintVariant constraint;
  ControllerVariant controller;
  DiffDriveOdometry odometry;
  StateMachine sm;
  // The one owner of each received stream's health: E2E, freshness, bad-frame rules.
  protocol::StreamHealth odom_health;
  protocol::StreamHealth drive_health;
  protocol::StreamHealth supervisor_health;
  std::int64_t odometry_fault_ns;  // no valid odometry this long: FAULT
  protocol::AliveCounter command_counter{};
  protocol::AliveCounter status_counter{};
  protocol::AliveCounter error_counter{};
  protocol::AliveCounter lyapunov_counter{};

  std::int64_t period_ns;
  std::int64_t status_period_ns;
  hal::TimeNs next_status_ns = 0;
  std::uint64_t telemetry_divider = 1;

  // Freshness of the inputs.
  hal::TimeNs last_odometry_rx_ns = 0;
  protocol::DriveStatus drive{};

  // Requests gathered while draining this cycle.
  bool enable_request = false;
  bool disable_request = false;
  bool estop_request = false;
  bool fault_reset_request = false;
  std::uint16_t enable_challenge = 0;  // carried by the enable / fault_reset frame
  std::uint16_t fault_reset_challenge = 0;
  bool challenge_used = false;
  std::uint16_t published_challenge = 0;  // in the last ControllerStatus sent
  bool odometry_implausible = false;
  bool bus_error = false;
  bool internal_stop = false;
  bool trajectory_invalid = false;  // a select named a trajectory that is not configured

  // Tracking.
  hal::TimeNs t0_ns = 0;
  Vec<2> u_prev = Vec<2>::Zero();  // last command sent, as the drive decodes it (inside U)
  double accel_prev_mps2 = 0.0;    // for the optional jerk limit
  MotorLagPredictor lag_predictor{config.controller.motor_lag_s};  // [controller] motor_lag_s
  std::uint32_t overruns_in_row = 0;
  std::uint32_t status = 0;
  double last_mu = 0.0;
  std::int64_t last_wake_latency_ns = 0;  // set by run() before each cycle

  LoopStats stats{};
  CycleReport report{};

  void drain(hal::TimeNs now_ns);
  void handle_odometry(const protocol::WheelOdometry& msg, std::uint8_t counter, hal::TimeNs rx_ns,
                       hal::TimeNs now_ns);
  void handle_supervisor(const protocol::SupervisorCommand& msg, std::uint8_t counter,
                         hal::TimeNs now_ns);
  [[nodiscard]] Vec<2> rate_limited(const Vec<3>& x, const Vec<2>& target);
  CycleReport cycle();
  bool send(const hal::CanFrame& frame);
};

bool is_zero(const Vec<2>& u) { return u(0) == 0.0 && u(1) == 0.0; }

bool ControlLoop::Impl::send(const hal::CanFrame& frame) {
  const hal::IoResult result = bus->send(frame);
  if (result.ok()) {
    ++stats.frames_sent;
    return true;
  }
  ++stats.send_failures;
  if (result.status == hal::IoStatus::error) bus_error = true;
  return false;
}

void ControlLoop::Impl::handle_odometry(const protocol::WheelOdometry& msg, std::uint8_t counter,
                                        hal::TimeNs rx_ns, hal::TimeNs now_ns) {
  // The checker counts bad frames in a row (N-in-a-row rule), also a counter stuck across its
  // timeout.
  const protocol::E2EStatus e2e = odom_health.on_frame(counter, now_ns);
  switch (e2e) {
    case protocol::E2EStatus::repeated:
      ++stats.e2e_repeated;
      return;
    case protocol::E2EStatus::wrong_sequence:
      ++stats.e2e_wrong_sequence;
      return;
    case protocol::E2EStatus::ok_some_lost:
      ++stats.e2e_lost;
      break;
    default:
      break;
  }
  if (!protocol::is_usable(e2e)) return;
  // The counters are absolute: lost frames only lengthen dt, they lose no motion.
  const double dt_s = static_cast<double>(rx_ns - last_odometry_rx_ns) * 1e-9;
  const OdometryUpdate update = odometry.update(msg.left_ticks, msg.right_ticks, dt_s);
  last_odometry_rx_ns = rx_ns;
  if (update == OdometryUpdate::implausible) {
    ++stats.odometry_rejected;
    odometry_implausible = true;
    return;
  }
}

void ControlLoop::Impl::handle_supervisor(const protocol::SupervisorCommand& msg,
                                          std::uint8_t counter, hal::TimeNs now_ns) {
  const protocol::E2EStatus e2e = supervisor_health.on_frame(counter, now_ns);
  // An e-stop that passed the CRC is obeyed whatever its counter says: stopping is always safe.
  if (msg.action == protocol::SupervisorAction::estop) {
    estop_request = true;
    return;
  }
  // Any enable / fault_reset that passed the CRC uses up the challenge, even if dropped below.
  const bool current = msg.challenge == sm.challenge();
  if (msg.action == protocol::SupervisorAction::enable) {
    if (!enable_request || current) enable_challenge = msg.challenge;
    challenge_used = true;
  } else if (msg.action == protocol::SupervisorAction::fault_reset) {
    if (!fault_reset_request || current) fault_reset_challenge = msg.challenge;
    challenge_used = true;
  }
  if (!protocol::is_usable(e2e) && e2e != protocol::E2EStatus::timeout) {
    if (e2e == protocol::E2EStatus::repeated) ++stats.e2e_repeated;
    if (e2e == protocol::E2EStatus::wrong_sequence) ++stats.e2e_wrong_sequence;
    return;
  }
  switch (msg.action) {
    case protocol::SupervisorAction::enable:
      enable_request = true;
      break;
    case protocol::SupervisorAction::disable:
      disable_request = true;
      break;
    case protocol::SupervisorAction::fault_reset:
      fault_reset_request = true;
      break;
    case protocol::SupervisorAction::select_trajectory:
      // One trajectory is configured: index 0. Any other is a latched `trajectory` fault; the
      // valid selection stays.
      if (msg.trajectory_index != 0) trajectory_invalid = true;
      break;
    case protocol::SupervisorAction::estop:
      break;
  }
}

void ControlLoop::Impl::drain(hal::TimeNs now_ns) {
  for (int i = 0; i < kMaxFramesPerCycle; ++i) {
    hal::CanFrame frame;
    const hal::IoResult result = bus->receive(frame, 0);
    if (result.status == hal::IoStatus::would_block) break;
    if (result.status == hal::IoStatus::error) {
      bus_error = true;
      break;
    }
    ++stats.frames_received;
    const hal::TimeNs rx_ns = frame.rx_time_ns != 0 ? frame.rx_time_ns : now_ns;
    auto decoded = protocol::decode_any(frame);
    if (!decoded) {
      const protocol::AnyDecodeError& err = decoded.error();
      if (!err.known_kind) {
        ++stats.frames_ignored;
        continue;
      }
      ++stats.decode_errors;
      if (err.error == protocol::DecodeError::wrong_crc) ++stats.e2e_wrong_crc;
      // Discarded; counted against the sender's E2E state.
      if (err.kind == protocol::MessageKind::wheel_odometry) {
        (void)odom_health.on_bad_frame(now_ns);
      } else if (err.kind == protocol::MessageKind::drive_status) {
        (void)drive_health.on_bad_frame(now_ns);
      } else if (err.kind == protocol::MessageKind::supervisor_command) {
        (void)supervisor_health.on_bad_frame(now_ns);
      }
      continue;
    }
    const protocol::AnyMessage& any = *decoded;
    if (const auto* odom = std::get_if<protocol::WheelOdometry>(&any.msg)) {
      handle_odometry(*odom, any.alive_counter, rx_ns, now_ns);
    } else if (const auto* drive_status = std::get_if<protocol::DriveStatus>(&any.msg)) {
      const protocol::E2EStatus e2e = drive_health.on_frame(any.alive_counter, now_ns);
      if (protocol::is_usable(e2e)) {
        drive = *drive_status;
      } else if (e2e == protocol::E2EStatus::repeated) {
        ++stats.e2e_repeated;
      } else if (e2e == protocol::E2EStatus::wrong_sequence) {
        ++stats.e2e_wrong_sequence;
      }
    } else if (const auto* supervisor = std::get_if<protocol::SupervisorCommand>(&any.msg)) {
      handle_supervisor(*supervisor, any.alive_counter, now_ns);
    } else {
      ++stats.frames_ignored;  // our own kinds echoed back, ground truth, ...
    }
  }
}

// The acceleration (and jerk) limiter. The result is a point on the segment from the previous
// command to the target; both are in U, which is convex, so the result is in U too.
Vec<2> ControlLoop::Impl::rate_limited(const Vec<3>& x, const Vec<2>& target) {
  Vec<2> from = u_prev;
  if (!(constraint_value(constraint, x, from) <= 0.0)) {
    // U depends on x in general: pull the previous command radially toward 0 until inside.
    const SegmentPoint<2> inside = std::visit(
        [&](const auto& c) { return feasible_on_segment(c, x, Vec<2>::Zero(), from); }, constraint);
    from = inside.ok ? inside.u : Vec<2>::Zero();
  }
  const double dt_s = static_cast<double>(period_ns) * 1e-9;
  const Vec<2> delta = target - from;
  double s = 1.0;
  const double dv_max = config.limits.accel_mps2 * dt_s;
  const double dw_max = config.limits.yaw_accel_radps2 * dt_s;
  if (std::abs(delta(0)) > dv_max) s = std::min(s, dv_max / std::abs(delta(0)));
  if (std::abs(delta(1)) > dw_max) s = std::min(s, dw_max / std::abs(delta(1)));
  if (config.limits.jerk_mps3 > 0.0 && std::abs(delta(0)) > 0.0) {
    // s·Δv/dt must stay within accel_prev ± jerk·dt. s stays in [0, 1], so convexity holds; when
    // the jerk band cannot be met on this segment, the acceleration limit alone applies.
    const double accel_full = delta(0) / dt_s;
    double s_lo = (accel_prev_mps2 - config.limits.jerk_mps3 * dt_s) / accel_full;
    double s_hi = (accel_prev_mps2 + config.limits.jerk_mps3 * dt_s) / accel_full;
    if (s_lo > s_hi) std::swap(s_lo, s_hi);
    const double lo = std::max(0.0, s_lo);
    const double hi = std::min(s, s_hi);
    if (lo <= hi) s = hi;
  }
  return from + s * delta;
}

CycleReport ControlLoop::Impl::cycle() {
  const hal::TimeNs now_ns = clock->now_ns();
  enable_request = disable_request = estop_request = fault_reset_request = false;
  challenge_used = false;
  odometry_implausible = false;
  trajectory_invalid = false;
  bus_error = false;

  bus->service(now_ns);
  drain(now_ns);
  // Every frame was judged as it arrived; this reads the result once for the cycle.
  const protocol::StreamHealthSnapshot odom_now = odom_health.poll(now_ns);
  const protocol::StreamHealthSnapshot drive_now = drive_health.poll(now_ns);
  const protocol::StreamHealthSnapshot supervisor_now = supervisor_health.poll(now_ns);

  const hal::BusState bus_state = bus->stats().bus_state;
  const bool bus_ok =
      !bus_error && bus_state != hal::BusState::bus_off && bus_state != hal::BusState::down;

  // Where the trajectory is now (time runs from the enable).
  const ControllerState before = sm.state();
  const bool active = before == ControllerState::tracking || before == ControllerState::stopping;
  const double duration_s = duration_of(trajectory);
  double t_s = active ? static_cast<double>(now_ns - t0_ns) * 1e-9 : 0.0;
  t_s = std::min(t_s, duration_s);

  const Pose2d& pose = odometry.pose();
  Reference<3, 2> ref = reference_at(trajectory, t_s);
  // x3 unwrapped next to x3d: V and the controller see e3 in (−π, π].
  const double e3 = wrap_angle(pose.theta_rad - ref.x_d(2));
  const Vec<3> x(pose.x_m, pose.y_m, ref.x_d(2) + e3);
  const Vec<3> e = x - ref.x_d;
  const bool state_finite = x.allFinite() && ref.x_d.allFinite() && ref.u_r.allFinite();

  StateMachineInputs in;
  in.now_ns = now_ns;
  in.enable_request = enable_request;
  in.disable_request = disable_request || internal_stop;
  in.estop_request = estop_request;
  in.fault_reset_request = fault_reset_request;
  in.enable_challenge = enable_challenge;
  in.fault_reset_challenge = fault_reset_challenge;
  in.challenge_used = challenge_used;
  in.supervisor_e2e_tripped = supervisor_now.tripped;
  in.trajectory_invalid = trajectory_invalid;
  in.odometry_fresh = odom_now.fresh;
  in.odometry_lost = odom_now.age_ns > odometry_fault_ns;
  in.odometry_healthy = odom_now.healthy;
  in.odometry_e2e_tripped = odom_now.tripped;
  in.odometry_implausible = odometry_implausible;
  in.drive_status_fresh = drive_now.fresh;
  in.drive_status_healthy = drive_now.healthy;
  in.drive_status_e2e_tripped = drive_now.tripped;
  in.drive_fault = drive.state == protocol::DriveState::fault || drive.fault_bits != 0;
  in.drive_neutral = !drive.moving && is_zero(u_prev);
  in.bus_ok = bus_ok;
  in.non_finite = !state_finite;
  in.trajectory_finished = before == ControllerState::tracking &&
                           static_cast<double>(now_ns - t0_ns) * 1e-9 >= duration_s;
  in.overruns_in_row = overruns_in_row;
  in.reverse_heading = std::abs(e3) > config.safety.reverse_heading_rad;
  in.stopped = is_zero(u_prev) && std::abs(odometry.linear_mps()) < kRestSpeedMps &&
               std::abs(odometry.angular_radps()) < kRestYawRateRadps &&
               !(drive_now.fresh && drive.moving);

  const StateMachineOutput out = sm.step(in);
  if (enable_request && before == ControllerState::idle && !out.entered_tracking) {
    ++stats.enables_rejected;
  }
  if (out.entered_tracking) {
    // A fresh run: the chair is at the configured initial pose in the trajectory frame.
    const auto& p = config.trajectory.initial_pose;
    odometry.reset({p[0], p[1], p[2]});
    t0_ns = now_ns;
    accel_prev_mps2 = 0.0;
    lag_predictor.reset();
    internal_stop = false;
  }

  // Controller (only while tracking; the TCLF values are reported in every state).
  Vec<2> u_raw = Vec<2>::Zero();
  double lyapunov_v = UnicycleTclf::V(e, ref);
  if (sm.state() == ControllerState::tracking && !out.entered_tracking) {
    const ControlOutput<2> control = std::visit(
        [&](const auto& c) -> ControlOutput<2> {
          if constexpr (std::is_same_v<std::decay_t<decltype(c)>, std::monostate>) {
            return {};
          } else if (lag_predictor.enabled()) {
            // Drive lag (lag_predictor.hpp): the law at the state and reference one lag ahead.
            const double t_ahead = std::min(t_s + lag_predictor.lag_s(), duration_s);
            const Reference<3, 2> ref_ahead = reference_at(trajectory, t_ahead);
            Vec<3> x_ahead = lag_predictor.predict(x, u_prev);
            x_ahead(2) = ref_ahead.x_d(2) + wrap_angle(x_ahead(2) - ref_ahead.x_d(2));
            return c.compute(t_ahead, x_ahead, ref_ahead);
          } else {
            return c.compute(t_s, x, ref);
          }
        },
        controller);
    u_raw = control.u;
    last_mu = control.diag.mu;
    if (!u_raw.allFinite() || !std::isfinite(control.diag.V)) {
      sm.latch_fault(fault_bit::non_finite);
      u_raw = Vec<2>::Zero();
    } else {
      lyapunov_v = control.diag.V;
    }
  }

  // Certified region (reported, never a reason to stop by itself).
  status &= ~status_bit::outside_certified_region;
  if (sm.state() == ControllerState::tracking &&
      (e.norm() > config.safety.max_error_norm ||
       (config.safety.alpha_max > 0.0 && lyapunov_v > config.safety.alpha_max))) {
    status |= status_bit::outside_certified_region;
  }
  status &= ~(status_bit::enable_rejected | status_bit::command_shrunk);
  if (out.enable_reject != fault_bit::none && enable_request && !out.entered_tracking) {
    status |= status_bit::enable_rejected;
  }

  // Command selection by state.
  const ControllerState state = sm.state();
  Vec<2> u_cmd = Vec<2>::Zero();
  if (state == ControllerState::tracking) {
    Vec<2> target = u_raw;
    if (!(constraint_value(constraint, x, target) <= 0.0)) {
      const SegmentPoint<2> pulled = std::visit(
          [&](const auto& c) { return pull_into_constraint(c, x, ref.u_r, target); }, constraint);
      target = pulled.ok ? pulled.u : Vec<2>::Zero();
    }
    u_cmd = rate_limited(x, target);
  } else if (state == ControllerState::stopping) {
    u_cmd = rate_limited(x, Vec<2>::Zero());  // (the segment to 0 is a radial scaling: in U)
  }
  if (!u_cmd.allFinite()) {
    sm.latch_fault(fault_bit::non_finite);
    u_cmd = Vec<2>::Zero();
  }

  // Per-wheel setpoints; check what the drive will decode, shrink toward 0 until it is in U.
  const bool enable =
      sm.state() == ControllerState::tracking || sm.state() == ControllerState::stopping;
  static constexpr std::array<double, 8> kShrink = {1.0,  0.9995, 0.999, 0.995,
                                                    0.99, 0.95,   0.5,   0.0};
  hal::CanFrame command_frame;
  Vec<2> u_sent = Vec<2>::Zero();
  WheelSpeeds wheels_sent{};
  double g_sent = constraint_value(constraint, x, Vec<2>::Zero());
  const std::uint8_t counter = command_counter.next();
  for (std::size_t i = 0; i < kShrink.size(); ++i) {
    const Vec<2> u_try = kShrink[i] * u_cmd;
    const WheelSpeeds w = wheel_speeds_from(config.chair, u_try(0), u_try(1));
    const hal::CanFrame frame =
        protocol::encode(protocol::DriveCommand{w.left_radps, w.right_radps, enable}, counter);
    const auto decoded = protocol::decode_drive_command(frame);
    if (!decoded) continue;
    wheels_sent = {decoded->msg.left_wheel_radps, decoded->msg.right_wheel_radps};
    u_sent = body_velocity_from(config.chair, wheels_sent);
    g_sent = constraint_value(constraint, x, u_sent);
    command_frame = frame;
    if (g_sent <= 0.0) {
      if (i > 0) {
        ++stats.commands_shrunk;
        status |= status_bit::command_shrunk;
      }
      break;
    }
  }
  if (!(g_sent <= 0.0)) {
    // Cannot happen with 0 interior (H2); keep the promise anyway: neutral and FAULT.
    sm.latch_fault(fault_bit::command_check);
    command_frame = protocol::encode(protocol::DriveCommand{0.0, 0.0, false}, counter);
    u_sent = Vec<2>::Zero();
    wheels_sent = {};
    g_sent = constraint_value(constraint, x, u_sent);
  }
  const bool command_sent = send(command_frame);
  const double dt_s = static_cast<double>(period_ns) * 1e-9;
  accel_prev_mps2 = (u_sent(0) - u_prev(0)) / dt_s;
  u_prev = u_sent;
  lag_predictor.advance(u_sent, dt_s);

  // Telemetry frames (10 ms nominal) and the heartbeat.
  if (stats.cycles % telemetry_divider == 0) {
    send(protocol::encode(protocol::TelemetryError{e(0), e(1), e3}, error_counter.next()));
    send(protocol::encode(protocol::TelemetryLyapunov{last_mu, lyapunov_v, g_sent},
                          lyapunov_counter.next()));
  }
  // Also at once when the challenge changed, so a supervisor never waits a period for it.
  if (now_ns >= next_status_ns || sm.challenge() != published_challenge) {
    protocol::ControllerStatus status_msg;
    status_msg.state = sm.state();
    status_msg.fault_bits = to_bus_faults(sm.reasons());
    status_msg.status_bits = to_bus_status(status);
    // decode_errors already holds the wrong-CRC frames: each rejected frame counts once.
    status_msg.e2e_error_count =
        saturate_u32(stats.decode_errors + stats.e2e_repeated + stats.e2e_wrong_sequence);
    status_msg.overrun_count = saturate_u32(stats.overruns);
    status_msg.dropped_log_count = saturate_u32(stats.telemetry_dropped);
    status_msg.challenge = sm.challenge();
    if (send(protocol::encode(status_msg, status_counter.next()))) {
      published_challenge = status_msg.challenge;  // else: again next cycle
    }
    next_status_ns = now_ns + status_period_ns;
  }
  if (bus_error) {
    // A send failed with an error (interface down): FAULT, as a receive error would.
    sm.latch_fault(fault_bit::bus_off);
  }

  CycleReport r;
  r.now_ns = now_ns;
  r.state = sm.state();
  r.reasons = sm.reasons();
  r.status = status;
  r.t_s = t_s;
  r.pose = {x(0), x(1), wrap_angle(x(2))};
  r.error = {e(0), e(1), e3};
  r.lyapunov_v = lyapunov_v;
  r.command = {u_sent(0), u_sent(1)};
  r.wheel_radps = {wheels_sent.left_radps, wheels_sent.right_radps};
  r.constraint_g = g_sent;
  r.command_sent = command_sent;
  r.compute_ns = clock->now_ns() - now_ns;
  stats.compute.add(r.compute_ns);
  ++stats.cycles;

  if (sink != nullptr) {
    TelemetryRecord rec;
    rec.time_ns = now_ns;
    rec.t_s = t_s;
    rec.state = static_cast<std::uint8_t>(r.state);
    rec.reasons = r.reasons;
    rec.status = r.status;
    for (int k = 0; k < 3; ++k) {
      rec.x[k] = x(k);
      rec.x_d[k] = ref.x_d(k);
      rec.e[k] = e(k);
    }
    rec.e[2] = e3;
    for (int k = 0; k < 2; ++k) {
      rec.u_r[k] = ref.u_r(k);
      rec.u_raw[k] = u_raw(k);
      rec.u[k] = u_sent(k);
    }
    rec.wheel_radps[0] = wheels_sent.left_radps;
    rec.wheel_radps[1] = wheels_sent.right_radps;
    rec.lyapunov_v = lyapunov_v;
    rec.constraint_g = g_sent;
    rec.compute_ns = r.compute_ns;
    rec.latency_ns = last_wake_latency_ns;
    if (!sink->try_push(rec)) {
      ++stats.telemetry_dropped;
    }
  }
  report = r;
  return r;
}

// ---------------------------------------------------------------------------------------------

ControlLoop::ControlLoop(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ControlLoop::ControlLoop(ControlLoop&&) noexcept = default;
ControlLoop& ControlLoop::operator=(ControlLoop&&) noexcept = default;
ControlLoop::~ControlLoop() = default;

std::expected<ControlLoop, tclf::Error> ControlLoop::create(const FirmwareConfig& config,
                                                            hal::CanBus& bus, hal::Clock& clock,
                                                            TelemetrySink* sink) {
  if (auto valid = validate_config(config); !valid) {
    return std::unexpected(valid.error());
  }
  auto trajectory = make_trajectory(config.trajectory);
  if (!trajectory) return std::unexpected(trajectory.error());
  auto constraint = make_constraint(config);
  if (!constraint) return std::unexpected(constraint.error());
  auto controller = make_controller(config, *constraint);
  if (!controller) return std::unexpected(controller.error());

  OdometryParams odom;
  odom.wheel_radius_m = config.chair.wheel_radius_m;
  odom.track_m = config.chair.track_m;
  odom.ticks_per_rev = config.chair.encoder_ticks_per_rev;
  odom.max_wheel_speed_radps = config.limits.wheel_speed_radps;
  odom.sample_period_s =
      static_cast<double>(protocol::message_info(protocol::MessageKind::wheel_odometry).period_ms) *
      1e-3;

  StateMachineConfig sm;
  sm.reverse_hold_ns = static_cast<std::int64_t>(config.safety.reverse_hold_ms) * kNsPerMs;
  sm.overruns_to_fault = static_cast<std::uint32_t>(config.safety.overruns_to_fault);
  sm.challenge_seed = start_up_challenge_seed(clock.now_ns());

  const protocol::StreamHealthConfig odom_stream =
      stream_config(config, static_cast<std::int64_t>(config.timeouts.odometry_ms) * kNsPerMs);
  const protocol::StreamHealthConfig drive_stream =
      stream_config(config, static_cast<std::int64_t>(config.timeouts.drive_status_ms) * kNsPerMs);
  // Event-driven: the checker's default timeout only decides when it resynchronises.
  const protocol::StreamHealthConfig supervisor_stream =
      stream_config(config, protocol::E2EConfig{}.timeout_ns);

  auto impl =
      std::make_unique<Impl>(config, bus, clock, sink, *trajectory, *constraint, *controller, odom,
                             sm, odom_stream, drive_stream, supervisor_stream);
  impl->telemetry_divider =
      static_cast<std::uint64_t>(std::max(1, 10 / std::max(1, config.loop.period_ms)));
  impl->next_status_ns = clock.now_ns();
  return ControlLoop(std::move(impl));
}

CycleReport ControlLoop::cycle() { return impl_->cycle(); }

void ControlLoop::request_stop() { impl_->internal_stop = true; }

void ControlLoop::run(const std::atomic<bool>& stop_requested, CycleObserver* observer) {
  Impl& s = *impl_;
  // The loop's own accounting runs first, then the caller's observer sees the same cycle.
  struct Accounting final : CycleObserver {
    Accounting(Impl& impl, CycleObserver* then) : loop(impl), next(then) {}
    void on_cycle(const CycleTiming& timing) override {
      if (timing.overran) ++loop.stats.overruns;
      loop.stats.skipped_periods += timing.skipped_periods;
      loop.overruns_in_row = timing.overruns_in_row;  // read by the state machine next cycle
      loop.stats.overruns_in_row = loop.overruns_in_row;
      if (next != nullptr) next->on_cycle(timing);
    }
    Impl& loop;
    CycleObserver* next;
  };
  Accounting accounting(s, observer);
  PeriodicRunner runner(*s.clock, s.period_ns);
  auto one_period = [&] {
    (void)runner.run_cycle(
        [&s](const CycleTiming& timing) {
          s.last_wake_latency_ns = timing.wake_latency_ns();
          s.stats.wake_latency.add(s.last_wake_latency_ns);
          (void)s.cycle();
        },
        &accounting);
  };
  runner.start();
  while (!stop_requested.load(std::memory_order_acquire)) {
    one_period();
  }
  // Controlled stop: ramp to zero inside the limits, bounded by the worst-case ramp time + 1 s.
  s.internal_stop = true;
  const double ramp_s =
      std::max(s.config.constraint.ball_radius, s.config.limits.forward_speed_mps) /
          s.config.limits.accel_mps2 +
      1.0;
  const auto max_cycles =
      static_cast<std::int64_t>(ramp_s * 1e9 / static_cast<double>(s.period_ns));
  for (std::int64_t i = 0; i < max_cycles; ++i) {
    one_period();
    const ControllerState state = s.sm.state();
    if ((state == ControllerState::idle || state == ControllerState::fault) && is_zero(s.u_prev)) {
      break;
    }
  }
}

ControllerState ControlLoop::state() const { return impl_->sm.state(); }
const LoopStats& ControlLoop::stats() const { return impl_->stats; }
const CycleReport& ControlLoop::last_report() const { return impl_->report; }
std::int64_t ControlLoop::period_ns() const { return impl_->period_ns; }

void ControlLoop::print_stats(std::FILE* out) const {
  const LoopStats& st = impl_->stats;
  std::fprintf(out,
               "tclf loop: %" PRIu64 " cycles, %" PRIu64 " overruns (%" PRIu64
               " periods skipped), final state %s\n",
               st.cycles, st.overruns, st.skipped_periods, to_string(impl_->sm.state()));
  std::fprintf(out,
               "  wake-up latency: mean %.1f us, p50 <= %.0f us, p99 <= %.0f us, p99.9 <= %.0f us, "
               "max %.1f us\n",
               st.wake_latency.mean_ns() / 1e3,
               static_cast<double>(st.wake_latency.quantile_ns(0.5)) / 1e3,
               static_cast<double>(st.wake_latency.quantile_ns(0.99)) / 1e3,
               static_cast<double>(st.wake_latency.quantile_ns(0.999)) / 1e3,
               static_cast<double>(st.wake_latency.max_ns()) / 1e3);
  std::fprintf(out, "  compute: mean %.1f us, p99 <= %.0f us, max %.1f us\n",
               st.compute.mean_ns() / 1e3, static_cast<double>(st.compute.quantile_ns(0.99)) / 1e3,
               static_cast<double>(st.compute.max_ns()) / 1e3);
  std::fprintf(out,
               "  frames: %" PRIu64 " in, %" PRIu64 " out, %" PRIu64 " send failures, %" PRIu64
               " decode errors (%" PRIu64 " wrong CRC), %" PRIu64 " repeated, %" PRIu64
               " wrong sequence\n",
               st.frames_received, st.frames_sent, st.send_failures, st.decode_errors,
               st.e2e_wrong_crc, st.e2e_repeated, st.e2e_wrong_sequence);
  std::fprintf(out,
               "  commands shrunk for quantisation: %" PRIu64 ", odometry jumps rejected: %" PRIu64
               ", telemetry dropped: %" PRIu64 ", enables refused: %" PRIu64 "\n",
               st.commands_shrunk, st.odometry_rejected, st.telemetry_dropped, st.enables_rejected);
}

}  // namespace tclf::firmware
