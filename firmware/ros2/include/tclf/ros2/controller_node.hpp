#pragma once
// tclf-controller's ROS 2 node ([ros2] mode = "on"): the participant, the front end that hands
// what it receives to the loop's ReferenceService and CorrectionService, and the loop feed that
// posts what the loop reports. Built at start-up after the loop (allocates), started before the
// loop goes real-time so that its thread keeps normal scheduling, stopped after the loop.
//
//   auto node = ControllerNode::create(config, loop, clock);   // start-up
//   node.value()->start();                                     // before go_realtime()
//   loop.run(stop, node.value()->observer(&heartbeat));        // the feed, then the heartbeat
//   node.value()->stop();
#include <cstdint>
#include <cstdio>
#include <expected>
#include <memory>
#include <optional>

#include "tclf/core/error.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/reference/reference_service.hpp"
#include "tclf/hal/clock.hpp"
#include "tclf/ros2/loop_feed.hpp"
#include "tclf/ros2/participant.hpp"
#include "tclf/ros2/reference_front_end.hpp"

namespace tclf::ros2 {

class ControllerNode {
 public:
  static std::expected<std::unique_ptr<ControllerNode>, Error> create(
      const firmware::FirmwareConfig& config, firmware::ControlLoop& loop, hal::Clock& clock);
  ~ControllerNode();
  ControllerNode(const ControllerNode&) = delete;
  ControllerNode& operator=(const ControllerNode&) = delete;

  std::expected<void, Error> start();
  void stop();

  // The loop feed, handing each cycle on to next afterwards (may be null). Call once, before
  // the loop runs.
  firmware::CycleObserver* observer(firmware::CycleObserver* next);

  // At exit: what the transport and the front end counted (stdio).
  void print_stats(std::FILE* out) const;
  // The same counters as values (any thread; tools/bench/loop_latency reports them).
  [[nodiscard]] Ros2Stats participant_stats() const { return participant_->stats(); }
  [[nodiscard]] FrontEndStats front_end_stats() const { return front_end_.stats(); }

 private:
  ControllerNode(const firmware::FirmwareConfig& config, firmware::ControlLoop& loop,
                 firmware::ReferenceService service, const hal::Clock& clock);

  firmware::FirmwareConfig config_;
  firmware::ControlLoop* loop_;
  RosClock clock_;
  Outbox outbox_;
  LatestValue<LoopOdometry> odometry_;
  firmware::ReferenceService service_;
  std::optional<firmware::CorrectionService> corrections_;
  ReferenceFrontEnd front_end_;
  std::optional<LoopFeed> feed_;
  std::unique_ptr<Ros2Participant> participant_;
};

}  // namespace tclf::ros2
