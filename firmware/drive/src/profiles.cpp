#include "tclf/firmware/drive/profiles.hpp"

#include <array>

#include "tclf/protocol/messages.hpp"

namespace tclf::firmware::drive {

namespace {

// The controller's own messages, on the bus in every profile (messages.hpp, "The ID plan").
constexpr std::array<protocol::MessageKind, 7> kSharedKinds{
    protocol::MessageKind::supervisor_command, protocol::MessageKind::controller_status,
    protocol::MessageKind::telemetry_error,    protocol::MessageKind::telemetry_lyapunov,
    protocol::MessageKind::sim_ground_truth,   protocol::MessageKind::firmware_version,
    protocol::MessageKind::reference_status};

// Whether `id` is one the profile's drives use: CANopen COB-IDs of the two nodes (CiA 301
// predefined connection set and the configured PDOs), or an ODrive node's 32 command IDs.
bool used_by_drives(const FirmwareConfig& config, std::uint32_t id) {
  const DriveConfig& d = config.drive;
  for (const std::int32_t node_id : {d.left_node_id, d.right_node_id}) {
    const auto node = static_cast<std::uint32_t>(node_id);
    switch (d.profile) {
      case DriveProfileType::tclf:
        return false;
      case DriveProfileType::cia402:
        for (const std::uint32_t cob_id :
             {0x000U, 0x080U, 0x080U + node, static_cast<std::uint32_t>(d.tpdo_cob_id_base) + node,
              static_cast<std::uint32_t>(d.rpdo_cob_id_base) + node, 0x580U + node, 0x600U + node,
              0x700U + node}) {
          if (id == cob_id) return true;
        }
        break;
      case DriveProfileType::odrive:
        if ((id >> 5U) == node) return true;  // CANSimple: node_id << 5 | cmd_id
        break;
    }
  }
  return false;
}

}  // namespace

std::expected<void, tclf::Error> check_id_plan(const FirmwareConfig& config) {
  for (const protocol::MessageKind kind : kSharedKinds) {
    const protocol::MessageInfo& info = protocol::message_info(kind);
    if (used_by_drives(config, info.can_id)) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "CAN ID 0x%03X of %s is also used by a drive with drive.profile = \"%s\", "
          "drive.left_node_id = %d, drive.right_node_id = %d: choose other node IDs (or PDO "
          "COB-ID bases)",
          static_cast<unsigned>(info.can_id), info.name, to_string(config.drive.profile),
          config.drive.left_node_id, config.drive.right_node_id));
    }
  }
  // The firmware's own heartbeat (CiA 301 §7.2.8.3.2, 0x700 + master_node_id): one producer per
  // COB-ID, so no drive may use it.
  const DriveConfig& d = config.drive;
  const auto heartbeat = 0x700U + static_cast<std::uint32_t>(d.master_node_id);
  if (d.profile == DriveProfileType::cia402 && d.master_node_id != 0 &&
      used_by_drives(config, heartbeat)) {
    return std::unexpected(Error::make(
        ErrorCode::invalid_argument,
        "drive.master_node_id = %d: the firmware's heartbeat 0x%03X is also used by a drive "
        "(drive.left_node_id = %d, drive.right_node_id = %d): choose an ID no drive has",
        d.master_node_id, static_cast<unsigned>(heartbeat), d.left_node_id, d.right_node_id));
  }
  return {};
}

std::expected<DriveProfileVariant, tclf::Error> make_drive_profile(const FirmwareConfig& config) {
  if (auto plan = check_id_plan(config); !plan) return std::unexpected(plan.error());
  switch (config.drive.profile) {
    case DriveProfileType::tclf:
      return DriveProfileVariant{std::in_place_type<TclfProfile>, config};
    case DriveProfileType::odrive:
      return DriveProfileVariant{std::in_place_type<OdriveProfile>, config};
    case DriveProfileType::cia402:
      return DriveProfileVariant{std::in_place_type<Cia402Profile>, config};
  }
  return std::unexpected(Error::make(ErrorCode::invalid_argument, "drive.profile %d is unknown",
                                     static_cast<int>(config.drive.profile)));
}

std::size_t receive_ids(const FirmwareConfig& config, std::span<std::uint32_t> out) {
  const auto profile = make_drive_profile(config);
  if (!profile) return 0;
  return std::visit([&](const DriveProfile auto& p) { return p.receive_ids(out); }, *profile);
}

void print_notes(const DriveProfileVariant& profile, std::FILE* out) {
  std::visit([out](const DriveProfile auto& p) { p.print_notes(out); }, profile);
}

}  // namespace tclf::firmware::drive
