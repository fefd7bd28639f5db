#pragma once
// Process-wide pieces of the transport's use of Cyclone DDS (internal to firmware/ros2).
//   - DomainRef: the DDS domain of a domain id, created once per process the way
//     rmw_cyclonedds_cpp does (check_create_domain: a configuration fragment of its own, then
//     CYCLONEDDS_URI), here with Internal/MaxSampleSize; the last reference deletes it.
//   - An endpoint's topic type and QoS, the way rmw_cyclonedds_cpp makes them: the controller's
//     participant and tclf-nav (its other side) build their endpoints with the same two.
//   - The log sink: Cyclone DDS reports what it drops on receipt (a sample that does not
//     deserialize as its type, a sample above MaxSampleSize) only as a warning naming the topic.
//     The sink counts those per DDS topic and passes every message on to stderr, at most one a
//     second (a flood of bad samples must not become a flood of lines).
#include <dds/dds.h>

#include <atomic>
#include <cstdint>
#include <expected>
#include <string_view>

#include "tclf/core/error.hpp"
#include "tclf/ros2/endpoints.hpp"

namespace tclf::ros2::detail {

class DomainRef {
 public:
  static std::expected<DomainRef, Error> acquire(dds_domainid_t id, std::int32_t max_sample_kib);
  DomainRef() = default;
  DomainRef(DomainRef&& other) noexcept : id_(other.id_), held_(other.held_) {
    other.held_ = false;
  }
  DomainRef& operator=(DomainRef&& other) noexcept;
  DomainRef(const DomainRef&) = delete;
  DomainRef& operator=(const DomainRef&) = delete;
  ~DomainRef() { release(); }
  void release();
  [[nodiscard]] dds_domainid_t id() const { return id_; }

 private:
  dds_domainid_t id_ = 0;
  bool held_ = false;
};

// The idlc-generated type of an endpoint's topic.
const dds_topic_descriptor_t* topic_descriptor(Endpoint endpoint);

// rmw_cyclonedds_cpp create_readwrite_qos (rmw_node.cpp) for a KEEP_LAST profile. A reliable
// writer waits at most 100 ms for room in its history (rmw waits forever), so that no thread
// hangs on a reader that stopped acknowledging; ignore_local: a reader that does not see the
// participant's own writers (the controller's /tf). The caller deletes it (dds_delete_qos).
dds_qos_t* make_qos(const Qos& q, bool writer, bool ignore_local = false);

struct TopicLogCounters {
  std::atomic<std::uint64_t> malformed{0};  // "deserialization ... failed"
  std::atomic<std::uint64_t> oversize{0};   // "dropping oversize ... sample"
};

// Installs the sink (once per process) and returns the counters of a DDS topic name, which live
// as long as the process. Start-up only (takes a lock, keeps at most 32 topics).
TopicLogCounters* log_counters_for(std::string_view dds_topic);

// What the sink makes of one Cyclone DDS message: the topic it blames, or "" (for tests).
enum class DroppedKind : std::uint8_t { none, malformed, oversize };
DroppedKind classify_log_message(std::string_view message, std::string_view& dds_topic);

}  // namespace tclf::ros2::detail
