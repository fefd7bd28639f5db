// The request flood of tclf-loop-latency (request_flood.hpp).
#include "request_flood.hpp"

#include <sched.h>
#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <limits>

#include "tclf/firmware/localization/localization_config.hpp"
#include "tclf/hal/monotonic_clock.hpp"

namespace tclf::bench {

namespace {

using firmware::ReferenceRequest;
using firmware::RequestKind;
using firmware::StartMode;

constexpr std::size_t kPathPoints = 100;  // 5 m at 0.05 m
constexpr double kPathStepM = 0.05;
constexpr std::size_t kTimedPoints = 50;  // 5 m at 0.1 m, 0.2 s apart
constexpr double kTimedStepS = 0.2;
constexpr std::uint64_t kCorrectionEvery = 10;  // turns

// n points along an arc of curvature kappa [1/m] from pose, step_m apart.
void arc(ReferenceRequest& rq, const std::array<double, 3>& pose, double kappa, double step_m,
         std::size_t n) {
  rq.kind = RequestKind::path;
  rq.count = n;
  for (std::size_t i = 0; i < n; ++i) {
    const double s = static_cast<double>(i) * step_m;
    const double th = pose[2] + kappa * s;
    const double x = pose[0] + (std::sin(th) - std::sin(pose[2])) / kappa;
    const double y = pose[1] - (std::cos(th) - std::cos(pose[2])) / kappa;
    rq.points_path[i] = {x, y};
  }
}

// Timed waypoints on a straight line from pose at speed_mps.
void timed_line(ReferenceRequest& rq, const std::array<double, 3>& pose, double speed_mps) {
  rq.kind = RequestKind::timed;
  rq.count = kTimedPoints;
  for (std::size_t i = 0; i < kTimedPoints; ++i) {
    const double t = static_cast<double>(i) * kTimedStepS;
    const double s = speed_mps * t;
    rq.points_timed[i] = {t, pose[0] + s * std::cos(pose[2]), pose[1] + s * std::sin(pose[2]), 0.0,
                          false};
  }
}

void sleep_until(std::int64_t deadline_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(deadline_ns % 1'000'000'000);
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace

RequestFlood::RequestFlood(const firmware::FirmwareConfig& config,
                           firmware::ReferenceChannel& references,
                           firmware::CorrectionChannel* corrections, LoopViewExchange& view,
                           double requests_per_s)
    : request_(std::make_unique<ReferenceRequest>()),
      view_(&view),
      period_ns_(std::llround(1e9 / requests_per_s)) {
  auto service = firmware::ReferenceService::create(config, references);
  if (!service) {
    std::fprintf(stderr, "tclf-loop-latency: reference service: %s\n", service.error().text.data());
    return;
  }
  service_ = std::make_unique<firmware::ReferenceService>(std::move(*service));
  if (corrections != nullptr) {
    corrections_ = std::make_unique<firmware::CorrectionService>(
        firmware::localization_params(config.localization, config.loop.period_ms), *corrections);
  }
}

RequestFlood::~RequestFlood() { stop(); }

bool RequestFlood::start() {
  pthread_attr_t attr;
  ::pthread_attr_init(&attr);
  // Core's builders need about 64 KB of stack (reference_service.hpp); the request lives on the
  // heap. SCHED_OTHER explicitly: a thread inherits its creator's SCHED_FIFO otherwise.
  ::pthread_attr_setstacksize(&attr, 512 * 1024);
  ::pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
  ::pthread_attr_setschedpolicy(&attr, SCHED_OTHER);
  sched_param normal{};
  ::pthread_attr_setschedparam(&attr, &normal);
  stop_.store(false, std::memory_order_relaxed);
  running_ = ::pthread_create(&thread_, &attr, &RequestFlood::thread_main, this) == 0;
  ::pthread_attr_destroy(&attr);
  return running_;
}

void RequestFlood::stop() {
  if (!running_) return;
  stop_.store(true, std::memory_order_release);
  ::pthread_join(thread_, nullptr);
  running_ = false;
}

void* RequestFlood::thread_main(void* self) {
  static_cast<RequestFlood*>(self)->run();
  return nullptr;
}

void RequestFlood::run() {
  hal::MonotonicClock clock;
  const std::int64_t start_ns = clock.now_ns();
  LoopView view;
  for (std::uint64_t k = 0; !stop_.load(std::memory_order_acquire); ++k) {
    const std::int64_t due_ns = start_ns + static_cast<std::int64_t>(k) * period_ns_;
    if (clock.now_ns() > due_ns + period_ns_) {
      ++counters_.late_turns;
    } else {
      sleep_until(due_ns);
    }
    if (auto fresh = view_->take(view_slot_)) view_slot_ = *fresh;
    view = view_->slot(view_slot_);
    if (!view.valid) continue;  // no cycle yet: nothing to plan from
    turn(k, view);
    if (corrections_ != nullptr && k % kCorrectionEvery == 0)
      correction(k / kCorrectionEvery, view);
  }
  counters_.elapsed_s = static_cast<double>(clock.now_ns() - start_ns) * 1e-9;
}

void RequestFlood::turn(std::uint64_t k, const LoopView& view) {
  ReferenceRequest& rq = *request_;
  rq.mode = StartMode::replace;
  rq.sequence = ++sequence_;
  rq.trajectory_id = sequence_;
  rq.cruise_mps = 0.5;
  rq.end_mps = 0.0;
  const double left_or_right = (k / 8) % 2 == 0 ? 0.1 : -0.1;  // 10 m radius
  switch (k % 8) {
    case 0:
    case 4:
      arc(rq, view.pose, left_or_right, kPathStepM, kPathPoints);
      break;
    case 2:
    case 6:
      timed_line(rq, view.pose, 0.5);
      break;
    case 1:
      arc(rq, view.pose, left_or_right, kPathStepM, kPathPoints);
      rq.cruise_mps = 1.5;  // above v_max
      break;
    case 3:
      timed_line(rq, view.pose, 2.0);  // above v_max
      break;
    case 5:
      arc(rq, view.pose, 5.0, kPathStepM, kPathPoints);  // 0.2 m radius: v_min / r > yaw_rate_max
      break;
    default:
      timed_line(rq, view.pose, 0.5);
      rq.points_timed[kTimedPoints / 2].x_m = std::numeric_limits<double>::quiet_NaN();
      break;
  }
  const firmware::ReferenceAnswer answer = service_->submit(rq);
  ++counters_.submitted;
  if (answer) {
    ++counters_.accepted;
    ++(rq.kind == RequestKind::path ? counters_.accepted_path : counters_.accepted_timed);
  } else {
    ++counters_.refused;
    ++counters_.refused_by_reason[static_cast<std::uint8_t>(answer.error().reason)];
  }
}

void RequestFlood::correction(std::uint64_t c, const LoopView& view) {
  firmware::PoseCorrection pc;
  pc.stamp_ns = view.now_ns;
  pc.map_pose = {view.pose[0], view.pose[1], view.pose[2]};
  const double var_pos = 0.05 * 0.05;
  pc.covariance = {var_pos, 0.0, 0.0, var_pos, 0.0, 0.02 * 0.02};
  pc.sequence = ++correction_sequence_;
  if (c % 3 == 1) pc.stamp_ns -= 5'000'000'000;  // older than max_age_ms: too_old in the loop
  if (c % 3 == 2) pc.covariance[0] = -var_pos;   // bad_covariance, off-thread
  ++counters_.corrections_submitted;
  if (corrections_->submit(pc) != firmware::CorrectionRefusal::none) {
    ++counters_.corrections_refused_off_thread;
  }
}

}  // namespace tclf::bench
