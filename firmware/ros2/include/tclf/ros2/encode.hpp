#pragma once
// The outgoing messages, from the plain structs of messages.hpp into the C types idlc generates
// from firmware/ros2/idl (so that Cyclone DDS's own serializer writes them). Each message object
// owns every string and sequence element its C struct points to (fixed storage, no heap), so it
// may be written as long as it lives and is not encoded again.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "diagnostic_msgs/msg/DiagnosticArray.h"
#include "nav_msgs/msg/Odometry.h"
#include "tclf/ros2/messages.hpp"
#include "tclf_msgs/msg/TrajectoryRequestResult.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace tclf::ros2 {

struct OdometryMessage {
  nav_msgs_msg_dds__Odometry_ msg{};
  Name frame{};
  Name child_frame{};
};

// pose.pose = (x, y, 0) with the yaw quaternion; twist = (v, 0, 0), (0, 0, ω) in base_frame;
// covariance diagonals from the variances (x, y, z, roll, pitch, yaw order; z, roll, pitch 0).
void encode_odometry(const OdometrySample& sample, std::string_view odom_frame,
                     std::string_view base_frame, OdometryMessage& out);

// One TransformStamped odom_frame → base_frame.
struct TfMessage {
  tf2_msgs_msg_dds__TFMessage_ msg{};
  geometry_msgs_msg_dds__TransformStamped_ transform{};
  Name frame{};
  Name child_frame{};
};
void encode_odom_tf(const OdometrySample& sample, std::string_view odom_frame,
                    std::string_view base_frame, TfMessage& out);

struct ResultMessage {
  tclf_msgs_msg_dds__TrajectoryRequestResult_ msg{};
  Name frame{};
  Name reason{};
  Text message{};
};
void encode_result(const RequestResult& result, std::string_view map_frame, ResultMessage& out);

// A DiagnosticArray built status by status, its strings kept in an arena of fixed size (a string
// that no longer fits is cut, never dropped, so every key keeps a value).
inline constexpr std::size_t kMaxDiagnosticStatuses = 8;
inline constexpr std::size_t kMaxDiagnosticValues = 24;  // per status
inline constexpr std::size_t kDiagnosticArenaBytes = 16384;

class DiagnosticsMessage {
 public:
  void begin(RosTime stamp);
  // False (and nothing added) when kMaxDiagnosticStatuses are there already.
  bool add_status(DiagLevel level, std::string_view name, std::string_view message,
                  std::string_view hardware_id);
  // To the last status; false when it has kMaxDiagnosticValues already (or there is none).
  bool add_value(std::string_view key, std::string_view value);
  [[gnu::format(printf, 3, 4)]] bool add_valuef(std::string_view key, const char* format, ...);
  [[nodiscard]] const diagnostic_msgs_msg_dds__DiagnosticArray_& msg() const { return msg_; }

 private:
  char* store(std::string_view text);

  diagnostic_msgs_msg_dds__DiagnosticArray_ msg_{};
  std::array<diagnostic_msgs_msg_dds__DiagnosticStatus_, kMaxDiagnosticStatuses> statuses_{};
  std::array<std::array<diagnostic_msgs_msg_dds__KeyValue_, kMaxDiagnosticValues>,
             kMaxDiagnosticStatuses>
      values_{};
  std::array<char, kDiagnosticArenaBytes> arena_{};
  std::size_t used_ = 0;
};

// The statuses of a controller report (docs/ros2.md, "Diagnostics"); stale marks them all
// STALE (no report from the loop lately). node: ros2.node_name, for the status names.
void encode_controller_diagnostics(const ControllerDiagnostics& report, bool stale,
                                   std::string_view node, DiagnosticsMessage& out);

}  // namespace tclf::ros2
