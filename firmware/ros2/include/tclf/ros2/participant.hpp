#pragma once
// The ROS 2 peer: one DDS participant whose endpoints (endpoints.hpp) carry ROS 2's topic names,
// type names, layouts and QoS, so that ROS 2 nodes (Nav2, tf2, rqt, ros2 topic) talk to it as to
// one of their own. It runs in a thread of its own at normal priority; the control loop never
// calls it: the loop posts to an Outbox, requests go to a ReferenceSink.
//
//   auto participant = Ros2Participant::create(config.ros2, sink, outbox);   // start-up
//   participant.value()->start();
//   ... outbox.post_odometry(...) from the loop, every cycle ...
//   participant.value()->stop();
//
// What arrives is checked before it is handed on (decode.hpp) and counted when it is not:
// oversize samples are dropped by Cyclone DDS before reassembly (ros2.max_sample_size_kib),
// samples that do not decode as their type are dropped by Cyclone DDS and counted from its
// warnings, paths beyond ros2.max_requests_per_s are dropped unread, and the rest is decoded
// into fixed-capacity structs. Nothing received can enable the chair or widen a limit: the sink
// gets references and corrections only, and safety stays on CAN.
#include <atomic>
#include <cstdint>
#include <expected>
#include <memory>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/ros2/endpoints.hpp"
#include "tclf/ros2/outbox.hpp"
#include "tclf/ros2/reference_sink.hpp"

namespace tclf::ros2 {

// Counters of one input topic.
struct InputStats {
  std::uint64_t received = 0;         // samples taken from DDS
  std::uint64_t accepted = 0;         // handed to the sink
  std::uint64_t rate_limited = 0;     // dropped unread: more than max_requests_per_s
  std::uint64_t too_many_points = 0;  // refused before decoding
  std::uint64_t non_finite = 0;
  std::uint64_t bad_value = 0;
  std::uint64_t unknown_frame = 0;
  std::uint64_t malformed = 0;      // refused by the decoder
  std::uint64_t not_ours = 0;       // tf: no map → odom transform in the message
  std::uint64_t stale = 0;          // corrections not newer than the last one
  std::uint64_t dds_malformed = 0;  // dropped by Cyclone DDS: not decodable as the type
  std::uint64_t dds_oversize = 0;   // dropped by Cyclone DDS: above max_sample_size_kib
  std::uint64_t dds_lost = 0;       // SAMPLE_LOST status (gaps of best-effort writers)
  std::uint64_t dds_rejected = 0;   // SAMPLE_REJECTED status
};

struct OutputStats {
  std::uint64_t published = 0;
  std::uint64_t failed = 0;  // dds_write failed (e.g. timed out on a reader that does not ack)
};

struct Ros2Stats {
  InputStats timed_path, untimed_path, correction;
  OutputStats odom, tf, diagnostics, results;
  std::uint64_t results_dropped = 0;  // Outbox full
  std::uint64_t wakeups = 0;          // passes of the participant's thread
  std::uint64_t matched_readers = 0;  // of the odometry writer (a ROS 2 node listening)
};

class Ros2Participant {
 public:
  // Creates the DDS domain (ros2.domain_id, with Cyclone's Internal/MaxSampleSize from
  // ros2.max_sample_size_kib, then CYCLONEDDS_URI as rmw_cyclonedds_cpp reads it, or without it
  // loopback only: lo, no multicast, unicast discovery to 127.0.0.1), the
  // participant and every endpoint. Start-up only: allocates. config is a validated one
  // (load_config / validate_config, which run validate_ros2 against the loop's period once, at
  // start-up); a name that does not fit an endpoint is still refused here.
  static std::expected<std::unique_ptr<Ros2Participant>, Error> create(
      const firmware::Ros2Config& config, ReferenceSink& sink, Outbox& outbox);
  ~Ros2Participant();
  Ros2Participant(const Ros2Participant&) = delete;
  Ros2Participant& operator=(const Ros2Participant&) = delete;

  // Starts the thread that takes, checks and hands on input, and publishes the outbox.
  std::expected<void, Error> start();
  // Stops and joins the thread; the endpoints stay until destruction.
  void stop();

  [[nodiscard]] Ros2Stats stats() const;
  // The DDS topic of an endpoint ("rt/tf"), "" when the configuration does not use it.
  [[nodiscard]] const char* dds_topic(Endpoint endpoint) const;

  struct Impl;

 private:
  explicit Ros2Participant(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace tclf::ros2
