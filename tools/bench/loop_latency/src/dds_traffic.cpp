// The DDS mode of tclf-loop-latency (dds_traffic.hpp): the peer child and its parent's handle.
#include "dds_traffic.hpp"

#include <dds/dds.h>
#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string_view>
#include <vector>

#include "diagnostic_msgs/msg/DiagnosticArray.h"
#include "nav_msgs/msg/Odometry.h"
#include "nav_msgs/msg/Path.h"
#include "tclf/bench/json_text.hpp"
#include "tclf/core/trajectories/reference_reason.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/ros2/endpoints.hpp"
#include "tclf/ros2/reasons.hpp"
#include "tclf/ros2/reference_front_end.hpp"
#include "tclf_msgs/msg/TrajectoryRequestResult.h"
#include "tf2_msgs/msg/TFMessage.h"

extern char** environ;

namespace tclf::bench {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The peer's paths: an untimed path of 100 poses 5 cm apart on a 10 m radius (5 m, as a Nav2
// plan), and timed waypoints, 50 poses 0.08 m and 0.2 s apart (0.4 m/s: below [ros2]
// cruise_speed_mps, so that an untimed replace starting at the timed reference's speed is
// inside E), both from the chair's last odometry (map -> odom is the identity the peer sends).
constexpr int kUntimedPoses = 100;
constexpr double kUntimedStepM = 0.05;
constexpr double kUntimedCurvature = 0.1;
constexpr int kTimedPoses = 50;
constexpr double kTimedStepM = 0.08;
constexpr double kPeerTimedStepS = 0.2;
constexpr std::int64_t kTakeEveryNs = 5'000'000;  // the peer's readers, as a ROS 2 executor
constexpr std::int64_t kDrainNs = 50'000'000;     // after the run: what is still in flight
constexpr int kMatchTimeoutMs = 10'000;

std::int64_t clock_ns(clockid_t id) {
  timespec ts{};
  ::clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void sleep_until_ns(std::int64_t deadline_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(deadline_ns % 1'000'000'000);
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

builtin_interfaces_msg_dds__Time_ ros_time(std::int64_t realtime_ns) {
  return {static_cast<std::int32_t>(realtime_ns / 1'000'000'000),
          static_cast<std::uint32_t>(realtime_ns % 1'000'000'000)};
}

geometry_msgs_msg_dds__Quaternion_ yaw_quaternion(double yaw) {
  return {0.0, 0.0, std::sin(yaw / 2), std::cos(yaw / 2)};
}

const char* reason_name(std::size_t code) {
  if (code >= 80) return ros2::to_string(static_cast<ros2::TransportReason>(code));
  return tclf::to_string(static_cast<ReferenceReason>(code));
}

// ------------------------------------------------------------------------------ the child

struct Pose {
  double x = 0.0, y = 0.0, yaw = 0.0;
};

class Peer {
 public:
  Peer(const firmware::Ros2Config& config, double paths_per_s)
      : config_(config), period_ns_(std::llround(1e9 / paths_per_s)) {}
  ~Peer() {
    if (participant_ > 0) dds_delete(participant_);
  }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;

  bool create(std::string& why);
  bool matched() const;
  void run();  // from "go" until EOF on stdin
  void report() const;

 private:
  dds_entity_t endpoint(ros2::Endpoint which, const dds_topic_descriptor_t* type, bool writer,
                        std::string& why);
  void take_all();
  void publish_untimed(std::int64_t now_real_ns);
  void publish_timed(std::int64_t now_real_ns);
  void publish_tf(std::int64_t now_real_ns);
  void write(dds_entity_t writer, const void* sample, std::uint64_t& sent);

  firmware::Ros2Config config_;
  std::int64_t period_ns_;
  dds_entity_t participant_ = 0;
  dds_entity_t timed_ = 0, untimed_ = 0, tf_out_ = 0;  // the peer's writers
  dds_entity_t odom_ = 0, tf_in_ = 0, diagnostics_ = 0, results_ = 0;
  bool want_tf_in_ = false;
  Pose pose_;
  bool have_pose_ = false;
  DdsTraffic counts_;
  std::vector<geometry_msgs_msg_dds__PoseStamped_> poses_;
};

dds_entity_t Peer::endpoint(ros2::Endpoint which, const dds_topic_descriptor_t* type, bool writer,
                            std::string& why) {
  firmware::Ros2Topic name{};
  if (!ros2::endpoint_dds_topic(config_, which, name)) {
    why = std::string("topic of ") + ros2::to_string(which) + " does not fit";
    return -1;
  }
  const dds_entity_t topic = dds_create_topic(participant_, type, name.data(), nullptr, nullptr);
  if (topic < 0) {
    why = std::string("topic ") + name.data() + ": " + dds_strretcode(topic);
    return topic;
  }
  // The other side's QoS is the transport's (endpoints.hpp: what the ROS 2 side uses); the peer
  // ignores its own samples (its tf writer and reader share rt/tf).
  const ros2::Qos& q = ros2::endpoint_info(which).qos;
  dds_qos_t* qos = dds_create_qos();
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, q.depth);
  dds_qset_reliability(qos,
                       q.reliability == ros2::Reliability::reliable ? DDS_RELIABILITY_RELIABLE
                                                                    : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_SECS(1));
  dds_qset_durability(qos, q.durability == ros2::Durability::transient_local
                               ? DDS_DURABILITY_TRANSIENT_LOCAL
                               : DDS_DURABILITY_VOLATILE);
  dds_qset_ignorelocal(qos, DDS_IGNORELOCAL_PARTICIPANT);
  const dds_entity_t e = writer ? dds_create_writer(participant_, topic, qos, nullptr)
                                : dds_create_reader(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (e < 0) why = std::string("endpoint on ") + name.data() + ": " + dds_strretcode(e);
  return e;
}

bool Peer::create(std::string& why) {
  participant_ =
      dds_create_participant(static_cast<dds_domainid_t>(config_.domain_id), nullptr, nullptr);
  if (participant_ < 0) {
    why = std::string("participant: ") + dds_strretcode(participant_);
    return false;
  }
  using ros2::Endpoint;
  // The controller's readers are the peer's writers and the other way round.
  timed_ = endpoint(Endpoint::timed_path, &nav_msgs_msg_dds__Path__desc, true, why);
  untimed_ = endpoint(Endpoint::untimed_path, &nav_msgs_msg_dds__Path__desc, true, why);
  tf_out_ = endpoint(Endpoint::tf_in, &tf2_msgs_msg_dds__TFMessage__desc, true, why);
  odom_ = endpoint(Endpoint::odom, &nav_msgs_msg_dds__Odometry__desc, false, why);
  diagnostics_ =
      endpoint(Endpoint::diagnostics, &diagnostic_msgs_msg_dds__DiagnosticArray__desc, false, why);
  results_ =
      endpoint(Endpoint::results, &tclf_msgs_msg_dds__TrajectoryRequestResult__desc, false, why);
  want_tf_in_ = ros2::endpoint_enabled(config_, Endpoint::tf_out);
  if (want_tf_in_) {
    tf_in_ = endpoint(Endpoint::tf_out, &tf2_msgs_msg_dds__TFMessage__desc, false, why);
  }
  return timed_ > 0 && untimed_ > 0 && tf_out_ > 0 && odom_ > 0 && diagnostics_ > 0 &&
         results_ > 0 && (!want_tf_in_ || tf_in_ > 0);
}

bool Peer::matched() const {
  const auto writer_matched = [](dds_entity_t w) {
    dds_publication_matched_status_t s{};
    return dds_get_publication_matched_status(w, &s) == 0 && s.current_count > 0;
  };
  const auto reader_matched = [](dds_entity_t r) {
    dds_subscription_matched_status_t s{};
    return dds_get_subscription_matched_status(r, &s) == 0 && s.current_count > 0;
  };
  return writer_matched(timed_) && writer_matched(untimed_) && writer_matched(tf_out_) &&
         reader_matched(odom_) && reader_matched(diagnostics_) && reader_matched(results_) &&
         (!want_tf_in_ || reader_matched(tf_in_));
}

// Takes (loaned) and counts every sample; keeps the last odometry pose and the results' answers.
void Peer::take_all() {
  constexpr int kBatch = 16;
  void* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  const auto take = [&](dds_entity_t reader, std::uint64_t& count, auto&& each) {
    if (reader <= 0) return;
    for (;;) {
      std::fill(std::begin(samples), std::end(samples), nullptr);
      const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
      if (n <= 0) return;
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        ++count;
        each(samples[i]);
      }
      dds_return_loan(reader, samples, n);
      if (n < kBatch) return;
    }
  };
  take(odom_, counts_.odom_taken, [&](void* s) {
    const auto& m = *static_cast<const nav_msgs_msg_dds__Odometry_*>(s);
    const auto& q = m.pose.pose.orientation;
    pose_ = {m.pose.pose.position.x, m.pose.pose.position.y,
             std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))};
    have_pose_ = true;
  });
  take(tf_in_, counts_.tf_taken, [](void*) {});
  take(diagnostics_, counts_.diagnostics_taken, [](void*) {});
  take(results_, counts_.results_taken, [&](void* s) {
    const auto& m = *static_cast<const tclf_msgs_msg_dds__TrajectoryRequestResult_*>(s);
    if (m.accepted) {
      ++counts_.results_accepted;
    } else {
      ++counts_.results_refused_by_reason[m.reason_code];
    }
  });
}

void Peer::write(dds_entity_t writer, const void* sample, std::uint64_t& sent) {
  if (dds_write(writer, sample) == 0) {
    ++sent;
  } else {
    ++counts_.write_failed;
  }
}

void Peer::publish_untimed(std::int64_t now_real_ns) {
  poses_.resize(kUntimedPoses);
  const double k = (counts_.untimed_sent % 2 == 0 ? 1.0 : -1.0) * kUntimedCurvature;
  for (int i = 0; i < kUntimedPoses; ++i) {
    const double s = i * kUntimedStepM;
    const double th = pose_.yaw + k * s;
    auto& p = poses_[static_cast<std::size_t>(i)];
    p.header = {ros_time(now_real_ns), config_.map_frame.data()};
    p.pose.position = {pose_.x + (std::sin(th) - std::sin(pose_.yaw)) / k,
                       pose_.y - (std::cos(th) - std::cos(pose_.yaw)) / k, 0.0};
    p.pose.orientation = yaw_quaternion(th);
  }
  nav_msgs_msg_dds__Path_ msg{};
  msg.header = {ros_time(now_real_ns), config_.map_frame.data()};
  msg.poses = {kUntimedPoses, kUntimedPoses, poses_.data(), false};
  write(untimed_, &msg, counts_.untimed_sent);
}

void Peer::publish_timed(std::int64_t now_real_ns) {
  poses_.resize(kTimedPoses);
  for (int i = 0; i < kTimedPoses; ++i) {
    auto& p = poses_[static_cast<std::size_t>(i)];
    const std::int64_t t_ns = now_real_ns + std::llround(i * kPeerTimedStepS * 1e9);
    p.header = {ros_time(t_ns), config_.map_frame.data()};
    p.pose.position = {pose_.x + i * kTimedStepM * std::cos(pose_.yaw),
                       pose_.y + i * kTimedStepM * std::sin(pose_.yaw), 0.0};
    p.pose.orientation = yaw_quaternion(pose_.yaw);
  }
  nav_msgs_msg_dds__Path_ msg{};
  msg.header = {ros_time(now_real_ns), config_.map_frame.data()};
  msg.poses = {kTimedPoses, kTimedPoses, poses_.data(), false};
  write(timed_, &msg, counts_.timed_sent);
}

// map -> odom, the identity, stamped now (as AMCL republishes its last estimate).
void Peer::publish_tf(std::int64_t now_real_ns) {
  geometry_msgs_msg_dds__TransformStamped_ t{};
  t.header = {ros_time(now_real_ns), config_.map_frame.data()};
  t.child_frame_id = config_.odom_frame.data();
  t.transform.translation = {0.0, 0.0, 0.0};
  t.transform.rotation = {0.0, 0.0, 0.0, 1.0};
  tf2_msgs_msg_dds__TFMessage_ msg{};
  msg.transforms = {1, 1, &t, false};
  write(tf_out_, &msg, counts_.tf_sent);
}

bool stdin_closed() {
  pollfd p{STDIN_FILENO, POLLIN, 0};
  if (::poll(&p, 1, 0) <= 0) return false;
  char c;
  const ssize_t n = ::read(STDIN_FILENO, &c, 1);
  return n <= 0;  // EOF (or an error): the parent ended the run
}

void Peer::run() {
  const std::int64_t start_ns = clock_ns(CLOCK_MONOTONIC);
  const std::int64_t tf_period_ns = std::llround(1e9 / kDdsTfPerS);
  std::int64_t next_untimed = start_ns;
  std::int64_t next_timed = start_ns + period_ns_ / 2;
  std::int64_t next_tf = start_ns;
  for (;;) {
    const std::int64_t now = clock_ns(CLOCK_MONOTONIC);
    const std::int64_t real = clock_ns(CLOCK_REALTIME);
    take_all();
    // Paths only once the chair's pose is known (a planner starts from it); a turn that fell
    // behind is skipped, not sent in a burst.
    if (now >= next_untimed) {
      if (have_pose_) publish_untimed(real);
      next_untimed = std::max(next_untimed + period_ns_, now);
    }
    if (now >= next_timed) {
      if (have_pose_) publish_timed(real);
      next_timed = std::max(next_timed + period_ns_, now);
    }
    if (now >= next_tf) {
      publish_tf(real);
      next_tf = std::max(next_tf + tf_period_ns, now);
    }
    if (stdin_closed()) break;
    sleep_until_ns(std::min({next_untimed, next_timed, next_tf, now + kTakeEveryNs}));
  }
  counts_.peer_elapsed_s = static_cast<double>(clock_ns(CLOCK_MONOTONIC) - start_ns) * 1e-9;
  sleep_until_ns(clock_ns(CLOCK_MONOTONIC) + kDrainNs);
  take_all();
}

// One line, "report key=value ...", parsed by DdsPeerProcess::finish.
void Peer::report() const {
  const DdsTraffic& c = counts_;
  std::printf(
      "report timed_sent=%llu untimed_sent=%llu tf_sent=%llu write_failed=%llu elapsed_s=%.6f "
      "odom=%llu tf=%llu diagnostics=%llu results=%llu results_accepted=%llu",
      static_cast<unsigned long long>(c.timed_sent),
      static_cast<unsigned long long>(c.untimed_sent), static_cast<unsigned long long>(c.tf_sent),
      static_cast<unsigned long long>(c.write_failed), c.peer_elapsed_s,
      static_cast<unsigned long long>(c.odom_taken), static_cast<unsigned long long>(c.tf_taken),
      static_cast<unsigned long long>(c.diagnostics_taken),
      static_cast<unsigned long long>(c.results_taken),
      static_cast<unsigned long long>(c.results_accepted));
  for (std::size_t i = 0; i < c.results_refused_by_reason.size(); ++i) {
    if (c.results_refused_by_reason[i] == 0) continue;
    std::printf(" refused_%zu=%llu", i,
                static_cast<unsigned long long>(c.results_refused_by_reason[i]));
  }
  std::printf("\n");
  std::fflush(stdout);
}

}  // namespace

// ------------------------------------------------------------------------------- DdsTraffic

void DdsTraffic::add(const DdsTraffic& o) {
  timed_sent += o.timed_sent;
  untimed_sent += o.untimed_sent;
  tf_sent += o.tf_sent;
  write_failed += o.write_failed;
  peer_elapsed_s += o.peer_elapsed_s;
  odom_taken += o.odom_taken;
  tf_taken += o.tf_taken;
  diagnostics_taken += o.diagnostics_taken;
  results_taken += o.results_taken;
  results_accepted += o.results_accepted;
  for (std::size_t i = 0; i < results_refused_by_reason.size(); ++i) {
    results_refused_by_reason[i] += o.results_refused_by_reason[i];
  }
  paths_received += o.paths_received;
  paths_rate_limited += o.paths_rate_limited;
  paths_decoded += o.paths_decoded;
  paths_accepted += o.paths_accepted;
  paths_refused += o.paths_refused;
  corrections_received += o.corrections_received;
  corrections_handed += o.corrections_handed;
  odom_published += o.odom_published;
  tf_published += o.tf_published;
  diagnostics_published += o.diagnostics_published;
  results_published += o.results_published;
  node_write_failed += o.node_write_failed;
  swaps += o.swaps;
  corrections_accepted += o.corrections_accepted;
}

std::uint64_t DdsTraffic::results_refused() const {
  std::uint64_t n = 0;
  for (const std::uint64_t c : results_refused_by_reason) n += c;
  return n;
}

double DdsTraffic::per_s(std::uint64_t count) const {
  return peer_elapsed_s > 0.0 ? static_cast<double>(count) / peer_elapsed_s : kNaN;
}

void DdsTraffic::read_node(const ros2::ControllerNode& node) {
  const ros2::Ros2Stats s = node.participant_stats();
  const ros2::FrontEndStats f = node.front_end_stats();
  paths_received = s.timed_path.received + s.untimed_path.received;
  paths_rate_limited = s.timed_path.rate_limited + s.untimed_path.rate_limited;
  paths_decoded = s.timed_path.accepted + s.untimed_path.accepted;
  paths_accepted = f.paths_accepted;
  paths_refused = f.paths_refused;
  corrections_received = s.correction.received;
  corrections_handed = f.corrections_submitted;
  odom_published = s.odom.published;
  tf_published = s.tf.published;
  diagnostics_published = s.diagnostics.published;
  results_published = s.results.published;
  node_write_failed = s.odom.failed + s.tf.failed + s.diagnostics.failed + s.results.failed;
}

// ------------------------------------------------------------------------------- set-up

void apply_dds_bench_config(firmware::FirmwareConfig& config, int domain_id, double paths_per_s) {
  firmware::Ros2Config& r = config.ros2;
  r.mode = firmware::Ros2Mode::on;
  r.domain_id = domain_id;
  r.correction_source = firmware::Ros2CorrectionSource::tf;
  const auto wanted = static_cast<std::int32_t>(std::min(100.0, std::ceil(paths_per_s)));
  r.max_requests_per_s = std::max(r.max_requests_per_s, wanted);
  // Corrections need the loop's channel ([localization] off has none).
  if (config.localization.mode == firmware::LocalizationMode::off) {
    config.localization.mode = firmware::LocalizationMode::report;
  }
}

bool use_loopback_dds_config(std::string& uri, std::string& why) {
  const std::string path = TCLF_DDS_LOOPBACK_CONFIG;
  std::ifstream file(path);
  std::stringstream text;
  text << file.rdbuf();
  if (!file || text.str().find("<AllowMulticast>false</AllowMulticast>") == std::string::npos ||
      text.str().find("<Peer Address=\"127.0.0.1\"/>") == std::string::npos ||
      text.str().find("<NetworkInterface name=\"lo\"/>") == std::string::npos) {
    why = path + " is missing or not loopback-only (lo, no multicast, peer 127.0.0.1)";
    return false;
  }
  uri = "file://" + path;
  ::setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  return true;
}

// ------------------------------------------------------------------------- DdsPeerProcess

DdsPeerProcess::~DdsPeerProcess() {
  if (to_child_ >= 0) ::close(to_child_);
  if (from_child_ >= 0) ::close(from_child_);
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
}

bool DdsPeerProcess::spawn(const std::string& config_path, int domain_id, double paths_per_s,
                           std::string& why) {
  char exe[4096];
  const ssize_t len = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (len <= 0) {
    why = std::string("readlink /proc/self/exe: ") + std::strerror(errno);
    return false;
  }
  exe[len] = '\0';
  int in[2], out[2];
  if (::pipe2(in, O_CLOEXEC) != 0 || ::pipe2(out, O_CLOEXEC) != 0) {
    why = std::string("pipe: ") + std::strerror(errno);
    return false;
  }
  posix_spawn_file_actions_t actions;
  ::posix_spawn_file_actions_init(&actions);
  ::posix_spawn_file_actions_adddup2(&actions, in[0], STDIN_FILENO);
  ::posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
  const std::string domain = std::to_string(domain_id);
  const std::string rate = std::to_string(paths_per_s);
  std::vector<char*> args{exe,
                          const_cast<char*>("--dds-peer-child"),
                          const_cast<char*>("--config"),
                          const_cast<char*>(config_path.c_str()),
                          const_cast<char*>("--dds-domain"),
                          const_cast<char*>(domain.c_str()),
                          const_cast<char*>("--dds-traffic"),
                          const_cast<char*>(rate.c_str()),
                          nullptr};
  const int rc = ::posix_spawn(&pid_, exe, &actions, nullptr, args.data(), environ);
  ::posix_spawn_file_actions_destroy(&actions);
  ::close(in[0]);
  ::close(out[1]);
  to_child_ = in[1];
  from_child_ = out[0];
  if (rc != 0) {
    pid_ = -1;
    why = std::string("posix_spawn ") + exe + ": " + std::strerror(rc);
    return false;
  }
  return true;
}

bool DdsPeerProcess::read_line(std::string& line, int timeout_ms) {
  const std::int64_t end_ns = clock_ns(CLOCK_MONOTONIC) + std::int64_t{timeout_ms} * 1'000'000;
  for (;;) {
    if (const std::size_t nl = buffer_.find('\n'); nl != std::string::npos) {
      line = buffer_.substr(0, nl);
      buffer_.erase(0, nl + 1);
      return true;
    }
    const std::int64_t left_ms = (end_ns - clock_ns(CLOCK_MONOTONIC)) / 1'000'000;
    if (left_ms <= 0) return false;
    pollfd p{from_child_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left_ms)) <= 0) continue;
    char chunk[1024];
    const ssize_t n = ::read(from_child_, chunk, sizeof chunk);
    if (n <= 0) return false;
    buffer_.append(chunk, static_cast<std::size_t>(n));
  }
}

bool DdsPeerProcess::wait_ready(int timeout_ms, std::string& why) {
  std::string line;
  if (!read_line(line, timeout_ms)) {
    why = "the DDS peer did not answer within " + std::to_string(timeout_ms) + " ms";
    return false;
  }
  if (line != "ready") {
    why = "the DDS peer: " + line;
    return false;
  }
  return true;
}

bool DdsPeerProcess::go() { return ::write(to_child_, "g", 1) == 1; }

bool DdsPeerProcess::finish(DdsTraffic& out, std::string& why) {
  ::close(to_child_);
  to_child_ = -1;
  std::string line;
  const bool got = read_line(line, 5000);
  int status = 0;
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
  if (!got || !line.starts_with("report ")) {
    why = "the DDS peer sent no report" + (got ? ": " + line : std::string());
    return false;
  }
  std::istringstream fields(line.substr(7));
  std::string field;
  while (fields >> field) {
    const std::size_t eq = field.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = field.substr(0, eq);
    const char* value = field.c_str() + eq + 1;
    const auto n = std::strtoull(value, nullptr, 10);
    if (key == "timed_sent") out.timed_sent = n;
    if (key == "untimed_sent") out.untimed_sent = n;
    if (key == "tf_sent") out.tf_sent = n;
    if (key == "write_failed") out.write_failed = n;
    if (key == "elapsed_s") out.peer_elapsed_s = std::strtod(value, nullptr);
    if (key == "odom") out.odom_taken = n;
    if (key == "tf") out.tf_taken = n;
    if (key == "diagnostics") out.diagnostics_taken = n;
    if (key == "results") out.results_taken = n;
    if (key == "results_accepted") out.results_accepted = n;
    if (key.starts_with("refused_")) {
      const auto code = std::strtoul(key.c_str() + 8, nullptr, 10);
      if (code < out.results_refused_by_reason.size()) out.results_refused_by_reason[code] = n;
    }
  }
  return true;
}

// ------------------------------------------------------------------------------ the child

int run_dds_peer_child(int argc, char** argv) {
  // Normal scheduling whatever the parent had: the peer is another node on the machine.
  const sched_param normal{};
  (void)::sched_setscheduler(0, SCHED_OTHER, &normal);
  std::string config_path;
  int domain = -1;
  double rate = 0.0;
  for (int i = 0; i + 1 < argc; i += 2) {
    const std::string_view key = argv[i];
    if (key == "--config") config_path = argv[i + 1];
    if (key == "--dds-domain") domain = std::atoi(argv[i + 1]);
    if (key == "--dds-traffic") rate = std::strtod(argv[i + 1], nullptr);
  }
  firmware::StartupRequest request;
  request.config_path = config_path.c_str();
  request.use = firmware::ConfigUse::library;
  request.through = firmware::StartupStage::validated;
  const firmware::Startup startup = firmware::bootstrap(request);
  if (!startup.ok() || domain < 0 || !(rate > 0.0)) {
    std::printf("error: %s\n", startup.ok() ? "bad arguments" : startup.message().c_str());
    return 1;
  }
  firmware::FirmwareConfig config = startup.config->config();
  apply_dds_bench_config(config, domain, rate);
  Peer peer(config.ros2, rate);
  std::string why;
  if (!peer.create(why)) {
    std::printf("error: %s\n", why.c_str());
    return 1;
  }
  const std::int64_t end_ns = clock_ns(CLOCK_MONOTONIC) + std::int64_t{kMatchTimeoutMs} * 1'000'000;
  while (!peer.matched()) {
    if (clock_ns(CLOCK_MONOTONIC) > end_ns) {
      std::printf("error: endpoints not matched after %d ms (domain %d)\n", kMatchTimeoutMs,
                  domain);
      return 1;
    }
    sleep_until_ns(clock_ns(CLOCK_MONOTONIC) + 2'000'000);
  }
  std::printf("ready\n");
  std::fflush(stdout);
  char go = 0;
  if (::read(STDIN_FILENO, &go, 1) != 1) return 1;  // the parent gave up
  peer.run();
  peer.report();
  return 0;
}

std::string refused_reasons_text(const DdsTraffic& t) {
  std::string out;
  for (std::size_t i = 0; i < t.results_refused_by_reason.size(); ++i) {
    if (t.results_refused_by_reason[i] == 0) continue;
    out += std::string(out.empty() ? "" : ", ") + reason_name(i) + " " +
           std::to_string(t.results_refused_by_reason[i]);
  }
  return out;
}

}  // namespace tclf::bench

namespace tclf::bench {

std::string dds_traffic_json(const DdsTraffic& t) {
  const auto n = [](std::uint64_t v) { return std::to_string(v); };
  const auto rate = [&](std::uint64_t v) { return json_number(t.per_s(v)); };
  std::string reasons;
  for (std::size_t i = 0; i < t.results_refused_by_reason.size(); ++i) {
    if (t.results_refused_by_reason[i] == 0) continue;
    reasons += std::string(reasons.empty() ? "" : ", ") + "\"" + reason_name(i) +
               "\": " + n(t.results_refused_by_reason[i]);
  }
  const std::uint64_t node_sent =
      t.odom_published + t.tf_published + t.diagnostics_published + t.results_published;
  return "{\"peer_seconds\": " + json_number(t.peer_elapsed_s) +
         ", \"peer_sent\": {\"timed_paths\": " + n(t.timed_sent) +
         ", \"untimed_paths\": " + n(t.untimed_sent) + ", \"tf\": " + n(t.tf_sent) +
         ", \"write_failed\": " + n(t.write_failed) +
         ", \"per_s\": " + rate(t.paths_sent() + t.tf_sent) +
         "}, \"node_received\": {\"paths\": " + n(t.paths_received) +
         ", \"rate_limited\": " + n(t.paths_rate_limited) + ", \"decoded\": " + n(t.paths_decoded) +
         ", \"corrections\": " + n(t.corrections_received) +
         ", \"per_s\": " + rate(t.paths_received + t.corrections_received) +
         "}, \"accepted\": {\"paths_by_reference_service\": " + n(t.paths_accepted) +
         ", \"paths_refused_by_reference_service\": " + n(t.paths_refused) +
         ", \"corrections_by_correction_service\": " + n(t.corrections_handed) +
         ", \"swaps\": " + n(t.swaps) + ", \"corrections_by_loop\": " + n(t.corrections_accepted) +
         ", \"per_s\": " + rate(t.paths_accepted + t.corrections_handed) +
         "}, \"node_published\": {\"odom\": " + n(t.odom_published) +
         ", \"tf\": " + n(t.tf_published) + ", \"diagnostics\": " + n(t.diagnostics_published) +
         ", \"results\": " + n(t.results_published) +
         ", \"write_failed\": " + n(t.node_write_failed) + ", \"per_s\": " + rate(node_sent) +
         "}, \"peer_received\": {\"odom\": " + n(t.odom_taken) + ", \"tf\": " + n(t.tf_taken) +
         ", \"diagnostics\": " + n(t.diagnostics_taken) + ", \"results\": " + n(t.results_taken) +
         ", \"results_accepted\": " + n(t.results_accepted) + ", \"results_refused_by_reason\": {" +
         reasons + "}, \"per_s\": " + rate(t.peer_taken()) + "}}";
}

}  // namespace tclf::bench
