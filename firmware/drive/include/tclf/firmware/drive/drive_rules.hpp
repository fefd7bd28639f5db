#pragma once
// The [drive] rules more than one profile shares; each profile's validate() (drive_profile.hpp)
// applies the ones it needs. The range of each key alone is the schema's (config_schema.cpp).
#include <cstdint>
#include <expected>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"

namespace tclf::firmware::drive {

// left_sign and right_sign: +1 or -1 (the schema allows 0, which would stop a wheel).
std::expected<void, tclf::Error> check_wheel_signs(const DriveConfig& d);

// The node IDs of a servo-drive profile: two different ones, both in min_id..max_id, the range
// of the profile named `profile`.
std::expected<void, tclf::Error> check_node_ids(const DriveConfig& d, std::int32_t min_id,
                                                std::int32_t max_id, const char* profile);

// The heartbeat timeout against the heartbeat producer and loop periods, and the SYNC period
// against the loop period (cia402, odrive).
std::expected<void, tclf::Error> check_drive_periods(const DriveConfig& d, const LoopConfig& loop);

}  // namespace tclf::firmware::drive
