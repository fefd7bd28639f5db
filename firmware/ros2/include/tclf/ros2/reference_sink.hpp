#pragma once
// Where decoded requests go: the firmware's run-time reference interface implements this (a thin
// front end), tests implement it to record. Called on the transport's own thread (never the
// control loop's), one call at a time, after every check of the transport passed; the argument
// lives only for the call. An implementation answers each path with a RequestResult through
// Outbox::post_result (from this thread or any other).
#include "tclf/ros2/messages.hpp"

namespace tclf::ros2 {

class ReferenceSink {
 public:
  virtual ~ReferenceSink() = default;
  // A path, by path.kind: from the timed-path topic (poses[i].t_s from 0, stamps as sent) or
  // from the untimed-path topic (with cruise_mps).
  virtual void on_path(const PathRequest& path) = 0;
  // The newest valid correction of each batch the transport takes, newer than the last one.
  virtual void on_correction(const PoseCorrection& correction) = 0;
};

}  // namespace tclf::ros2
