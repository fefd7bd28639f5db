#pragma once
// Result of one I/O operation: done / would-block / error (ArduPilot's three-way CAN result),
// with the errno and a message that says what to check. Never thrown, never allocated.
#include <cstdint>

namespace tclf::hal {

enum class IoStatus : std::uint8_t {
  done,         // the operation completed
  would_block,  // nothing to read, or no room to write: try again next cycle
  error,        // see errno_value and message
};

struct [[nodiscard]] IoResult {
  IoStatus status = IoStatus::done;
  int errno_value = 0;            // errno of the failing call, 0 when not from the OS
  const char* message = "ok";     // static string: what failed and what to check

  [[nodiscard]] constexpr bool ok() const { return status == IoStatus::done; }

  static constexpr IoResult success() { return {}; }
  static constexpr IoResult would_block() { return {IoStatus::would_block, 0, "would block"}; }
  static constexpr IoResult failure(int err, const char* what) {
    return {IoStatus::error, err, what};
  }
};

}  // namespace tclf::hal
