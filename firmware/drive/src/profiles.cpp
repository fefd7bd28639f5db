#include "tclf/firmware/drive/profiles.hpp"

#include <algorithm>
#include <array>

#include "tclf/protocol/messages.hpp"

namespace tclf::firmware::drive {

// kDriveProfileNames names the alternatives by index.
static_assert(
    std::is_same_v<std::variant_alternative_t<static_cast<std::size_t>(DriveProfileType::cia402),
                                              DriveProfileVariant>,
                   Cia402Profile>);
static_assert(
    std::is_same_v<std::variant_alternative_t<static_cast<std::size_t>(DriveProfileType::odrive),
                                              DriveProfileVariant>,
                   OdriveProfile>);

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

// The profile P, made from its own parameters (the only reading of the config it gets).
template <DriveProfile P>
DriveProfileVariant make_profile(const FirmwareConfig& config) {
  return DriveProfileVariant{std::in_place_type<P>, P::params_from(config)};
}

}  // namespace

std::expected<void, tclf::Error> validate_profile(const FirmwareConfig& config) {
  switch (config.drive.profile) {
    case DriveProfileType::tclf:
      return TclfProfile::validate(config);
    case DriveProfileType::odrive:
      return OdriveProfile::validate(config);
    case DriveProfileType::cia402:
      return Cia402Profile::validate(config);
  }
  return std::unexpected(Error::make(ErrorCode::invalid_argument, "drive.profile %d is unknown",
                                     static_cast<int>(config.drive.profile)));
}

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
  switch (config.drive.profile) {
    case DriveProfileType::tclf:
      return make_profile<TclfProfile>(config);
    case DriveProfileType::odrive:
      return make_profile<OdriveProfile>(config);
    case DriveProfileType::cia402:
      return make_profile<Cia402Profile>(config);
  }
  return std::unexpected(Error::make(ErrorCode::invalid_argument, "drive.profile %d is unknown",
                                     static_cast<int>(config.drive.profile)));
}

std::expected<std::size_t, tclf::Error> receive_ids(const DriveProfileVariant& profile,
                                                    std::span<std::uint32_t> out) {
  std::array<std::uint32_t, kMaxReceiveIds> all{};
  const std::size_t n =
      std::visit([&](const DriveProfile auto& p) { return p.receive_ids(all); }, profile);
  if (n >= all.size() || n > out.size()) {
    return std::unexpected(Error::make(
        ErrorCode::invalid_argument,
        "drive.profile = \"%s\" receives %s%zu CAN IDs, but the bus's acceptance filter table "
        "has room for %zu of them: the controller would miss the drives' frames: enlarge the "
        "table (kMaxBusFilters, tclf/firmware/plant.hpp)",
        kDriveProfileNames[profile.index()], n >= all.size() ? "at least " : "", n, out.size()));
  }
  std::copy_n(all.begin(), n, out.begin());
  return n;
}

void print_notes(const DriveProfileVariant& profile, std::FILE* out) {
  std::visit([out](const DriveProfile auto& p) { p.print_notes(out); }, profile);
}

}  // namespace tclf::firmware::drive
