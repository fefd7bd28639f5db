#pragma once
// The four stages of one control cycle, split the way ros2_control splits a hardware interface
// from a controller:
//   read    drain the bus: drive frames to the drive profile, supervisor frames decoded with
//           E2E; a typed, timestamped LoopInputs snapshot.
//   update  odometry, state machine, reference, controller (62) and the rate limiter: a command
//           u = (v, ω) inside U, and what the drives should do.
//   write   wheel kinematics, the drive's quantisation, the check G(x, u_applied) ≤ 0 (shrinking
//           toward 0 if not), the profile's frames.
//   publish ControllerStatus, ReferenceStatus, telemetry frames and the telemetry record.
// read and write are where a drive profile plugs in (drive_profile.hpp); update never sees a
// frame. One Cycle passes through the four; what the write stage found (the command as the
// drives apply it, a shrink, a failed check) goes back to the update stage in after_write(), the
// one writer of the cycle's state and status word. Each stage is built at start-up and never
// allocates afterwards.
#include <array>
#include <cstdint>
#include <expected>
#include <memory>
#include <variant>

#include "tclf/core/controllers/lag_predictor.hpp"
#include "tclf/core/error.hpp"
#include "tclf/core/robots/diff_drive.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/drive/profiles.hpp"
#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/firmware/odometry.hpp"
#include "tclf/firmware/plant.hpp"
#include "tclf/firmware/reference/reference_channel.hpp"
#include "tclf/firmware/state_machine.hpp"
#include "tclf/firmware/telemetry.hpp"
#include "tclf/firmware/version_publisher.hpp"
#include "tclf/hal/can_bus.hpp"
#include "tclf/protocol/protocol.hpp"

namespace tclf::firmware {

// ---------------------------------------------------------------------------------------------
// read

// Supervisor requests received valid this cycle, with the challenge each carried.
struct SupervisorRequests {
  bool enable = false;
  bool disable = false;
  bool estop = false;
  bool fault_reset = false;
  std::uint16_t enable_challenge = 0;
  std::uint16_t fault_reset_challenge = 0;
  // An enable or fault_reset frame arrived, even one dropped below: the challenge moves on.
  bool challenge_used = false;
  bool trajectory_invalid = false;  // a select named a trajectory that is not configured
};

// Everything received, as of now_ns.
struct LoopInputs {
  hal::TimeNs now_ns = 0;
  drive::DriveInputs drive;
  SupervisorRequests supervisor;
  protocol::StreamHealthSnapshot supervisor_stream;
  bool bus_ok = true;  // no receive error, not bus-off, not down
};

// The bus as the write and publish stages see it: counts sends, and remembers a send error
// (interface down) until the cycle reads it.
class BusWriter final : public drive::FrameSink {
 public:
  BusWriter(hal::CanBus& bus, const hal::Clock& clock, LoopStats& stats)
      : bus_(&bus), clock_(&clock), stats_(&stats) {}
  bool send(const hal::CanFrame& frame) override { return try_send(frame) == hal::IoStatus::done; }
  hal::IoStatus try_send(const hal::CanFrame& frame) override;
  hal::TimeNs send_time_ns(hal::TimeNs /*cycle_ns*/) const override { return clock_->now_ns(); }
  // A send failed with an error since the last call.
  bool take_error() {
    const bool error = error_;
    error_ = false;
    return error;
  }

 private:
  hal::CanBus* bus_;
  const hal::Clock* clock_;
  LoopStats* stats_;
  bool error_ = false;
};

class ReadStage {
 public:
  ReadStage(const FirmwareConfig& config, hal::CanBus& bus, LoopStats& stats);

  // Drains at most kMaxFramesPerCycle frames (a babbling node cannot starve the loop).
  // challenge: what the state machine currently asks enable / fault_reset to carry.
  LoopInputs read(hal::TimeNs now_ns, std::uint16_t challenge, drive::DriveProfileVariant& drive);

  static constexpr int kMaxFramesPerCycle = 64;

  // The health rules of the SupervisorCommand stream: [safety]'s bad-frame rules, no timeout.
  static protocol::StreamHealthConfig supervisor_stream_config(const FirmwareConfig& config);
  [[nodiscard]] const protocol::StreamHealth& supervisor_health() const {
    return supervisor_health_;
  }

 private:
  void on_supervisor(const protocol::SupervisorCommand& msg, std::uint8_t counter,
                     hal::TimeNs now_ns, std::uint16_t challenge, SupervisorRequests& out);

  hal::CanBus* bus_;
  LoopStats* stats_;
  protocol::StreamHealth supervisor_health_;
  drive::RxCounters own_{};  // supervisor and foreign frames (the profile counts its own)
};

// ---------------------------------------------------------------------------------------------
// update

// What the update stage decided this cycle.
struct UpdateOutput {
  ControllerState state = ControllerState::idle;  // after the whole cycle (after_write(), below)
  bool entered_tracking = false;
  bool enable_requested = false;  // an enable arrived (for the refused-enable count)
  double t_s = 0.0;               // trajectory time
  Vec<3> x = Vec<3>::Zero();  // pose (map frame with [localization], else odometry), x3 next to x3d
  Reference<3, 2> ref{};
  Vec<3> e = Vec<3>::Zero();  // x − x_d, e3 wrapped into (−π, π]
  double lyapunov_v = 0.0;
  double mu = 0.0;
  Vec<2> u_raw = Vec<2>::Zero();  // the control law's output
  Vec<2> u_cmd = Vec<2>::Zero();  // after the limiter: inside U
  drive::DriveSetpoint drive;     // enable, quick stop, e-stop, fault reset (speeds: write stage)
  drive::DriveFault drive_fault = drive::DriveFault::none;  // as the profile reported it
  std::uint32_t drive_fault_code = 0;
  std::uint8_t drive_fault_node = 0;
  // The state machine after the whole cycle (a failed command check is FAULT): `state` above,
  // reasons (fault_bit) and the challenge the next enable / fault_reset must carry; the status
  // word (status_bit), this cycle's write included. after_write() sets these four.
  std::uint32_t reasons = fault_bit::none;
  std::uint16_t challenge = 0;
  std::uint32_t status = 0;
  ReferenceStatus reference;        // the active reference and the last request's answer
  LocalizationStatus localization;  // corrections accepted and refused ([localization])
};

struct WriteOutput;

// reverse_tracking (kFaultTable): the heading error held beyond [safety] reverse_heading_rad for
// reverse_hold_ms while TRACKING. V (87) is 0 at e3 = π as at e = 0: the law would go on
// tracking the path in reverse.
class ReverseTrackingMonitor {
 public:
  ReverseTrackingMonitor(double heading_rad, hal::TimeNs hold_ns)
      : heading_rad_(heading_rad), hold_ns_(hold_ns) {}

  // One cycle; `tracking`: TRACKING when the cycle began (any other state starts over). True
  // once |e3| has stayed beyond the threshold for hold_ns.
  [[nodiscard]] bool held(bool tracking, hal::TimeNs now_ns, double e3);

 private:
  double heading_rad_;
  hal::TimeNs hold_ns_;
  bool active_ = false;
  hal::TimeNs since_ns_ = 0;
};

class UpdateStage {
 public:
  // The plant's trajectory, U and controller; the odometry's position resolution and sample
  // period are its drive profile's.
  static UpdateStage create(const ValidatedConfig& validated, const Plant& plant,
                            std::uint16_t challenge_seed);

  // loop_faults: the faults the loop itself raises this cycle (Cycle::loop_faults).
  UpdateOutput update(const LoopInputs& in, FaultSet loop_faults);
  // Everything the write stage changes, in the same cycle: the command as the drives apply it
  // becomes u_prev, a failed check is FAULT at once, a shrink shows in the status word. Makes
  // `out` (this cycle's update()) final.
  void after_write(const WriteOutput& sent, UpdateOutput& out);
  void request_stop() { internal_stop_ = true; }

  [[nodiscard]] const StateMachine& state_machine() const { return sm_; }
  [[nodiscard]] const ConstraintVariant& constraint() const { return constraint_; }
  [[nodiscard]] const Vec<2>& u_prev() const { return u_prev_; }
  [[nodiscard]] const DiffDriveOdometry& odometry() const { return odometry_; }
  // The chair's pose in the trajectory frame: the map pose with [localization], else odometry.
  [[nodiscard]] const Pose2d& pose() const { return pose_; }
  // Where ReferenceService hands run-time references in (reference_service.hpp).
  [[nodiscard]] ReferenceChannel& reference_channel() { return *channel_; }
  // Where a localizer hands pose corrections in (correction_channel.hpp); null when
  // [localization] mode = "off".
  [[nodiscard]] CorrectionChannel* correction_channel() {
    return localization_ ? &localization_->channel() : nullptr;
  }

 private:
  UpdateStage(const FirmwareConfig& config, const Plant& plant, const OdometryParams& odometry,
              const StateMachineConfig& sm);

  void integrate_odometry(const drive::DriveInputs& drive);
  [[nodiscard]] double cycle_interval_s(hal::TimeNs now_ns);
  // pose_ from the odometry and the newest correction; the state machine's localization facts.
  void localize(hal::TimeNs now_ns);
  void localization_inputs(StateMachineInputs& m, const UpdateOutput& out);
  [[nodiscard]] double alpha_max_of_active_reference() const;
  [[nodiscard]] StateMachineInputs machine_inputs(const LoopInputs& in) const;
  [[nodiscard]] ControlOutput<2> control(double t_s, const Vec<3>& x,
                                         const Reference<3, 2>& ref) const;
  [[nodiscard]] Vec<2> rate_limited(const Vec<3>& x, const Vec<2>& target) const;
  // The active reference: a run-time one once accepted, else the config's [trajectory].
  [[nodiscard]] Reference<3, 2> reference(double t_s) const;
  void switch_reference(hal::TimeNs now_ns, ControllerState state, bool running);
  void publish_snapshot(const UpdateOutput& out, hal::TimeNs now_ns);
  // The steps of update(), in order (update_stage.cpp).
  [[nodiscard]] double locate(hal::TimeNs now_ns, UpdateOutput& out);
  [[nodiscard]] StateMachineOutput step_machine(const LoopInputs& in, FaultSet loop_faults,
                                                double e3, UpdateOutput& out);
  void start_run(hal::TimeNs now_ns);
  void run_law(bool entered_tracking, UpdateOutput& out);
  void set_cycle_status(const LoopInputs& in, const StateMachineOutput& step,
                        const UpdateOutput& out);
  void select_command(UpdateOutput& out);
  void request_drives(const LoopInputs& in, const StateMachineOutput& step,
                      UpdateOutput& out) const;
  void report_machine(UpdateOutput& out) const;
  void commit(const Vec<2>& u_sent);

  FirmwareConfig config_;
  TrajectoryVariant trajectory_;
  // Run-time references: allocated once here (about 4 x 73 KB), switched by index.
  std::unique_ptr<ReferenceChannel> channel_;
  ReferenceSwitch switch_;
  ConstraintVariant constraint_;
  ControllerVariant controller_;
  DiffDriveOdometry odometry_;
  // [localization]: allocated once here (the odometry history, about 80 KB), null when off.
  std::unique_ptr<LoopLocalization> localization_;
  Pose2d pose_{};
  bool inside_w_ = false;                // TRACKING with V ≤ alpha_max, as of the last cycle
  bool correction_from_inside_ = false;  // the correction under way was accepted inside W
  StateMachine sm_;
  ReverseTrackingMonitor reverse_;
  MotorLagPredictor lag_predictor_;
  double duration_s_;
  double period_s_;  // [loop] period_ms
  // Time since the previous cycle, what the rate limits and the lag predictor step over: after
  // an overrun the runner drops the missed deadlines (runner.cpp), so a cycle can come k
  // periods after the one before; stepping one period then stretched a controlled stop k-fold.
  // Capped at kMaxCycleSteps periods: the drive held the last command that long, and a longer
  // gap (a stall) gets no bigger step than that.
  static constexpr double kMaxCycleSteps = 3.0;
  double cycle_dt_s_;
  hal::TimeNs last_cycle_ns_ = -1;
  hal::TimeNs odometry_fault_ns_;  // no valid odometry this long: FAULT
  hal::TimeNs last_sample_ns_ = 0;
  hal::TimeNs last_first_sample_ns_ = 0;  // WheelAngles::first_stamp_ns of the last sample
  bool odometry_implausible_ = false;
  bool internal_stop_ = false;
  bool arming_ = false;  // TRACKING, waiting for the drives to report ready (t stays 0)
  hal::TimeNs t0_ns_ = 0;
  Vec<2> u_prev_ = Vec<2>::Zero();  // last command sent, as the drive applies it (inside U)
  double accel_prev_mps2_ = 0.0;    // for the optional jerk limit
  double last_mu_ = 0.0;
  std::uint32_t status_ = 0;  // this cycle's status word but the write's (command_shrunk)
};

// ---------------------------------------------------------------------------------------------
// write

struct WriteOutput {
  Vec<2> u_sent = Vec<2>::Zero();  // (v, ω) as the drives apply it
  WheelSpeeds wheels{};            // the same, per wheel
  double constraint_g = 0.0;       // G(x, u_sent) ≤ 0
  bool shrunk = false;             // quantisation pushed u outside U: shrunk toward 0
  bool check_failed = false;       // no shrink helped: neutral sent (FAULT)
};

class WriteStage {
 public:
  explicit WriteStage(const FirmwareConfig& config) : geometry_(geometry_of(config)) {}

  WriteOutput write(const UpdateOutput& cmd, const ConstraintVariant& constraint,
                    hal::TimeNs now_ns, drive::DriveProfileVariant& drive, BusWriter& out) const;

 private:
  DifferentialDriveGeometry geometry_;
};

// ---------------------------------------------------------------------------------------------
// the cycle

// One cycle as it passes read → update → write → publish. Each stage reads what it needs and
// fills only its own part: the loop the first fields, read `in`, update `cmd` (update(), then
// after_write() once the write stage ran), write `sent`. No part changes after the next stage
// has read it.
struct Cycle {
  hal::TimeNs now_ns = 0;
  std::int64_t wake_latency_ns = 0;  // actual − planned wake-up (run(); 0 from cycle())
  // The faults the loop raises itself: overruns (the runner's count of late cycles in a row)
  // and bus_off (a send failed with an error in the previous cycle: FAULT, as a receive error).
  FaultSet loop_faults;
  LoopInputs in;
  UpdateOutput cmd;
  WriteOutput sent;
  bool command_sent = false;    // the write stage's frames went out
  std::int64_t compute_ns = 0;  // from the cycle start to the end of after_write()
};

// overruns (kFaultTable): [safety] overruns_to_fault cycles in a row ended after the next
// deadline.
[[nodiscard]] constexpr bool overruns_fault(std::uint32_t overruns_in_row,
                                            std::int32_t overruns_to_fault) {
  return overruns_to_fault > 0 && overruns_in_row >= static_cast<std::uint32_t>(overruns_to_fault);
}

// ---------------------------------------------------------------------------------------------
// publish

class PublishStage {
 public:
  PublishStage(const FirmwareConfig& config, TelemetrySink* sink, hal::TimeNs first_status_ns);

  // What `cycle` did; counts dropped telemetry records in stats.
  void publish(const Cycle& cycle, LoopStats& stats, BusWriter& out);
  // The telemetry record of `cycle` (what the TelemetrySink gets).
  [[nodiscard]] static TelemetryRecord record_of(const Cycle& cycle);

 private:
  void send_telemetry(const UpdateOutput& cmd, const WriteOutput& sent, BusWriter& out);
  void send_reference_status(hal::TimeNs now_ns, const ReferenceStatus& reference,
                             const LocalizationStatus& localization, BusWriter& out);

  TelemetrySink* sink_;
  hal::TimeNs status_period_ns_;
  hal::TimeNs next_status_ns_;
  std::uint64_t telemetry_divider_;
  std::uint16_t published_challenge_ = 0;  // in the last ControllerStatus sent
  protocol::AliveCounter status_counter_{};
  protocol::AliveCounter error_counter_{};
  protocol::AliveCounter lyapunov_counter_{};
  // ReferenceStatus: the pages still to send (bit k = page k), at most one per cycle, and what
  // the last page sent of each kind said (a change sends its page at once).
  hal::TimeNs next_reference_ns_;
  unsigned reference_pending_ = 0;
  protocol::ReferenceReport published_reference_{};
  std::uint32_t published_refusal_sequence_ = 0;
  protocol::AliveCounter reference_counter_{};
  VersionPublisher version_;
};

}  // namespace tclf::firmware
