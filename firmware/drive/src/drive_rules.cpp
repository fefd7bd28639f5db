#include "tclf/firmware/drive/drive_rules.hpp"

#include <algorithm>

namespace tclf::firmware::drive {

namespace {
using Unexpected = std::unexpected<tclf::Error>;
}  // namespace

std::expected<void, tclf::Error> check_wheel_signs(const DriveConfig& d) {
  if (d.left_sign == 0 || d.right_sign == 0) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.left_sign = %d, drive.right_sign = %d: each must be +1 "
                                  "or -1",
                                  d.left_sign, d.right_sign));
  }
  return {};
}

std::expected<void, tclf::Error> check_node_ids(const DriveConfig& d, std::int32_t min_id,
                                                std::int32_t max_id, const char* profile) {
  if (d.left_node_id == d.right_node_id) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.left_node_id = drive.right_node_id = %d: the two drives "
                                  "need different node IDs",
                                  d.left_node_id));
  }
  for (const std::int32_t id : {d.left_node_id, d.right_node_id}) {
    if (id < min_id || id > max_id) {
      return Unexpected(Error::make(ErrorCode::invalid_argument,
                                    "drive node ID %d is outside %d..%d for drive.profile = "
                                    "\"%s\"",
                                    id, min_id, max_id, profile));
    }
  }
  return {};
}

std::expected<void, tclf::Error> check_drive_periods(const DriveConfig& d, const LoopConfig& loop) {
  if (d.heartbeat_timeout_ms < 2 * std::max(d.heartbeat_producer_ms, loop.period_ms)) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.heartbeat_timeout_ms = %d must be at least twice "
                                  "drive.heartbeat_producer_ms = %d and loop.period_ms = %d",
                                  d.heartbeat_timeout_ms, d.heartbeat_producer_ms, loop.period_ms));
  }
  if (d.sync_period_ms != 0 && d.sync_period_ms < loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "drive.sync_period_ms = %d is shorter than loop.period_ms = %d",
                                  d.sync_period_ms, loop.period_ms));
  }
  return {};
}

}  // namespace tclf::firmware::drive
