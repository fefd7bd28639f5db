#pragma once
// The ROS 2 transport's ReferenceSink: what arrives over DDS goes to the firmware's one run-time
// interface, the same ReferenceService and CorrectionService the SIL's scripted client calls
// (reference_service.hpp, correction_channel.hpp). Runs on the participant's thread; nothing
// here allocates after construction.
//
//   timed path    -> ReferenceRequest kind timed (t from the pose stamps)
//   untimed path  -> ReferenceRequest kind path at ros2.cruise_speed_mps
//                    start mode replace from the path topics, append from their _append ones
//   empty path    -> ReferenceRequest kind cancel, start mode cancel (on any path topic)
//   correction    -> PoseCorrection (the chair's map pose, stamped on the loop clock)
//
// Each path is answered through Outbox::post_result: accepted with its trajectory id, or refused
// with the ReferenceReason's value and name and the service's message. A request can only
// replace or follow a reference inside the envelope E that the service checks; nothing here
// touches the state machine, enables the chair or changes a limit (safety stays on CAN).
//
// A map -> odom transform from tf becomes the chair's map pose at the newest odometry the loop
// handed over (LoopOdometry): map pose = (map -> odom) o odom(t), stamped t, which the loop's
// corrector turns back into exactly that map -> odom.
#include <atomic>
#include <cstdint>

#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/firmware/reference/reference_service.hpp"
#include "tclf/ros2/outbox.hpp"
#include "tclf/ros2/reference_sink.hpp"
#include "tclf/ros2/ros_clock.hpp"

namespace tclf::ros2 {

// The loop's odometry at one cycle, on the loop clock (posted by the loop side, LoopFeed).
struct LoopOdometry {
  std::int64_t stamp_ns = 0;  // loop clock (CLOCK_MONOTONIC on the chair)
  firmware::Pose2d odom{};    // odom frame
  bool valid = false;
};

// Corrections the front end did not hand on, by reason.
struct FrontEndStats {
  std::uint64_t paths_accepted = 0;
  std::uint64_t paths_refused = 0;
  std::uint64_t corrections_submitted = 0;
  std::uint64_t corrections_refused = 0;  // by CorrectionService's off-thread checks
  std::uint64_t corrections_no_odom = 0;  // tf correction before the loop's first odometry
  std::uint64_t corrections_too_old = 0;  // stamped longer ago than [localization] max_age_ms
  std::uint64_t corrections_localization_off = 0;  // [localization] mode = "off"
};

class ReferenceFrontEnd final : public ReferenceSink {
 public:
  // corrections: null when [localization] mode = "off" (corrections are then counted, not
  // used). clock: puts an amcl_pose's stamp on the loop clock, and ages corrections.
  ReferenceFrontEnd(firmware::ReferenceService& service, firmware::CorrectionService* corrections,
                    Outbox& outbox, LatestValue<LoopOdometry>& odometry, RosClock clock,
                    std::int64_t max_correction_age_ns);

  void on_path(const PathRequest& path) override;
  void on_correction(const PoseCorrection& correction) override;

  // Any thread.
  [[nodiscard]] FrontEndStats stats() const;

 private:
  void count(std::atomic<std::uint64_t>& counter) {
    counter.fetch_add(1, std::memory_order_relaxed);
  }

  firmware::ReferenceService* service_;
  firmware::CorrectionService* corrections_;
  Outbox* outbox_;
  LatestValue<LoopOdometry>* odometry_;
  LoopOdometry last_odometry_{};
  RosClock clock_;
  std::int64_t max_correction_age_ns_;
  std::uint32_t correction_sequence_ = 0;
  firmware::ReferenceRequest request_{};  // ~20 KB: a member, not on the thread's stack
  std::atomic<std::uint64_t> paths_accepted_{0}, paths_refused_{0}, corrections_submitted_{0},
      corrections_refused_{0}, corrections_no_odom_{0}, corrections_too_old_{0},
      corrections_localization_off_{0};
};

}  // namespace tclf::ros2
