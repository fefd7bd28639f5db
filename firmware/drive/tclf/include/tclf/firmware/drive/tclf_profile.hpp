#pragma once
// The native drive profile: the drive speaks tclf's own message set (messages.hpp, tclf.dbc).
// Read: WheelOdometry (24-bit wrapped tick counters, 100 Hz) and DriveStatus (50 Hz), each one
// stream with its own E2E health (protocol::StreamHealth). Write: one DriveCommand per cycle
// (per-wheel rad/s at 0.001 rad/s, enable = follow the setpoints).
// Lifecycle: nothing to configure (configure: inactive at once); the drive follows a DriveCommand
// with enable in the frame that asks for it, so activate and deactivate finish within one write
// (active: DriveCommand.enable, inactive and error: DriveCommand neutral). It latches no fault of
// its own: the drive's fault comes through DriveStatus (DriveInputs::fault).
#include <array>
#include <cstdint>
#include <cstdio>
#include <expected>
#include <span>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/drive_profile.hpp"
#include "tclf/protocol/protocol.hpp"

namespace tclf::firmware::drive {

// protocol::StreamHealth's config for an E2E stream with these rules (e2e_stream_rules).
[[nodiscard]] protocol::StreamHealthConfig stream_health_config(const StreamHealthRules& rules);

// What the native profile reads from the config, taken once at start-up (params_from).
struct TclfProfileParams {
  std::int32_t encoder_ticks_per_rev = 0;  // [chair]: one WheelOdometry tick
  // WheelOdometry within timeouts.odometry_ms, DriveStatus within drive_status_ms; [safety] E2E.
  DriveStreamHealth streams;
};

class TclfProfile {
 public:
  using Params = TclfProfileParams;
  // [drive] for the native profile: the wheel signs +1 or -1 (it has no node IDs).
  [[nodiscard]] static std::expected<void, tclf::Error> validate(const FirmwareConfig& config);
  [[nodiscard]] static Params params_from(const FirmwareConfig& config);
  explicit TclfProfile(const Params& params);

  // Lifecycle (drive_profile.hpp).
  [[nodiscard]] LifecycleState state() const { return state_; }
  void on_configure(hal::TimeNs /*now_ns*/) { state_ = LifecycleState::inactive; }
  void on_activate(hal::TimeNs /*now_ns*/) { state_ = LifecycleState::active; }
  void on_deactivate(hal::TimeNs /*now_ns*/) { state_ = LifecycleState::inactive; }
  void on_error(hal::TimeNs /*now_ns*/, bool /*estop*/) { state_ = LifecycleState::error; }
  void on_fault_reset(hal::TimeNs /*now_ns*/) {}  // the native drive clears its own faults

  bool on_frame(const hal::CanFrame& frame, hal::TimeNs now_ns);
  // ready: active, or inactive (the activation finishes within the write that asks for it).
  DriveInputs poll(hal::TimeNs now_ns);
  [[nodiscard]] std::array<double, kWheelCount> as_applied(
      const std::array<double, kWheelCount>& wheel_radps) const;
  void write_cycle(const std::array<double, kWheelCount>& wheel_radps, hal::TimeNs now_ns,
                   FrameSink& out);
  std::size_t receive_ids(std::span<std::uint32_t> out) const;
  [[nodiscard]] const RxCounters& rx_counters() const { return counters_; }
  void print_notes(std::FILE* /*out*/) const {}  // nothing to tell
  // The WheelOdometry period (messages.hpp).
  [[nodiscard]] hal::TimeNs position_sample_period_ns() const;
  [[nodiscard]] double position_resolution_rad() const { return rad_per_tick_; }  // one tick
  // WheelOdometry within timeouts.odometry_ms, DriveStatus within drive_status_ms; [safety] E2E.
  [[nodiscard]] const DriveStreamHealth& stream_health() const { return streams_; }

 private:
  void on_odometry(const protocol::WheelOdometry& msg, std::uint8_t counter, hal::TimeNs rx_ns,
                   hal::TimeNs now_ns);
  void count(protocol::E2EStatus status);

  LifecycleState state_ = LifecycleState::unconfigured;
  double rad_per_tick_;
  DriveStreamHealth streams_;
  protocol::StreamHealth odometry_health_;
  protocol::StreamHealth status_health_;
  protocol::AliveCounter command_counter_{};
  protocol::DriveStatus status_{};
  // Unwrapped wheel angles: the counters wrap at 2^24, the angles run on.
  bool have_ticks_ = false;
  std::array<std::uint32_t, kWheelCount> last_ticks_{};
  std::array<double, kWheelCount> angle_rad_{};
  DriveInputs pending_{};
  RxCounters counters_{};
};

static_assert(DriveProfile<TclfProfile>);

}  // namespace tclf::firmware::drive
