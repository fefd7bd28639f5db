#include "tclf/firmware/drive_profile.hpp"

namespace tclf::firmware::drive {

const char* to_string(DriveFault fault) {
  switch (fault) {
    case DriveFault::none:
      return "none";
    case DriveFault::drive_reported:
      return "drive reported a fault";
    case DriveFault::emergency:
      return "EMCY received";
    case DriveFault::heartbeat_timeout:
      return "heartbeat timeout";
    case DriveFault::boot_timeout:
      return "node did not boot";
    case DriveFault::rebooted:
      return "node rebooted while running";
    case DriveFault::sdo_abort:
      return "SDO aborted";
    case DriveFault::sdo_timeout:
      return "SDO timeout";
    case DriveFault::state_timeout:
      return "power state transition timed out";
    case DriveFault::left_operation:
      return "drive left operation enabled";
    case DriveFault::watchdog:
      return "drive watchdog expired";
  }
  return "unknown";
}

const char* to_string(LifecycleState state) {
  switch (state) {
    case LifecycleState::unconfigured:
      return "unconfigured";
    case LifecycleState::configuring:
      return "configuring";
    case LifecycleState::inactive:
      return "inactive";
    case LifecycleState::activating:
      return "activating";
    case LifecycleState::active:
      return "active";
    case LifecycleState::deactivating:
      return "deactivating";
    case LifecycleState::error:
      return "error";
  }
  return "unknown";
}

bool lifecycle_edge_allowed(LifecycleState from, LifecycleState to) {
  using S = LifecycleState;
  if (from == to) return true;
  if (to == S::error) return from != S::unconfigured;  // a fault or the loop's quick stop
  switch (from) {
    case S::unconfigured:
      return to == S::configuring || to == S::inactive;  // inactive: nothing to configure
    case S::configuring:
      return to == S::inactive;
    case S::inactive:
      return to == S::activating || to == S::active;  // active: activation within one write
    case S::activating:
    case S::active:
      return to == S::active || to == S::deactivating || to == S::inactive;
    case S::deactivating:
      return to == S::inactive;
    case S::error:
      // Fault reset: lost drives are configured again; or the quick stop released.
      return to == S::configuring || to == S::inactive || to == S::deactivating;
  }
  return false;
}

StreamHealthRules e2e_stream_rules(const SafetyConfig& safety, hal::TimeNs timeout_ns) {
  return {.timeout_ns = timeout_ns,
          .bad_in_row = static_cast<std::uint8_t>(safety.e2e_max_bad_in_row),
          .window_frames = static_cast<std::uint8_t>(safety.e2e_window_frames),
          .window_bad = static_cast<std::uint8_t>(safety.e2e_window_bad),
          .e2e = true};
}

}  // namespace tclf::firmware::drive
