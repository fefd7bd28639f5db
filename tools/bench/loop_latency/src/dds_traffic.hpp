#pragma once
// The DDS mode of tclf-loop-latency (--dds-traffic N, builds with TCLF_WITH_DDS): the loop runs
// with the controller's ROS 2 node (tclf::ros2::ControllerNode, built by ControllerNode::create
// as tclf-controller builds it, its LoopFeed first in the loop's observer chain), and a ROS 2
// peer in a child process of its own (this program, --dds-peer-child) that, between "go" and
// the end of the run,
//   publishes   N nav_msgs/msg/Path per second on each path topic (timed and untimed), planned
//               from the last odometry it received, and map -> odom on tf at 20 Hz;
//   subscribes  odom, tf, diagnostics and the request results, and counts what it takes.
// The baseline ("idle") is the same program with the same node built and started and the loop
// feeding its outbox, without the peer: nothing but the node's own discovery on the wire. So the
// two runs differ only in the DDS traffic and what the node's threads do with it; the loop's own
// work per cycle is the same code in both.
// Cyclone DDS runs with CYCLONEDDS_URI set to the project's loopback-only configuration
// (tests/ros2/cyclonedds-loopback.xml: lo, no multicast, unicast discovery to 127.0.0.1), for
// both processes; a domain of its own (--dds-domain).
#include <sys/types.h>

#include <array>
#include <cstdint>
#include <string>

#include "tclf/firmware/config.hpp"
#include "tclf/ros2/controller_node.hpp"

namespace tclf::bench {

inline constexpr double kDdsTfPerS = 20.0;  // map -> odom corrections, as AMCL's tf rate

// What one traffic run carried, from both ends.
struct DdsTraffic {
  // The peer (the child process), between "go" and the end of the run.
  std::uint64_t timed_sent = 0;
  std::uint64_t untimed_sent = 0;
  std::uint64_t tf_sent = 0;
  std::uint64_t write_failed = 0;
  double peer_elapsed_s = 0.0;
  std::uint64_t odom_taken = 0;
  std::uint64_t tf_taken = 0;
  std::uint64_t diagnostics_taken = 0;
  std::uint64_t results_taken = 0;
  std::uint64_t results_accepted = 0;
  std::array<std::uint64_t, 256> results_refused_by_reason{};  // ReferenceReason / TransportReason
  // The controller's node (Ros2Stats, FrontEndStats) and the loop (CycleReport).
  std::uint64_t paths_received = 0;      // taken from DDS, both path topics
  std::uint64_t paths_rate_limited = 0;  // dropped unread: above [ros2] max_requests_per_s
  std::uint64_t paths_decoded = 0;       // handed to ReferenceService
  std::uint64_t paths_accepted = 0;      // by ReferenceService
  std::uint64_t paths_refused = 0;       // by ReferenceService
  std::uint64_t corrections_received = 0;
  std::uint64_t corrections_handed = 0;  // to CorrectionService, accepted by its checks
  std::uint64_t odom_published = 0;
  std::uint64_t tf_published = 0;
  std::uint64_t diagnostics_published = 0;
  std::uint64_t results_published = 0;
  std::uint64_t node_write_failed = 0;
  std::uint64_t swaps = 0;                 // ReferenceStatus::swaps
  std::uint64_t corrections_accepted = 0;  // by the loop (LocalizationCounters)

  void add(const DdsTraffic& o);
  [[nodiscard]] std::uint64_t paths_sent() const { return timed_sent + untimed_sent; }
  [[nodiscard]] std::uint64_t peer_taken() const {
    return odom_taken + tf_taken + diagnostics_taken + results_taken;
  }
  [[nodiscard]] std::uint64_t results_refused() const;
  // per second of the peer's run, NaN without one
  [[nodiscard]] double per_s(std::uint64_t count) const;
  // What the node counted, read after the run (before the node stops).
  void read_node(const ros2::ControllerNode& node);
};

// "busy 12, speed_above_envelope 3": the results' refusals by reason.
std::string refused_reasons_text(const DdsTraffic& t);
// The counters, with samples per second of the peer's run, as one JSON object.
std::string dds_traffic_json(const DdsTraffic& t);

// The bench's [ros2]: mode on, domain, tf corrections, and max_requests_per_s raised to the
// rate (up to the schema's 100), so that every path up to that rate is decoded and goes through
// ReferenceService; above it the rest are dropped unread and counted. Parent and child both.
void apply_dds_bench_config(firmware::FirmwareConfig& config, int domain_id, double paths_per_s);

// CYCLONEDDS_URI := the project's loopback-only file, checked to say so; false with why.
bool use_loopback_dds_config(std::string& uri, std::string& why);

// The peer child: spawned under the caller's scheduling and CPU mask (call it from a thread at
// SCHED_OTHER), killed by the destructor if still running.
class DdsPeerProcess {
 public:
  DdsPeerProcess() = default;
  ~DdsPeerProcess();
  DdsPeerProcess(const DdsPeerProcess&) = delete;
  DdsPeerProcess& operator=(const DdsPeerProcess&) = delete;

  bool spawn(const std::string& config_path, int domain_id, double paths_per_s, std::string& why);
  // Until the child's endpoints all matched the node's ("ready"), at most timeout_ms.
  bool wait_ready(int timeout_ms, std::string& why);
  bool go();
  // Ends the child's run (EOF on its stdin) and reads what it counted.
  bool finish(DdsTraffic& out, std::string& why);

 private:
  bool read_line(std::string& line, int timeout_ms);
  pid_t pid_ = -1;
  int to_child_ = -1;
  int from_child_ = -1;
  std::string buffer_;
};

// argv after "--dds-peer-child": --config FILE --dds-domain D --dds-traffic N. Exit status 0
// after its report line on stdout.
int run_dds_peer_child(int argc, char** argv);

}  // namespace tclf::bench
