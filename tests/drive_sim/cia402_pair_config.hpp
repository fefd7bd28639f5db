#pragma once
// The configuration of the drive_sim tests' two CiA 402 drives: nodes 1 (left) and 2 (right,
// mounted mirrored), profile velocity mode in rpm, no gearbox, a 10 ms loop.
#include "tclf/firmware/config.hpp"

namespace tclf::drive_sim_test {

inline firmware::FirmwareConfig cia402_pair_config() {
  firmware::FirmwareConfig config;
  config.drive.profile = firmware::DriveProfileType::cia402;
  config.drive.left_node_id = 1;
  config.drive.right_node_id = 2;
  config.drive.left_sign = 1;
  config.drive.right_sign = -1;
  config.drive.gear_ratio = 1.0;
  config.drive.velocity_unit = firmware::DriveVelocityUnit::rpm;
  config.drive.cia402_mode = firmware::Cia402Mode::profile_velocity;
  config.loop.period_ms = 10;
  return config;
}

}  // namespace tclf::drive_sim_test
