#pragma once
// Process-wide pieces of the transport's use of Cyclone DDS (internal to firmware/ros2).
//   - DomainRef: the DDS domain of a domain id, created once per process the way
//     rmw_cyclonedds_cpp does (check_create_domain: a configuration fragment of its own, then
//     CYCLONEDDS_URI), here with Internal/MaxSampleSize; the last reference deletes it.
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
