#pragma once
// Unit conversions of the cia402 profile between the wheel (rad, rad/s, at the wheel, in the
// chair's frame) and a CiA 402 drive's integer units ([drive] velocity_unit, gear_ratio,
// encoder_increments_per_rev, left_sign/right_sign).
//   0x60FF target velocity / 0x606C velocity actual (INTEGER32):
//     rpm of the motor:  wheel_radps * gear_ratio * 60 / 2π
//     increments/s:      wheel_radps * gear_ratio * encoder_increments_per_rev / 2π
//   0x6083 / 0x6084 / 0x6085 profile acceleration / deceleration / quick stop deceleration
//     (UNSIGNED32): the same unit per second
//   0x607F max profile velocity (UNSIGNED32): 0x60FF's unit; 0x6080 max motor speed
//     (UNSIGNED32): motor rpm (CiA 402-2 gives it in rpm whatever the velocity unit)
//   0x6064 position actual (INTEGER32 increments of the motor, wraps): unwrapped by the profile,
//     wheel_rad = increments * 2π / (encoder_increments_per_rev * gear_ratio)
#include <cstdint>

#include "tclf/firmware/config.hpp"

namespace tclf::firmware::drive::cia402 {

// The [drive] values the conversions read.
struct UnitParams {
  double gear_ratio = 1.0;                                   // motor turns per wheel turn
  std::int32_t encoder_increments_per_rev = 0;               // 0x6064 increments per motor turn
  DriveVelocityUnit velocity_unit = DriveVelocityUnit::rpm;  // of 0x60FF / 0x606C
};
UnitParams unit_params(const DriveConfig& drive);

class DriveUnits {
 public:
  explicit DriveUnits(const UnitParams& units);

  // Wheel speed (rad/s, chair frame) to 0x60FF, rounded to nearest, saturated to INTEGER32;
  // a non-finite speed becomes 0. sign = the wheel's left_sign / right_sign.
  [[nodiscard]] std::int32_t velocity_to_drive(double wheel_radps, std::int32_t sign) const;
  [[nodiscard]] double velocity_to_wheel(std::int32_t drive_velocity, std::int32_t sign) const;
  // Wheel acceleration (rad/s²) to 0x6083/0x6084, rounded up to at least 1 (0 is not allowed).
  [[nodiscard]] std::uint32_t acceleration_to_drive(double wheel_radps2) const;
  // Speed limits (rad/s at the wheel) to 0x607F (0x60FF's unit) and 0x6080 (motor rpm), rounded
  // down: the drive's limit never exceeds the chair's (0 for a non-finite or negative limit).
  [[nodiscard]] std::uint32_t speed_limit_to_drive(double wheel_radps) const;
  [[nodiscard]] std::uint32_t speed_limit_to_rpm(double wheel_radps) const;
  // Unwrapped position actual (increments, drive's sign) to the wheel angle (rad, chair frame).
  [[nodiscard]] double position_to_wheel(std::int64_t increments, std::int32_t sign) const;

  [[nodiscard]] double drive_per_wheel_radps() const { return drive_per_wheel_radps_; }
  [[nodiscard]] double wheel_rad_per_increment() const { return wheel_rad_per_increment_; }

 private:
  double drive_per_wheel_radps_;  // drive velocity units per wheel rad/s
  double rpm_per_wheel_radps_;    // motor rpm per wheel rad/s
  double wheel_rad_per_increment_;
};

}  // namespace tclf::firmware::drive::cia402
