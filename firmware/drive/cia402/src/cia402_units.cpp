#include "tclf/firmware/drive/cia402_units.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace tclf::firmware::drive::cia402 {

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::uint32_t floor_to_u32(double value) {
  if (!(value >= 0.0)) return 0;  // also NaN
  if (value >= std::numeric_limits<std::uint32_t>::max()) {
    return std::numeric_limits<std::uint32_t>::max();
  }
  return static_cast<std::uint32_t>(std::floor(value));
}
}  // namespace

UnitParams unit_params(const DriveConfig& drive) {
  return {.gear_ratio = drive.gear_ratio,
          .encoder_increments_per_rev = drive.encoder_increments_per_rev,
          .velocity_unit = drive.velocity_unit};
}

DriveUnits::DriveUnits(const UnitParams& units)
    : drive_per_wheel_radps_(units.velocity_unit == DriveVelocityUnit::rpm
                                 ? units.gear_ratio * 60.0 / kTwoPi
                                 : units.gear_ratio * units.encoder_increments_per_rev / kTwoPi),
      rpm_per_wheel_radps_(units.gear_ratio * 60.0 / kTwoPi),
      wheel_rad_per_increment_(kTwoPi / (units.encoder_increments_per_rev * units.gear_ratio)) {}

std::int32_t DriveUnits::velocity_to_drive(double wheel_radps, std::int32_t sign) const {
  if (!std::isfinite(wheel_radps)) return 0;
  const double value = std::round(sign * wheel_radps * drive_per_wheel_radps_);
  constexpr double kMax = std::numeric_limits<std::int32_t>::max();
  constexpr double kMin = std::numeric_limits<std::int32_t>::min();
  if (value >= kMax) return std::numeric_limits<std::int32_t>::max();
  if (value <= kMin) return std::numeric_limits<std::int32_t>::min();
  return static_cast<std::int32_t>(value);
}

double DriveUnits::velocity_to_wheel(std::int32_t drive_velocity, std::int32_t sign) const {
  return sign * static_cast<double>(drive_velocity) / drive_per_wheel_radps_;
}

std::uint32_t DriveUnits::acceleration_to_drive(double wheel_radps2) const {
  const double value = std::ceil(std::abs(wheel_radps2) * drive_per_wheel_radps_);
  if (!(value >= 1.0)) return 1;  // also NaN
  if (value >= std::numeric_limits<std::uint32_t>::max()) {
    return std::numeric_limits<std::uint32_t>::max();
  }
  return static_cast<std::uint32_t>(value);
}

std::uint32_t DriveUnits::speed_limit_to_drive(double wheel_radps) const {
  return floor_to_u32(wheel_radps * drive_per_wheel_radps_);
}

std::uint32_t DriveUnits::speed_limit_to_rpm(double wheel_radps) const {
  return floor_to_u32(wheel_radps * rpm_per_wheel_radps_);
}

double DriveUnits::position_to_wheel(std::int64_t increments, std::int32_t sign) const {
  return sign * static_cast<double>(increments) * wheel_rad_per_increment_;
}

}  // namespace tclf::firmware::drive::cia402
