#include "tclf/ros2/loop_feed.hpp"

#include <algorithm>
#include <cstdio>

#include "tclf/firmware/drive_profile.hpp"
#include "tclf/firmware/faults.hpp"
#include "tclf/hal/clock.hpp"
#include "tclf/protocol/faults.hpp"

namespace tclf::ros2 {

namespace {

// The reasons of an ordinary stop (the trajectory ended, the supervisor disabled): reported in
// the state, not listed as faults.
constexpr std::uint32_t kOrdinaryStops =
    firmware::fault_bit::trajectory_end | firmware::fault_bit::disabled;

// Faults that concern the drives.
constexpr std::uint32_t kDriveFaults =
    firmware::fault_bit::drive_fault | firmware::fault_bit::drive_status_timeout |
    firmware::fault_bit::drive_status_e2e | firmware::fault_bit::drive_not_neutral;

DiagLevel level_of(firmware::ControllerState state) {
  switch (state) {
    case firmware::ControllerState::fault:
      return DiagLevel::error;
    case firmware::ControllerState::stopping:
      return DiagLevel::warn;
    case firmware::ControllerState::idle:
    case firmware::ControllerState::tracking:
      return DiagLevel::ok;
  }
  return DiagLevel::error;
}

// What planar wheel odometry does not measure (z, roll, pitch and their rates): a variance that
// tells a 3-D fuser to ignore it.
constexpr double kNotMeasured = 1e6;

// A 6 × 6 diagonal (x, y, z, roll, pitch, yaw) from a planar one (x, y, yaw).
std::array<double, 6> planar_diagonal(const std::array<double, 3>& d) {
  return {d[0], d[1], kNotMeasured, kNotMeasured, kNotMeasured, d[2]};
}

// text + " 0x" + 8 hex digits + " node " + decimal, without printf (loop thread).
void drive_detail(Text& out, const char* fault, std::uint32_t code, std::uint8_t node) {
  std::size_t n = 0;
  const auto put = [&](char c) {
    if (n + 1 < out.size()) out[n++] = c;
  };
  for (const char* p = fault; *p != '\0'; ++p) put(*p);
  for (const char c : {' ', 'c', 'o', 'd', 'e', ' ', '0', 'x'}) put(c);
  for (int shift = 28; shift >= 0; shift -= 4) put("0123456789abcdef"[(code >> shift) & 0xFU]);
  for (const char c : {' ', 'n', 'o', 'd', 'e', ' '}) put(c);
  if (node >= 100) put(static_cast<char>('0' + node / 100));
  if (node >= 10) put(static_cast<char>('0' + (node / 10) % 10));
  put(static_cast<char>('0' + node % 10));
  out[n] = '\0';
}

}  // namespace

LoopFeed::LoopFeed(const firmware::FirmwareConfig& config, const firmware::ControlLoop& loop,
                   Outbox& outbox, LatestValue<LoopOdometry>& odometry, RosClock clock,
                   firmware::CycleObserver* next)
    : loop_(&loop),
      outbox_(&outbox),
      odometry_(&odometry),
      next_(next),
      clock_(clock),
      odom_period_ns_(hal::ms_to_ns(config.ros2.odom_period_ms)),
      diagnostics_period_ns_(hal::ms_to_ns(config.ros2.diagnostics_period_ms)),
      certified_(config.safety.region == firmware::RegionMode::certified),
      pose_variance_(planar_diagonal(config.ros2.odom_pose_variance)),
      twist_variance_(planar_diagonal(config.ros2.odom_twist_variance)) {
  // Start-up: the texts that do not change while the loop runs.
  copy_text(diagnostics_.certificate, firmware::to_string(config.safety.region));
  char detail[kTextCapacity];
  std::snprintf(detail, sizeof detail,
                certified_ ? "alpha_max = %g: W checked against this config at start-up"
                           : "alpha_max = %g: W unknown (safety.region = \"uncertified\")",
                config.safety.alpha_max);
  copy_text(diagnostics_.certificate_detail, detail);
  copy_text(diagnostics_.drive_profile, firmware::to_string(config.drive.profile));
  diagnostics_.loop.period_ns = loop.period_ns();
}

void LoopFeed::on_cycle(const firmware::CycleTiming& timing) {
  const firmware::CycleReport& r = loop_->last_report();
  latency_max_ns_ = std::max(latency_max_ns_, timing.wake_latency_ns());
  compute_max_ns_ = std::max(compute_max_ns_, timing.work_ns());
  if (!started_) {
    next_odom_ns_ = r.now_ns;
    next_diagnostics_ns_ = r.now_ns;
    started_ = true;
  }
  const firmware::Pose2d& odom = loop_->odometry().pose();
  odometry_->post({r.now_ns, odom, true});
  if (r.now_ns >= next_odom_ns_) {
    post_odometry(r);
    next_odom_ns_ = std::max(next_odom_ns_ + odom_period_ns_, r.now_ns);
  }
  if (r.now_ns >= next_diagnostics_ns_) {
    post_diagnostics(r);
    next_diagnostics_ns_ = std::max(next_diagnostics_ns_ + diagnostics_period_ns_, r.now_ns);
  }
  if (next_ != nullptr) next_->on_cycle(timing);
}

void LoopFeed::post_odometry(const firmware::CycleReport& r) {
  const firmware::DiffDriveOdometry& odometry = loop_->odometry();
  OdometrySample sample;
  sample.stamp = clock_.to_ros(r.now_ns);
  sample.x_m = odometry.pose().x_m;
  sample.y_m = odometry.pose().y_m;
  sample.heading_rad = odometry.pose().theta_rad;
  sample.v_mps = odometry.linear_mps();
  sample.omega_radps = odometry.angular_radps();
  sample.pose_variance = pose_variance_;
  sample.twist_variance = twist_variance_;
  outbox_->post_odometry(sample);
}

void LoopFeed::post_diagnostics(const firmware::CycleReport& r) {
  ControllerDiagnostics& d = diagnostics_;
  d.stamp = clock_.to_ros(r.now_ns);
  copy_text(d.state, firmware::to_string(r.state));
  d.state_level = level_of(r.state);
  d.fault_count = 0;
  const std::uint32_t faults = r.reasons & ~kOrdinaryStops;
  for (const protocol::FaultInfo& row : protocol::kFaultTable) {
    if (row.word != protocol::FaultWord::fault || (faults & protocol::mask_of(row)) == 0) continue;
    if (d.fault_count < d.faults.size()) copy_text(d.faults[d.fault_count++], row.name);
  }
  const bool outside_w = (r.status & firmware::status_bit::outside_certified_region) != 0;
  d.certificate_level = certified_ && !outside_w ? DiagLevel::ok : DiagLevel::warn;
  fill_drive(r);
  const firmware::LoopStats& stats = loop_->stats();
  d.loop.latency_max_ns = latency_max_ns_;
  d.loop.compute_max_ns = compute_max_ns_;
  d.loop.cycles = stats.cycles;
  d.loop.overruns = stats.overruns;
  latency_max_ns_ = 0;
  compute_max_ns_ = 0;
  outbox_->post_diagnostics(d);
}

void LoopFeed::fill_drive(const firmware::CycleReport& r) {
  ControllerDiagnostics& d = diagnostics_;
  const firmware::LoopStats& stats = loop_->stats();
  const bool active = (r.reasons & kDriveFaults) != 0;
  d.drive_level = active ? DiagLevel::error : DiagLevel::ok;
  if (stats.drive_fault == 0) {
    copy_text(d.drive_status, active ? "fault" : "ok");
    copy_text(d.drive_detail, "");
    return;
  }
  // The last fault a drive reported (it stays in the stats after a reset).
  const char* fault =
      firmware::drive::to_string(static_cast<firmware::drive::DriveFault>(stats.drive_fault));
  copy_text(d.drive_status, active ? fault : "ok");
  drive_detail(d.drive_detail, fault, stats.drive_fault_code, stats.drive_fault_node);
}

}  // namespace tclf::ros2
