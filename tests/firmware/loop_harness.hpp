#pragma once
// Test harness for ControlLoop: the in-process virtual CAN bus, the simulated clock, a trivial
// drive stub (perfect wheels, odometry at 100 Hz, status at 50 Hz, fault knobs) and a supervisor
// endpoint. Lock-step: each tick() lets the drive act, runs one cycle, advances one period.
// Every DriveCommand the drive receives is decoded and checked against the configured U and the
// acceleration limits.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <optional>
#include <random>

#include "start_loop.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/odometry.hpp"
#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"
#include "tclf/protocol/protocol.hpp"

namespace tclf::firmware::testing {

constexpr hal::TimeNs kMs = 1'000'000;

// A slow circle on the wheelchair constraint, chair started 0.2 m / 0.1 rad off the reference.
inline FirmwareConfig test_config() {
  FirmwareConfig config;
  config.constraint.model = ConstraintModel::wheelchair;
  config.trajectory.type = TrajectoryType::circle;
  config.trajectory.radius_m = 2.0;
  config.trajectory.angular_rate_radps = 0.25;
  config.trajectory.duration_s = 8.0;
  config.trajectory.initial_pose = {0.2, -1.9, 0.1};
  return config;
}

// test_config() for run-time references: a minute of trajectory to replace or append to, and an
// envelope that accepts without a certificate.
inline FirmwareConfig runtime_config() {
  FirmwareConfig config = test_config();
  config.trajectory.duration_s = 60.0;
  config.envelope.mode = EnvelopeMode::uncertified;
  return config;
}

class DriveStub {
 public:
  DriveStub(hal::VirtualCanEndpoint* endpoint, const FirmwareConfig& config)
      : endpoint_(endpoint), config_(config) {
    auto constraint = make_constraint(config);
    EXPECT_TRUE(constraint.has_value());
    constraint_ = *constraint;
    asymmetric_ = {config.limits.forward_speed_mps, config.limits.reverse_speed_mps,
                   config.limits.yaw_rate_radps};
  }

  // Knobs.
  bool send_odometry = true;
  bool send_status = true;
  bool corrupt_odometry_crc = false;
  bool repeat_odometry_counter = false;
  bool report_fault = false;
  std::int64_t tick_jump = 0;    // added once to the left counter, then cleared
  double extra_yaw_radps = 0.0;  // the chair turns by itself (slip, a push)

  // What the drive saw.
  std::uint64_t commands = 0;
  double max_g = -1e9;  // max G(u) over every received command
  // The limits themselves, from the decoded frames (whatever the configured model):
  double max_g_asymmetric = -1e9;    // asymmetric speed ellipse (23) of [limits]
  double max_wheel_abs_radps = 0.0;  // max |left|, |right| setpoint
  double max_v_mps = 0.0;
  double min_v_mps = 0.0;
  double max_abs_w_radps = 0.0;
  double max_dv_mps = 0.0;  // max |Δv| between consecutive commands
  double max_dw_radps = 0.0;
  bool last_enable = false;
  double last_left_radps = 0.0;
  double last_right_radps = 0.0;
  Vec<2> last_u = Vec<2>::Zero();
  std::uint16_t last_status_fault_bits = 0;  // of the last ControllerStatus seen on the bus

  void step(hal::TimeNs now_ns, hal::TimeNs dt_ns) {
    hal::CanFrame frame;
    while (endpoint_->receive(frame, 0).ok()) {
      if (auto st = protocol::decode_controller_status(frame)) {
        last_status_fault_bits = st->msg.fault_bits;
        continue;
      }
      auto cmd = protocol::decode_drive_command(frame);
      if (!cmd) continue;
      const WheelSpeeds w{cmd->msg.left_wheel_radps, cmd->msg.right_wheel_radps};
      const Vec<2> u = body_velocity_from(geometry_of(config_), w);
      max_g = std::max(max_g, constraint_value(constraint_, Vec<3>::Zero(), u));
      max_g_asymmetric = std::max(max_g_asymmetric, asymmetric_.G(Vec<3>::Zero(), u));
      max_wheel_abs_radps =
          std::max({max_wheel_abs_radps, std::abs(w.left_radps), std::abs(w.right_radps)});
      max_v_mps = std::max(max_v_mps, u(0));
      min_v_mps = std::min(min_v_mps, u(0));
      max_abs_w_radps = std::max(max_abs_w_radps, std::abs(u(1)));
      if (commands > 0) {
        max_dv_mps = std::max(max_dv_mps, std::abs(u(0) - last_u(0)));
        max_dw_radps = std::max(max_dw_radps, std::abs(u(1) - last_u(1)));
      }
      last_u = u;
      ++commands;
      last_enable = cmd->msg.enable;
      last_left_radps = cmd->msg.enable ? w.left_radps : 0.0;
      last_right_radps = cmd->msg.enable ? w.right_radps : 0.0;
    }
    const double dt_s = static_cast<double>(dt_ns) * 1e-9;
    const double extra_wheel =
        extra_yaw_radps * 0.5 * config_.chair.track_m / config_.chair.wheel_radius_m;
    left_rad_ += (last_left_radps - extra_wheel) * dt_s;
    right_rad_ += (last_right_radps + extra_wheel) * dt_s;

    if (send_odometry && now_ns >= next_odometry_ns_) {
      next_odometry_ns_ = now_ns + 10 * kMs;
      protocol::WheelOdometry odom{ticks(left_rad_) + static_cast<std::uint32_t>(tick_jump),
                                   ticks(right_rad_)};
      tick_offset_ += tick_jump;
      tick_jump = 0;
      const std::uint8_t counter =
          repeat_odometry_counter ? odom_counter_.peek() : odom_counter_.next();
      hal::CanFrame f = protocol::encode(odom, counter);
      if (corrupt_odometry_crc) f.data[0] ^= 0x5A;
      (void)endpoint_->send(f);
    }
    if (send_status && now_ns >= next_status_ns_) {
      next_status_ns_ = now_ns + 20 * kMs;
      protocol::DriveStatus status;
      status.state = report_fault ? protocol::DriveState::fault
                                  : (last_enable ? protocol::DriveState::enabled
                                                 : protocol::DriveState::ready);
      status.fault_bits = report_fault ? protocol::drive_fault::overcurrent : 0;
      status.moving = last_left_radps != 0.0 || last_right_radps != 0.0;
      (void)endpoint_->send(protocol::encode(status, status_counter_.next()));
    }
  }

 private:
  std::uint32_t ticks(double angle_rad) const {
    const auto t = static_cast<std::int64_t>(
        std::llround(angle_rad / (2.0 * std::numbers::pi) * config_.chair.encoder_ticks_per_rev));
    return static_cast<std::uint32_t>(t + tick_offset_) & protocol::kTickCounterMask;
  }

  hal::VirtualCanEndpoint* endpoint_;
  FirmwareConfig config_;
  ConstraintVariant constraint_;
  AsymmetricU asymmetric_;
  double left_rad_ = 0.0;
  double right_rad_ = 0.0;
  std::int64_t tick_offset_ = 0;
  hal::TimeNs next_odometry_ns_ = 0;
  hal::TimeNs next_status_ns_ = 0;
  protocol::AliveCounter odom_counter_;
  protocol::AliveCounter status_counter_;
};

// A random 8-byte payload on `can_id` that fails decode (as almost every random payload does:
// the CRC matches 1 in 256; those few are drawn again, so tests are deterministic).
inline hal::CanFrame garbage_frame(std::uint32_t can_id, std::mt19937& rng) {
  hal::CanFrame frame;
  frame.id = can_id;
  frame.dlc = 8;
  do {
    for (auto& byte : frame.data) byte = static_cast<std::uint8_t>(rng() & 0xFFU);
  } while (protocol::decode_any(frame).has_value());
  return frame;
}

class LoopHarness {
 public:
  explicit LoopHarness(const FirmwareConfig& config = test_config(), TelemetrySink* sink = nullptr)
      : config_(config), clock_(1'000 * kMs), bus_(clock_, hal::VirtualCanConfig{}) {
    controller_ep_ = *bus_.attach();
    drive_ep_ = *bus_.attach();
    hal::VirtualCanEndpointConfig status_only;  // the supervisor reads ControllerStatus only
    status_only.filters[0] = {
        protocol::message_info(protocol::MessageKind::controller_status).can_id, 0x7FF, false};
    status_only.filter_count = 1;
    supervisor_ep_ = *bus_.attach(status_only);
    hal::VirtualCanEndpointConfig deaf;  // a second node that only sends (garbage, say)
    deaf.filters[0] = {0x7FF, 0x7FF, false};
    deaf.filter_count = 1;
    intruder_ep_ = *bus_.attach(deaf);
    drive_ = std::make_unique<DriveStub>(drive_ep_, config_);
    auto created = test::start_loop(config_, *controller_ep_, clock_, sink);
    EXPECT_TRUE(created.has_value()) << (created ? "" : created.error().message());
    loop_.emplace(std::move(*created));
  }

  CycleReport tick() {
    const hal::TimeNs period = loop_->period_ns();
    drive_->step(clock_.now_ns(), period);
    const CycleReport report = loop_->cycle();
    clock_.advance_ns(period);
    read_status();
    return report;
  }

  // One cycle, then the clock moves on `periods` periods: the loop overran and the runner
  // dropped the deadlines in between (runner.cpp), while the drive kept moving.
  CycleReport tick_late(int periods) {
    const hal::TimeNs period = loop_->period_ns();
    drive_->step(clock_.now_ns(), period);
    const CycleReport report = loop_->cycle();
    for (int i = 0; i < periods; ++i) {
      clock_.advance_ns(period);
      if (i + 1 < periods) drive_->step(clock_.now_ns(), period);
    }
    read_status();
    return report;
  }

  // Ticks until pred(report) holds or max_ticks pass; returns whether it held.
  template <class Pred>
  bool tick_until(Pred pred, int max_ticks) {
    for (int i = 0; i < max_ticks; ++i) {
      if (pred(tick())) return true;
    }
    return false;
  }

  // Sends a SupervisorCommand as tclf-supervisor does: enable and fault_reset carry the
  // challenge of the last ControllerStatus on the bus (the handshake).
  void supervisor(protocol::SupervisorAction action) {
    read_status();
    supervisor_with_challenge(action, last_status_.challenge);
  }
  // ... with a given challenge (a stale one, to test the refusal).
  void supervisor_with_challenge(protocol::SupervisorAction action, std::uint16_t challenge) {
    supervisor_frame(protocol::encode(protocol::SupervisorCommand{action, 0, challenge},
                                      supervisor_counter_.next()));
  }
  // select_trajectory with any index (only 0 is configured).
  void supervisor_select(std::uint8_t trajectory_index) {
    supervisor_frame(
        protocol::encode(protocol::SupervisorCommand{protocol::SupervisorAction::select_trajectory,
                                                     trajectory_index, 0},
                         supervisor_counter_.next()));
  }
  // A raw frame from the supervisor's node (a replay of a recorded one, say).
  void supervisor_frame(const hal::CanFrame& frame) {
    last_supervisor_frame_ = frame;
    (void)supervisor_ep_->send(frame);
  }
  // The last frame supervisor*() sent, as a recording of the bus would hold it.
  [[nodiscard]] const hal::CanFrame& last_supervisor_frame() const {
    return last_supervisor_frame_;
  }
  // The last ControllerStatus seen on the bus, and how many arrived.
  [[nodiscard]] const protocol::ControllerStatus& last_status() const { return last_status_; }
  [[nodiscard]] std::uint64_t status_count() const { return status_count_; }

  // A frame from another node on the bus; it reaches the controller before the drive's frames
  // of the next tick(), in the same receive batch.
  void inject(const hal::CanFrame& frame) { (void)intruder_ep_->send(frame); }

  // Power up with healthy drive traffic, then enable: returns once TRACKING.
  bool start_tracking() {
    // 120 ms: the E2E hysteresis needs good_to_clear (5) DriveStatus frames at 50 Hz.
    const auto warm_up_ticks = static_cast<int>(120 * kMs / loop_->period_ns());
    for (int i = 0; i < warm_up_ticks; ++i) tick();
    supervisor(protocol::SupervisorAction::enable);
    return tick_until([](const CycleReport& r) { return r.state == ControllerState::tracking; }, 3);
  }

  ControlLoop& loop() { return *loop_; }
  DriveStub& drive() { return *drive_; }
  hal::VirtualCanEndpoint& controller_endpoint() { return *controller_ep_; }
  hal::VirtualCanBus& bus() { return bus_; }  // attach() a listener to see every frame
  hal::SimulatedClock& clock() { return clock_; }
  const FirmwareConfig& config() const { return config_; }

 private:
  FirmwareConfig config_;
  hal::SimulatedClock clock_;
  hal::VirtualCanBus bus_;
  hal::VirtualCanEndpoint* controller_ep_ = nullptr;
  hal::VirtualCanEndpoint* drive_ep_ = nullptr;
  hal::VirtualCanEndpoint* supervisor_ep_ = nullptr;
  hal::VirtualCanEndpoint* intruder_ep_ = nullptr;
  void read_status() {
    hal::CanFrame frame;
    while (supervisor_ep_->receive(frame, 0).ok()) {
      if (auto st = protocol::decode_controller_status(frame)) {
        last_status_ = st->msg;
        ++status_count_;
      }
    }
  }

  std::unique_ptr<DriveStub> drive_;
  protocol::AliveCounter supervisor_counter_;
  hal::CanFrame last_supervisor_frame_{};
  protocol::ControllerStatus last_status_{};
  std::uint64_t status_count_ = 0;
  std::optional<ControlLoop> loop_;
};

// A predicate for LoopHarness::tick_until: the cycle ended in state s.
inline auto state_is(ControllerState s) {
  return [s](const CycleReport& r) { return r.state == s; };
}

}  // namespace tclf::firmware::testing
