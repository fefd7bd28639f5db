// write: u = (v, ω) → the drives. Wheel kinematics (core/robots/diff_drive.hpp), the drive's own
// quantisation (the profile's as_applied), the check G(x, u_applied) ≤ 0 on what the drive will
// actually run, then the profile's frames.
#include <array>

#include "tclf/firmware/loop_stages.hpp"

namespace tclf::firmware {

WriteOutput WriteStage::write(const UpdateOutput& cmd, const ConstraintVariant& constraint,
                              hal::TimeNs now_ns, drive::DriveProfileVariant& drive,
                              BusWriter& out) const {
  // Shrink toward 0 until what the drive applies is in U (0 is interior: H2).
  static constexpr std::array<double, 8> kShrink = {1.0,  0.9995, 0.999, 0.995,
                                                    0.99, 0.95,   0.5,   0.0};
  WriteOutput w;  // constraint_g: set by the first pass of the loop below
  drive::DriveSetpoint setpoint = cmd.drive;
  bool inside = false;
  for (std::size_t i = 0; i < kShrink.size(); ++i) {
    const WheelSpeeds wheels = wheel_speeds_from(geometry_, Vec<2>(kShrink[i] * cmd.u_cmd));
    const std::array<double, drive::kWheelCount> applied = std::visit(
        [&](const auto& p) {
          return p.as_applied({wheels.left_radps, wheels.right_radps});
        },
        drive);
    w.wheels = {applied[drive::kLeft], applied[drive::kRight]};
    w.u_sent = body_velocity_from(geometry_, w.wheels);
    w.constraint_g = constraint_value(constraint, cmd.x, w.u_sent);
    setpoint.wheel_radps = applied;
    if (w.constraint_g <= 0.0) {
      w.shrunk = i > 0;
      inside = true;
      break;
    }
  }
  if (!inside) {
    // Cannot happen with 0 interior (H2); keep the promise anyway: neutral and FAULT.
    w.check_failed = true;
    setpoint.wheel_radps = {};
    setpoint.enable = false;
    setpoint.quick_stop = true;
    w.u_sent = Vec<2>::Zero();
    w.wheels = {};
    w.constraint_g = constraint_value(constraint, cmd.x, w.u_sent);
  }
  // The profile's lifecycle follows the setpoint (enable: activate, none: deactivate, quick
  // stop: error, fault reset), then this cycle's frames for the state it is in.
  std::visit(
      [&](drive::DriveProfile auto& p) {
        drive::drive_lifecycle(p, setpoint, now_ns);
        p.write_cycle(setpoint.wheel_radps, now_ns, out);
      },
      drive);
  return w;
}

}  // namespace tclf::firmware
