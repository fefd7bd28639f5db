#include "tclf/firmware/drive/cia402_config_table.hpp"

#include "tclf/firmware/drive/canopen.hpp"
#include "tclf/firmware/drive/cia402_units.hpp"

namespace tclf::firmware::drive::cia402 {

ConfigValues config_values(const FirmwareConfig& config) {
  const DriveConfig& d = config.drive;
  const DriveUnits units(unit_params(d));
  ConfigValues v;
  v.mode = d.cia402_mode;
  v.master_node_id = static_cast<std::uint8_t>(d.master_node_id);
  v.heartbeat_producer_ms = static_cast<std::uint16_t>(d.heartbeat_producer_ms);
  // The fastest wheel acceleration the limiter lets through: a wheel at ±track/2 sees
  // (a ± α track/2) / r. A slower drive ramp would lag the loop's commands; the quick stop
  // (0x6085) is as steep, so the drive's own stop is no longer than the loop's.
  const double wheel_accel_radps2 =
      (config.limits.accel_mps2 + config.limits.yaw_accel_radps2 * config.chair.track_m / 2.0) /
      config.chair.wheel_radius_m;
  v.acceleration = units.acceleration_to_drive(wheel_accel_radps2);
  v.max_motor_speed_rpm = units.speed_limit_to_rpm(config.limits.wheel_speed_radps);
  v.max_velocity = units.speed_limit_to_drive(config.limits.wheel_speed_radps);
  v.rpdo_cob_id_base = static_cast<std::uint32_t>(d.rpdo_cob_id_base);
  v.tpdo_cob_id_base = static_cast<std::uint32_t>(d.tpdo_cob_id_base);
  v.monitoring = monitoring_times(config);
  return v;
}

bool row_applies(const ConfigRow& row, const ConfigValues& values) {
  switch (row.applies) {
    case Applies::always:
      return true;
    case Applies::profile_velocity:
      return values.mode == Cia402Mode::profile_velocity;
    case Applies::cyclic_sync_velocity:
      return values.mode == Cia402Mode::cyclic_sync_velocity;
    case Applies::monitored:
      return values.master_node_id != 0;
  }
  return false;
}

std::uint32_t row_value(const ConfigRow& row, const ConfigValues& v, std::uint8_t node_id) {
  constexpr std::uint32_t kInvalid = canopen::kPdoCobIdInvalid;
  const auto ms = [](std::int32_t value) { return static_cast<std::uint32_t>(value) & 0xFFFF; };
  switch (row.value) {
    case ValueSource::constant:
      return row.constant;
    case ValueSource::mode_of_operation:
      return static_cast<std::uint8_t>(
          v.mode == Cia402Mode::profile_velocity ? kModeProfileVelocity : kModeCyclicSyncVelocity);
    case ValueSource::heartbeat_producer_ms:
      return v.heartbeat_producer_ms;
    case ValueSource::acceleration:
      return v.acceleration;
    case ValueSource::max_motor_speed_rpm:
      return v.max_motor_speed_rpm;
    case ValueSource::max_velocity:
      return v.max_velocity;
    case ValueSource::interpolation_period_ms:
      return static_cast<std::uint32_t>(v.monitoring.sync_period_ms) & 0xFF;
    case ValueSource::consumer_heartbeat:
      // 0x1016:01 UNSIGNED32: bits 23..16 the producer's node ID, 15..0 the time in ms.
      return static_cast<std::uint32_t>(v.master_node_id) << 16 | ms(v.monitoring.consumer_time_ms);
    case ValueSource::rpdo_deadline_ms:
      return ms(v.monitoring.rpdo_deadline_ms);
    case ValueSource::rpdo1_cob_id_invalid:
      return kInvalid | (v.rpdo_cob_id_base + node_id);
    case ValueSource::rpdo1_cob_id:
      return v.rpdo_cob_id_base + node_id;
    case ValueSource::tpdo1_cob_id_invalid:
      return kInvalid | (v.tpdo_cob_id_base + node_id);
    case ValueSource::tpdo1_cob_id:
      return v.tpdo_cob_id_base + node_id;
    case ValueSource::cob_id_read_with_bit31:
      return kInvalid;
  }
  return 0;
}

const char* describe(ValueSource value) {
  switch (value) {
    case ValueSource::constant:
      return "";
    case ValueSource::mode_of_operation:
      return "`cia402_mode`: 3 (`profile_velocity`) or 9 (`cyclic_sync_velocity`)";
    case ValueSource::heartbeat_producer_ms:
      return "`heartbeat_producer_ms`";
    case ValueSource::acceleration:
      return "(accel_mps2 + yaw_accel_radps2 · track_m / 2) / wheel_radius_m in 0x60FF's unit "
             "per s, rounded up";
    case ValueSource::max_motor_speed_rpm:
      return "wheel_speed_radps · gear_ratio · 60 / 2π (motor rpm), rounded down";
    case ValueSource::max_velocity:
      return "wheel_speed_radps in 0x60FF's unit, rounded down";
    case ValueSource::interpolation_period_ms:
      return "the SYNC period S in ms";
    case ValueSource::consumer_heartbeat:
      return "`master_node_id` << 16 \\| C (ms)";
    case ValueSource::rpdo_deadline_ms:
      return "D (ms)";
    case ValueSource::rpdo1_cob_id_invalid:
      return "bit 31 \\| `rpdo_cob_id_base` + node ID";
    case ValueSource::rpdo1_cob_id:
      return "`rpdo_cob_id_base` + node ID";
    case ValueSource::tpdo1_cob_id_invalid:
      return "bit 31 \\| `tpdo_cob_id_base` + node ID";
    case ValueSource::tpdo1_cob_id:
      return "`tpdo_cob_id_base` + node ID";
    case ValueSource::cob_id_read_with_bit31:
      return "read, then written back with bit 31 (unless absent or off already)";
  }
  return "";
}

std::int64_t object_value(const ConfigRow& row, std::uint32_t value) {
  const unsigned bits = 8U * row.size;
  const std::uint32_t masked = bits >= 32 ? value : value & ((1U << bits) - 1U);
  if (!row.is_signed || bits >= 32) {
    return row.is_signed ? static_cast<std::int32_t>(masked) : static_cast<std::int64_t>(masked);
  }
  const std::uint32_t sign = 1U << (bits - 1);
  return static_cast<std::int64_t>(masked ^ sign) - static_cast<std::int64_t>(sign);
}

bool shown_in_hex(const ConfigRow& row) {
  switch (row.value) {
    case ValueSource::constant:
      return row.size >= 4;
    case ValueSource::consumer_heartbeat:
    case ValueSource::rpdo1_cob_id_invalid:
    case ValueSource::rpdo1_cob_id:
    case ValueSource::tpdo1_cob_id_invalid:
    case ValueSource::tpdo1_cob_id:
    case ValueSource::cob_id_read_with_bit31:
      return true;
    default:
      return false;
  }
}

std::size_t build_plan(const ConfigValues& values, std::uint8_t node_id,
                       std::span<PlannedStep> out) {
  std::size_t n = 0;
  for (const ConfigRow& row : kConfigTable) {
    if (!row_applies(row, values) || n == out.size()) continue;
    out[n++] = {&row, row_value(row, values, node_id)};
  }
  return n;
}

}  // namespace tclf::firmware::drive::cia402
