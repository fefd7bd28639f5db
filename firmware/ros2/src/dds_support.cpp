#include "tclf/ros2/detail/dds_support.hpp"

#include <array>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <mutex>
#include <string>

#include "diagnostic_msgs/msg/DiagnosticArray.h"
#include "geometry_msgs/msg/PoseWithCovarianceStamped.h"
#include "nav_msgs/msg/Odometry.h"
#include "nav_msgs/msg/Path.h"
#include "tclf_msgs/msg/TrajectoryRequestResult.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace tclf::ros2::detail {

namespace {

using Unexpected = std::unexpected<tclf::Error>;

// ------------------------------------------------------------------------------------ domains

struct DomainSlot {
  dds_domainid_t id = 0;
  dds_entity_t handle = 0;
  int refs = 0;
};
std::mutex domains_mutex;
std::array<DomainSlot, 8> domains{};

// Without CYCLONEDDS_URI: this machine only. Cyclone's own default is multicast discovery on the
// first interface; a network (firmware/deploy/cyclonedds-robot.xml) is chosen, never assumed.
constexpr const char* kLoopbackOnly =
    "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/>"
    "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
    "<ParticipantIndex>auto</ParticipantIndex><Peers><Peer Address=\"127.0.0.1\"/></Peers>"
    "<MaxAutoParticipantIndex>20</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>";

// The transport's settings, before the network's: the largest sample it takes (%lld bytes).
constexpr const char* kTransportFragment =
    "<CycloneDDS><Domain Id=\"any\"><General><AllowMulticast>false</AllowMulticast></General>"
    "<Internal><MaxSampleSize>%lldB</MaxSampleSize></Internal></Domain></CycloneDDS>";

// ------------------------------------------------------------------------------- the log sink

constexpr std::size_t kMaxTopics = 32;
struct TopicEntry {
  std::array<char, 256> name{};
  TopicLogCounters counters;
};
std::array<TopicEntry, kMaxTopics> topics{};
std::atomic<std::size_t> topic_count{0};  // entries [0, count) are complete
std::mutex topics_mutex;
std::once_flag sink_installed;

std::atomic<std::int64_t> last_print_s{0};
std::atomic<std::uint64_t> suppressed{0};

std::int64_t monotonic_s() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return now.tv_sec;
}

void count(DroppedKind kind, std::string_view topic) {
  const std::size_t n = topic_count.load(std::memory_order_acquire);
  for (std::size_t i = 0; i < n; ++i) {
    if (topic != std::string_view(topics[i].name.data())) continue;
    auto& counter =
        kind == DroppedKind::malformed ? topics[i].counters.malformed : topics[i].counters.oversize;
    counter.fetch_add(1, std::memory_order_relaxed);
  }
}

// Runs on Cyclone's threads: counts, then prints at most one line a second.
void sink(void*, const dds_log_data_t* data) {
  const std::string_view message(data->message, data->size);
  std::string_view topic;
  const DroppedKind kind = classify_log_message(message, topic);
  if (kind != DroppedKind::none) count(kind, topic);
  const std::int64_t now = monotonic_s();
  std::int64_t last = last_print_s.load(std::memory_order_relaxed);
  if (now == last || !last_print_s.compare_exchange_strong(last, now)) {
    suppressed.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  const std::uint64_t skipped = suppressed.exchange(0, std::memory_order_relaxed);
  std::fprintf(stderr, "tclf-ros2: cyclonedds: %.*s", static_cast<int>(message.size()),
               message.data());
  if (skipped > 0)
    std::fprintf(stderr, " (and %llu more)", static_cast<unsigned long long>(skipped));
  std::fputc('\n', stderr);
}

// The token "TOPIC/TYPE" of a message: topic names hold '/', type names do not.
std::string_view topic_of(std::string_view topic_and_type) {
  const std::size_t slash = topic_and_type.rfind('/');
  return slash == std::string_view::npos ? std::string_view{} : topic_and_type.substr(0, slash);
}

}  // namespace

// q_receive.c (0.10.2): "data(application, vendor %u.%u): GUID #SEQ: deserialization TOPIC/TYPE
// failed (REASON)" and "dropping oversize (N > MAX) sample SEQ from remote writer GUID
// TOPIC/TYPE".
DroppedKind classify_log_message(std::string_view message, std::string_view& dds_topic) {
  dds_topic = {};
  if (const std::size_t at = message.find(": deserialization "); at != std::string_view::npos) {
    const std::size_t start = at + std::strlen(": deserialization ");
    const std::size_t end = message.find(" failed", start);
    if (end == std::string_view::npos) return DroppedKind::none;
    dds_topic = topic_of(message.substr(start, end - start));
    return DroppedKind::malformed;
  }
  if (message.starts_with("dropping oversize") &&
      message.find(" SPDP ") == std::string_view::npos) {
    std::string_view rest = message;
    while (!rest.empty() && (rest.back() == '\n' || rest.back() == ' ')) rest.remove_suffix(1);
    const std::size_t space = rest.rfind(' ');
    dds_topic = topic_of(space == std::string_view::npos ? rest : rest.substr(space + 1));
    return DroppedKind::oversize;
  }
  return DroppedKind::none;
}

TopicLogCounters* log_counters_for(std::string_view dds_topic) {
  std::call_once(sink_installed, [] { dds_set_log_sink(&sink, nullptr); });
  const std::lock_guard lock(topics_mutex);
  const std::size_t n = topic_count.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < n; ++i) {
    if (dds_topic == std::string_view(topics[i].name.data())) return &topics[i].counters;
  }
  if (n == kMaxTopics || dds_topic.size() >= topics[n].name.size()) return nullptr;
  std::memcpy(topics[n].name.data(), dds_topic.data(), dds_topic.size());
  topics[n].name[dds_topic.size()] = '\0';
  topic_count.store(n + 1, std::memory_order_release);
  return &topics[n].counters;
}

std::expected<DomainRef, Error> DomainRef::acquire(dds_domainid_t id, std::int32_t max_sample_kib) {
  const std::lock_guard lock(domains_mutex);
  DomainSlot* free_slot = nullptr;
  for (DomainSlot& slot : domains) {
    if (slot.refs > 0 && slot.id == id) {
      ++slot.refs;
      DomainRef ref;
      ref.id_ = id;
      ref.held_ = true;
      return ref;
    }
    if (slot.refs == 0 && free_slot == nullptr) free_slot = &slot;
  }
  if (free_slot == nullptr) {
    return Unexpected(Error::make(ErrorCode::invalid_argument, "more than 8 DDS domains"));
  }
  // The transport's own fragment first, then CYCLONEDDS_URI or the loopback default (later
  // fragments win; empty ones are ignored, so the comma may always be there, as in
  // rmw_cyclonedds_cpp). Multicast is off in every fragment the process writes itself.
  char fragment[256];
  std::snprintf(fragment, sizeof fragment, kTransportFragment,
                static_cast<long long>(max_sample_kib) * 1024);
  std::string config = fragment;
  config += ',';
  const char* uri = std::getenv("CYCLONEDDS_URI");
  config += (uri != nullptr && *uri != '\0') ? uri : kLoopbackOnly;
  dds_entity_t handle = dds_create_domain(id, config.c_str());
  if (handle == DDS_RETCODE_PRECONDITION_NOT_MET) {
    handle = 0;  // made already in this process, not through here: use it as it is, never delete
  } else if (handle < 0) {
    return Unexpected(Error::make(ErrorCode::io,
                                  "cannot create DDS domain %u (%s): check CYCLONEDDS_URI",
                                  static_cast<unsigned>(id), dds_strretcode(handle)));
  }
  *free_slot = DomainSlot{id, handle, 1};
  DomainRef ref;
  ref.id_ = id;
  ref.held_ = true;
  return ref;
}

DomainRef& DomainRef::operator=(DomainRef&& other) noexcept {
  if (this != &other) {
    release();
    id_ = other.id_;
    held_ = other.held_;
    other.held_ = false;
  }
  return *this;
}

void DomainRef::release() {
  if (!held_) return;
  held_ = false;
  const std::lock_guard lock(domains_mutex);
  for (DomainSlot& slot : domains) {
    if (slot.refs > 0 && slot.id == id_ && --slot.refs == 0 && slot.handle > 0) {
      dds_delete(slot.handle);
    }
  }
}

const dds_topic_descriptor_t* topic_descriptor(Endpoint endpoint) {
  switch (endpoint) {
    case Endpoint::timed_path:
    case Endpoint::untimed_path:
    case Endpoint::timed_path_append:
    case Endpoint::untimed_path_append:
      return &nav_msgs_msg_dds__Path__desc;
    case Endpoint::tf_in:
    case Endpoint::tf_out:
      return &tf2_msgs_msg_dds__TFMessage__desc;
    case Endpoint::pose_in:
      return &geometry_msgs_msg_dds__PoseWithCovarianceStamped__desc;
    case Endpoint::odom:
      return &nav_msgs_msg_dds__Odometry__desc;
    case Endpoint::diagnostics:
      return &diagnostic_msgs_msg_dds__DiagnosticArray__desc;
    case Endpoint::results:
      return &tclf_msgs_msg_dds__TrajectoryRequestResult__desc;
  }
  return nullptr;
}

dds_qos_t* make_qos(const Qos& q, bool writer, bool ignore_local) {
  constexpr dds_duration_t kMaxBlocking = DDS_MSECS(100);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_writer_data_lifecycle(qos, false);  // autodispose off
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, q.depth);
  if (q.reliability == Reliability::reliable) {
    dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, writer ? kMaxBlocking : DDS_INFINITY);
  } else {
    dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
  }
  if (q.durability == Durability::transient_local) {
    dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_qset_durability_service(qos, 0, DDS_HISTORY_KEEP_LAST, q.depth, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  } else {
    dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  }
  dds_qset_liveliness(qos, DDS_LIVELINESS_AUTOMATIC, DDS_INFINITY);
  if (ignore_local) dds_qset_ignorelocal(qos, DDS_IGNORELOCAL_PARTICIPANT);
  return qos;
}

}  // namespace tclf::ros2::detail
