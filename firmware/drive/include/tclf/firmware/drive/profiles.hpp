#pragma once
// Every drive profile, chosen at start-up by [drive] profile (no heap, no RTTI).
#include <cstdint>
#include <cstdio>
#include <expected>
#include <span>
#include <variant>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/drive/cia402_profile.hpp"
#include "tclf/firmware/drive/odrive_profile.hpp"
#include "tclf/firmware/drive/tclf_profile.hpp"

namespace tclf::firmware::drive {

using DriveProfileVariant = std::variant<TclfProfile, Cia402Profile, OdriveProfile>;

// Every alternative is called through the seam only (drive_profile.hpp).
template <class V>
inline constexpr bool kEveryDriveProfile = false;
template <class... P>
inline constexpr bool kEveryDriveProfile<std::variant<P...>> = (DriveProfile<P> && ...);
static_assert(kEveryDriveProfile<DriveProfileVariant>);

// The [drive] rules of the configured profile (P::validate of drive_profile.hpp); part of
// validate() (validated_config.hpp), after validate_config's.
std::expected<void, tclf::Error> validate_profile(const FirmwareConfig& config);
// Refuses a config whose drives would use a CAN ID of the controller's own messages
// (messages.hpp, "The ID plan"); part of validate(), after validate_profile.
std::expected<void, tclf::Error> check_id_plan(const FirmwareConfig& config);
// The configured profile. The config must have passed validate() (build() in plant.hpp calls
// this with the ValidatedConfig's): the profiles rely on its rules and the ID plan.
std::expected<DriveProfileVariant, tclf::Error> make_drive_profile(const FirmwareConfig& config);

// The most CAN IDs a profile may receive (cia402 and odrive have 8).
inline constexpr std::size_t kMaxReceiveIds = 32;

// The CAN IDs the profile receives, for the bus's acceptance filters (start-up only): how many
// it wrote into out, or an error when they do not all fit.
std::expected<std::size_t, tclf::Error> receive_ids(const DriveProfileVariant& profile,
                                                    std::span<std::uint32_t> out);

// What the profile saw that the log should tell and that is no fault (ODrive: start-up watchdog
// expiries cleared, the axes' firmware versions, why an axis was refused), one line each; nothing
// for a profile with nothing to tell. Formats: start-up and exit only, never in the cycle.
void print_notes(const DriveProfileVariant& profile, std::FILE* out);

}  // namespace tclf::firmware::drive
