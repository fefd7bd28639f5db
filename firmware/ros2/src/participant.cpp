#include "tclf/ros2/participant.hpp"

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <mutex>
#include <thread>

#include "geometry_msgs/msg/PoseWithCovarianceStamped.h"
#include "nav_msgs/msg/Path.h"
#include "tclf/ros2/decode.hpp"
#include "tclf/ros2/detail/dds_support.hpp"
#include "tclf/ros2/encode.hpp"

namespace tclf::ros2 {

namespace {

using Unexpected = std::unexpected<tclf::Error>;
using Clock = std::chrono::steady_clock;

constexpr std::uint32_t kTakeBatch = 16;

}  // namespace

// Named, not anonymous: Impl holds it (GCC -Wsubobject-linkage once this file is part of a
// unity batch).
namespace detail {

// max_requests_per_s with a burst of as many: a token bucket.
class RateLimit {
 public:
  explicit RateLimit(double per_s = 1.0) : per_s_(per_s), tokens_(per_s) {}
  bool allow(Clock::time_point now) {
    const double dt = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    tokens_ = std::min(per_s_, tokens_ + dt * per_s_);
    if (tokens_ < 1.0) return false;
    tokens_ -= 1.0;
    return true;
  }

 private:
  double per_s_;
  double tokens_;
  Clock::time_point last_ = Clock::now();
};

}  // namespace detail

namespace {

void count_refusal(InputStats& stats, DecodeStatus status) {
  switch (status) {
    case DecodeStatus::too_many_points:
      ++stats.too_many_points;
      break;
    case DecodeStatus::non_finite:
      ++stats.non_finite;
      break;
    case DecodeStatus::bad_value:
      ++stats.bad_value;
      break;
    case DecodeStatus::unknown_frame:
      ++stats.unknown_frame;
      break;
    case DecodeStatus::not_found:
      ++stats.not_ours;
      break;
    case DecodeStatus::malformed:
    case DecodeStatus::ok:
      ++stats.malformed;
      break;
  }
}

}  // namespace

struct Ros2Participant::Impl {
  Impl(const firmware::Ros2Config& c, ReferenceSink& s, Outbox& o)
      : config(c),
        sink(s),
        outbox(o),
        rates{detail::RateLimit(c.max_requests_per_s), detail::RateLimit(c.max_requests_per_s),
              detail::RateLimit(c.max_requests_per_s), detail::RateLimit(c.max_requests_per_s)} {}
  ~Impl();

  std::expected<void, Error> create_entities();
  std::expected<void, Error> create_endpoint(Endpoint endpoint);
  void run();
  void take_paths(Endpoint endpoint);
  void handle_path(Endpoint endpoint, std::span<const unsigned char> bytes);
  void take_corrections(Endpoint endpoint);
  void refuse(RequestKind kind, const DecodeReport& report);
  void write(Endpoint endpoint, const void* sample, OutputStats& stats);
  void publish_results();
  void publish_odometry();
  void publish_diagnostics(Clock::time_point now);
  void add_transport_status();
  void poll_dds_status();
  void share_stats();
  InputStats& stats_of(Endpoint endpoint);

  // Calls f(bytes) for each valid sample the reader has, then releases it.
  template <class F>
  void take_each(Endpoint endpoint, F&& f);

  firmware::Ros2Config config;
  ReferenceSink& sink;
  Outbox& outbox;
  detail::DomainRef domain;
  dds_entity_t participant = 0;
  dds_entity_t waitset = 0;
  std::array<dds_entity_t, kEndpointCount> entities{};  // reader or writer; 0 when unused
  std::array<firmware::Ros2Topic, kEndpointCount> dds_topics{};
  std::array<detail::TopicLogCounters*, kEndpointCount> log_counters{};

  std::thread thread;
  std::atomic<bool> stop_requested{false};

  // Only the participant's thread touches these.
  Ros2Stats local{};
  std::uint32_t request_seq = 0;
  // One per path topic, in Endpoint order (timed, untimed, and their append variants).
  std::array<detail::RateLimit, 4> rates;
  PathRequest path{};
  RosTime last_correction{};
  bool have_correction = false;
  OdometryMessage odom_msg{};
  TfMessage tf_msg{};
  ResultMessage result_msg{};
  DiagnosticsMessage diag_msg{};
  ControllerDiagnostics diagnostics{};
  bool have_diagnostics = false;
  Clock::time_point diagnostics_at{};            // the last report from the loop
  Clock::time_point diagnostics_published_at{};  // the last DiagnosticArray

  mutable std::mutex stats_mutex;
  Ros2Stats shared{};
};

Ros2Participant::Impl::~Impl() {
  if (participant > 0) dds_delete(participant);
}

// The append variants count with their kind's topic (Ros2Stats).
InputStats& Ros2Participant::Impl::stats_of(Endpoint endpoint) {
  switch (endpoint) {
    case Endpoint::timed_path:
    case Endpoint::timed_path_append:
      return local.timed_path;
    case Endpoint::untimed_path:
    case Endpoint::untimed_path_append:
      return local.untimed_path;
    default:
      return local.correction;
  }
}

std::expected<void, Error> Ros2Participant::Impl::create_endpoint(Endpoint endpoint) {
  const EndpointInfo& info = endpoint_info(endpoint);
  const auto index = static_cast<std::size_t>(endpoint);
  firmware::Ros2Topic& name = dds_topics[index];
  if (!endpoint_dds_topic(config, endpoint, name)) {
    return Unexpected(
        Error::make(ErrorCode::invalid_argument, "ros2.%s does not fit", info.topic_key));
  }
  const dds_entity_t topic = dds_create_topic(participant, detail::topic_descriptor(endpoint),
                                              name.data(), nullptr, nullptr);
  if (topic < 0) {
    return Unexpected(Error::make(ErrorCode::io, "cannot create DDS topic %s (%s): %s", name.data(),
                                  info.ros_type, dds_strretcode(topic)));
  }
  dds_qos_t* qos = detail::make_qos(info.qos, info.writer, endpoint == Endpoint::tf_in);
  const dds_entity_t entity = info.writer ? dds_create_writer(participant, topic, qos, nullptr)
                                          : dds_create_reader(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (entity < 0) {
    return Unexpected(Error::make(ErrorCode::io, "cannot create the DDS %s of %s: %s",
                                  info.writer ? "writer" : "reader", name.data(),
                                  dds_strretcode(entity)));
  }
  entities[index] = entity;
  if (!info.writer) {
    log_counters[index] = detail::log_counters_for(name.data());
    const dds_entity_t condition = dds_create_readcondition(entity, DDS_ANY_STATE);
    if (condition < 0 || dds_waitset_attach(waitset, condition, entity) < 0) {
      return Unexpected(
          Error::make(ErrorCode::io, "cannot wait on the DDS reader of %s", name.data()));
    }
  }
  return {};
}

std::expected<void, Error> Ros2Participant::Impl::create_entities() {
  auto acquired = detail::DomainRef::acquire(static_cast<dds_domainid_t>(config.domain_id),
                                             config.max_sample_size_kib);
  if (!acquired) return Unexpected(acquired.error());
  domain = std::move(*acquired);
  // rmw_cyclonedds_cpp's participant USER_DATA: the enclave (the root one).
  dds_qos_t* qos = dds_create_qos();
  static constexpr char kUserData[] = "enclave=/;";
  dds_qset_userdata(qos, kUserData, sizeof kUserData - 1);
  participant = dds_create_participant(domain.id(), qos, nullptr);
  dds_delete_qos(qos);
  if (participant < 0) {
    const dds_entity_t error = participant;
    participant = 0;
    return Unexpected(
        Error::make(ErrorCode::io, "cannot create the DDS participant: %s", dds_strretcode(error)));
  }
  waitset = dds_create_waitset(participant);
  if (waitset < 0) return Unexpected(Error::make(ErrorCode::io, "cannot create a DDS waitset"));
  for (const EndpointInfo& info : kEndpoints) {
    if (!endpoint_enabled(config, info.endpoint)) continue;
    if (auto made = create_endpoint(info.endpoint); !made) return made;
  }
  return {};
}

template <class F>
void Ros2Participant::Impl::take_each(Endpoint endpoint, F&& f) {
  const dds_entity_t reader = entities[static_cast<std::size_t>(endpoint)];
  ddsi_serdata* samples[kTakeBatch];
  dds_sample_info_t infos[kTakeBatch];
  for (;;) {
    const dds_return_t n = dds_takecdr(reader, samples, kTakeBatch, infos, DDS_ANY_STATE);
    if (n <= 0) return;
    for (dds_return_t i = 0; i < n; ++i) {
      if (infos[i].valid_data) {
        const std::uint32_t size = ddsi_serdata_size(samples[i]);
        ddsrt_iovec_t iov{};
        ddsi_serdata* ref = ddsi_serdata_to_ser_ref(samples[i], 0, size, &iov);
        f(std::span<const unsigned char>(static_cast<const unsigned char*>(iov.iov_base),
                                         iov.iov_len));
        ddsi_serdata_to_ser_unref(ref, &iov);
      }
      ddsi_serdata_unref(samples[i]);
    }
    if (static_cast<std::uint32_t>(n) < kTakeBatch) return;
  }
}

void Ros2Participant::Impl::handle_path(Endpoint endpoint, std::span<const unsigned char> bytes) {
  const bool timed = endpoint == Endpoint::timed_path || endpoint == Endpoint::timed_path_append;
  const bool append =
      endpoint == Endpoint::timed_path_append || endpoint == Endpoint::untimed_path_append;
  InputStats& stats = stats_of(endpoint);
  ++stats.received;
  // Before anything is read: a flood costs a token check per sample.
  const auto rate =
      static_cast<std::size_t>(endpoint) - static_cast<std::size_t>(Endpoint::timed_path);
  if (!rates[rate].allow(Clock::now())) {
    ++stats.rate_limited;
    return;
  }
  const RequestKind kind = timed ? RequestKind::timed : RequestKind::untimed;
  path.kind = kind;
  path.mode = append ? PathMode::append : PathMode::replace;
  path.request_seq = ++request_seq;
  path.cruise_mps = timed ? 0.0 : config.cruise_speed_mps;
  const DecodeReport report = decode_path(bytes, kind, config.map_frame.data(), path);
  if (report.status != DecodeStatus::ok) {
    count_refusal(stats, report.status);
    refuse(kind, report);
    return;
  }
  ++stats.accepted;
  sink.on_path(path);
}

void Ros2Participant::Impl::take_paths(Endpoint endpoint) {
  take_each(endpoint, [&](std::span<const unsigned char> bytes) { handle_path(endpoint, bytes); });
}

// Of one batch, only the newest valid correction goes to the sink.
void Ros2Participant::Impl::take_corrections(Endpoint endpoint) {
  InputStats& stats = local.correction;
  PoseCorrection newest{};
  bool found = false;
  take_each(endpoint, [&](std::span<const unsigned char> bytes) {
    ++stats.received;
    PoseCorrection c{};
    const DecodeReport report =
        endpoint == Endpoint::tf_in
            ? decode_tf_correction(bytes, config.map_frame.data(), config.odom_frame.data(), c)
            : decode_pose_correction(bytes, config.map_frame.data(), c);
    if (report.status != DecodeStatus::ok) {
      count_refusal(stats, report.status);
      return;
    }
    const RosTime& floor = found ? newest.stamp : last_correction;
    if ((have_correction || found) && to_ns(c.stamp) <= to_ns(floor)) {
      ++stats.stale;
      return;
    }
    newest = c;
    found = true;
  });
  if (!found) return;
  ++stats.accepted;
  last_correction = newest.stamp;
  have_correction = true;
  sink.on_correction(newest);
}

void Ros2Participant::Impl::refuse(RequestKind kind, const DecodeReport& report) {
  RequestResult r;
  r.request_stamp = report.stamp;
  r.request_seq = request_seq;
  r.kind = kind;
  const TransportReason reason = reason_of(report.status);
  r.reason_code = static_cast<std::uint8_t>(reason);
  copy_text(r.reason, to_string(reason));
  switch (report.status) {
    case DecodeStatus::too_many_points:
      std::snprintf(r.message.data(), r.message.size(),
                    "the path has %" PRIu32 " poses; tclf takes at most %zu: thin it or split it",
                    report.count, kMaxPathPoses);
      break;
    case DecodeStatus::non_finite:
      std::snprintf(r.message.data(), r.message.size(),
                    "pose %" PRIu32 " has a NaN or infinite coordinate", report.index);
      break;
    case DecodeStatus::bad_value:
      std::snprintf(r.message.data(), r.message.size(),
                    "pose %" PRIu32
                    " (or the header) has nanosec >= 1e9 or a quaternion that "
                    "is not of unit length",
                    report.index);
      break;
    case DecodeStatus::unknown_frame:
      std::snprintf(r.message.data(), r.message.size(),
                    "frame_id \"%s\" (of the path or of pose %" PRIu32
                    ") is not ros2.map_frame "
                    "\"%s\"",
                    report.frame.data(), report.index, config.map_frame.data());
      break;
    default:
      std::snprintf(r.message.data(), r.message.size(),
                    "the path does not decode as nav_msgs/msg/Path (at pose %" PRIu32 ")",
                    report.index);
      break;
  }
  (void)outbox.post_result(r);  // in order with the sink's answers; a full queue is counted
}

void Ros2Participant::Impl::write(Endpoint endpoint, const void* sample, OutputStats& stats) {
  const dds_entity_t writer = entities[static_cast<std::size_t>(endpoint)];
  if (writer <= 0) return;
  if (dds_write(writer, sample) == DDS_RETCODE_OK) {
    ++stats.published;
  } else {
    ++stats.failed;
  }
}

void Ros2Participant::Impl::publish_results() {
  RequestResult result;
  while (outbox.take_result(result)) {
    encode_result(result, config.map_frame.data(), result_msg);
    write(Endpoint::results, &result_msg.msg, local.results);
  }
}

void Ros2Participant::Impl::publish_odometry() {
  OdometrySample sample;
  if (!outbox.take_odometry(sample)) return;  // no new sample: nothing to say (consumers see age)
  if (sample.stamp == RosTime{}) sample.stamp = ros_now();
  encode_odometry(sample, config.odom_frame.data(), config.base_frame.data(), odom_msg);
  write(Endpoint::odom, &odom_msg.msg, local.odom);
  if (config.publish_odom_tf == firmware::Ros2Switch::on) {
    encode_odom_tf(sample, config.odom_frame.data(), config.base_frame.data(), tf_msg);
    write(Endpoint::tf_out, &tf_msg.msg, local.tf);
  }
}

void Ros2Participant::Impl::poll_dds_status() {
  for (const Endpoint e :
       {Endpoint::timed_path, Endpoint::untimed_path, Endpoint::timed_path_append,
        Endpoint::untimed_path_append, Endpoint::tf_in, Endpoint::pose_in}) {
    const auto i = static_cast<std::size_t>(e);
    if (entities[i] <= 0) continue;
    InputStats& stats = stats_of(e);
    dds_sample_lost_status_t lost{};
    dds_sample_rejected_status_t rejected{};
    if (dds_get_sample_lost_status(entities[i], &lost) == DDS_RETCODE_OK) {
      stats.dds_lost = lost.total_count;
    }
    if (dds_get_sample_rejected_status(entities[i], &rejected) == DDS_RETCODE_OK) {
      stats.dds_rejected = rejected.total_count;
    }
    if (log_counters[i] != nullptr) {
      stats.dds_malformed = log_counters[i]->malformed.load(std::memory_order_relaxed);
      stats.dds_oversize = log_counters[i]->oversize.load(std::memory_order_relaxed);
    }
  }
  dds_publication_matched_status_t matched{};
  if (dds_get_publication_matched_status(entities[static_cast<std::size_t>(Endpoint::odom)],
                                         &matched) == DDS_RETCODE_OK) {
    local.matched_readers = matched.current_count;
  }
  local.results_dropped = outbox.results_dropped();
}

void Ros2Participant::Impl::add_transport_status() {
  const auto refused = [](const InputStats& s) {
    return s.too_many_points + s.non_finite + s.bad_value + s.unknown_frame + s.malformed +
           s.rate_limited + s.dds_malformed + s.dds_oversize;
  };
  const std::uint64_t total =
      refused(local.timed_path) + refused(local.untimed_path) + refused(local.correction);
  char name[2 * kNameCapacity];
  std::snprintf(name, sizeof name, "%s: ros2 transport", config.node_name.data());
  diag_msg.add_status(total > 0 ? DiagLevel::warn : DiagLevel::ok, name,
                      total > 0 ? "input refused or dropped (see values)" : "ok",
                      config.node_name.data());
  const struct {
    const char* key;
    const InputStats& s;
  } inputs[] = {{"timed_path", local.timed_path},
                {"untimed_path", local.untimed_path},
                {"correction", local.correction}};
  for (const auto& in : inputs) {
    char key[48];
    std::snprintf(key, sizeof key, "%s received/accepted/refused", in.key);
    diag_msg.add_valuef(key, "%" PRIu64 "/%" PRIu64 "/%" PRIu64, in.s.received, in.s.accepted,
                        refused(in.s));
  }
  diag_msg.add_valuef("results_dropped", "%" PRIu64, local.results_dropped);
}

// Each report the loop posted, with the loop's stamp; without one for two periods (a dead or
// starved loop, or none yet), a stale one once a period.
void Ros2Participant::Impl::publish_diagnostics(Clock::time_point now) {
  const auto period = std::chrono::milliseconds(config.diagnostics_period_ms);
  const bool fresh = outbox.take_diagnostics(diagnostics);
  if (fresh) {
    have_diagnostics = true;
    diagnostics_at = now;
  } else if (now - diagnostics_published_at < period ||
             (have_diagnostics && now - diagnostics_at <= 2 * period)) {
    return;
  }
  ControllerDiagnostics report = diagnostics;
  if (!fresh) report.stamp = ros_now();
  encode_controller_diagnostics(report, !fresh, config.node_name.data(), diag_msg);
  poll_dds_status();
  add_transport_status();
  write(Endpoint::diagnostics, &diag_msg.msg(), local.diagnostics);
  diagnostics_published_at = now;
}

void Ros2Participant::Impl::share_stats() {
  const std::lock_guard lock(stats_mutex);
  shared = local;
}

// One schedule, the loop's: LoopFeed posts odometry and diagnostics at their periods on the loop
// clock, and this thread publishes each post it finds. It looks twice per the shorter period, so
// that a post is taken before the next one replaces it, and at once when DDS input arrives.
void Ros2Participant::Impl::run() {
  const dds_duration_t poll =
      DDS_USECS(500 * std::min(config.odom_period_ms, config.diagnostics_period_ms));
  while (!stop_requested.load(std::memory_order_acquire)) {
    dds_waitset_wait(waitset, nullptr, 0, poll);
    ++local.wakeups;
    for (const Endpoint e : {Endpoint::timed_path, Endpoint::untimed_path,
                             Endpoint::timed_path_append, Endpoint::untimed_path_append}) {
      take_paths(e);
    }
    if (entities[static_cast<std::size_t>(Endpoint::tf_in)] > 0) take_corrections(Endpoint::tf_in);
    if (entities[static_cast<std::size_t>(Endpoint::pose_in)] > 0) {
      take_corrections(Endpoint::pose_in);
    }
    publish_results();
    publish_odometry();
    publish_diagnostics(Clock::now());
    share_stats();
  }
  poll_dds_status();
  share_stats();
}

// ---------------------------------------------------------------------------- the public class

Ros2Participant::Ros2Participant(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Ros2Participant::~Ros2Participant() { stop(); }

std::expected<std::unique_ptr<Ros2Participant>, Error> Ros2Participant::create(
    const firmware::Ros2Config& config, ReferenceSink& sink, Outbox& outbox) {
  auto impl = std::make_unique<Impl>(config, sink, outbox);
  if (auto made = impl->create_entities(); !made) return Unexpected(made.error());
  return std::unique_ptr<Ros2Participant>(new Ros2Participant(std::move(impl)));
}

std::expected<void, Error> Ros2Participant::start() {
  if (impl_->thread.joinable()) {
    return Unexpected(Error::make(ErrorCode::invalid_argument, "already started"));
  }
  impl_->stop_requested.store(false, std::memory_order_release);
  impl_->thread = std::thread([impl = impl_.get()] { impl->run(); });
  return {};
}

void Ros2Participant::stop() {
  if (!impl_ || !impl_->thread.joinable()) return;
  impl_->stop_requested.store(true, std::memory_order_release);
  dds_waitset_set_trigger(impl_->waitset, true);
  impl_->thread.join();
  dds_waitset_set_trigger(impl_->waitset, false);
}

Ros2Stats Ros2Participant::stats() const {
  const std::lock_guard lock(impl_->stats_mutex);
  return impl_->shared;
}

const char* Ros2Participant::dds_topic(Endpoint endpoint) const {
  const auto i = static_cast<std::size_t>(endpoint);
  return impl_->entities[i] > 0 ? impl_->dds_topics[i].data() : "";
}

}  // namespace tclf::ros2
