#pragma once
// The control loop: one object built at start-up by create() (which may allocate), then cycle()
// once per period, which never allocates, blocks, throws or writes a file.
//
// Each cycle: drain received frames (decode, E2E check per message), update the odometry, step
// the state machine, run the controller (a std::variant over constraint × controller, no RTTI),
// limit the rate of change inside U, convert (v, ω) to wheel speeds, encode, decode the encoded
// frame again and check G(x, u_decoded) ≤ 0 (shrinking toward 0 if not), send, push telemetry.
#include <array>
#include <atomic>
#include <cstdint>
#include <expected>
#include <memory>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/firmware/odometry.hpp"
#include "tclf/firmware/plant.hpp"
#include "tclf/firmware/reference/reference_channel.hpp"
#include "tclf/firmware/state_machine.hpp"
#include "tclf/firmware/telemetry.hpp"
#include "tclf/firmware/validated_config.hpp"
#include "tclf/hal/can_bus.hpp"
#include "tclf/hal/clock.hpp"

namespace tclf::firmware {

class CycleObserver;  // tclf/firmware/runner.hpp

// Fixed-bin histogram of durations: kBins bins of kBinNs each, plus one overflow bin. No heap.
class DurationHistogram {
 public:
  static constexpr int kBins = 250;
  static constexpr std::int64_t kBinNs = 4'000;  // 4 µs bins: 0 .. 1 ms, then overflow

  void add(std::int64_t duration_ns);
  // Upper edge of the bin holding the given quantile (0..1); max_ns() for the overflow bin.
  [[nodiscard]] std::int64_t quantile_ns(double quantile) const;
  [[nodiscard]] std::int64_t max_ns() const { return max_ns_; }
  [[nodiscard]] std::uint64_t count() const { return count_; }
  [[nodiscard]] double mean_ns() const;

 private:
  std::array<std::uint64_t, kBins + 1> bins_{};
  std::uint64_t count_ = 0;
  std::int64_t max_ns_ = 0;
  double sum_ns_ = 0.0;
};

struct LoopStats {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;  // cycles that ended after the next deadline
  std::uint32_t overruns_in_row = 0;
  std::uint64_t skipped_periods = 0;  // deadlines dropped to catch up after an overrun
  DurationHistogram wake_latency;     // actual − planned wake-up (run() only)
  DurationHistogram compute;          // cycle() duration
  std::uint64_t frames_received = 0;
  std::uint64_t frames_ignored = 0;  // ids we do not listen to
  std::uint64_t decode_errors = 0;
  std::uint64_t e2e_wrong_crc = 0;  // discarded
  std::uint64_t e2e_repeated = 0;
  std::uint64_t e2e_wrong_sequence = 0;
  std::uint64_t e2e_lost = 0;  // ok_some_lost events
  std::uint64_t frames_sent = 0;
  std::uint64_t send_failures = 0;
  std::uint64_t commands_shrunk = 0;    // decoded command outside U, shrunk toward 0
  std::uint64_t odometry_rejected = 0;  // implausible tick jumps
  std::uint64_t telemetry_dropped = 0;
  std::uint64_t enables_rejected = 0;
  // The last fault a drive profile reported (drive_profile.hpp DriveFault; 0 = none yet), with
  // its EMCY error code / SDO abort code / ODrive axis error and node ID: print_stats shows it.
  std::uint8_t drive_fault = 0;
  std::uint32_t drive_fault_code = 0;
  std::uint8_t drive_fault_node = 0;
};

struct CycleReport {
  std::int64_t now_ns = 0;
  ControllerState state = ControllerState::idle;
  std::uint32_t reasons = fault_bit::none;  // fault_bit
  std::uint32_t status = 0;                 // status_bit
  double t_s = 0.0;                         // trajectory time
  std::array<double, 3> pose{};             // pose (map frame with [localization], else odometry)
  std::array<double, 3> error{};            // e = x − x_d (e3 wrapped)
  double lyapunov_v = 0.0;
  std::array<double, 2> command{};      // (v [m/s], ω [rad/s]) sent, as decoded
  std::array<double, 2> wheel_radps{};  // (left, right) sent, as decoded
  double constraint_g = 0.0;            // G(x, u) of the command sent, ≤ 0
  bool command_sent = false;
  std::int64_t compute_ns = 0;
  ReferenceStatus reference;        // the active reference, the last request's answer
  LocalizationStatus localization;  // [localization]: corrections accepted and refused
};

// The longest controlled stop [s]: the rate limiter (accel_mps2, yaw_accel_radps2, jerk_mps3)
// ramps each component of u to zero from the largest value the active constraint U allows, on
// one straight segment; 1 s more for the drives to report rest.
[[nodiscard]] double controlled_stop_bound_s(const LimitsConfig& limits,
                                             const ConstraintVariant& constraint);

class ControlLoop {
 public:
  // Start-up: the stages and their buffers around the plant build() made from the validated
  // config (bootstrap.hpp); the loop takes the plant's drive profile over. Validates nothing.
  static std::expected<ControlLoop, tclf::Error> create(const ValidatedConfig& validated,
                                                        Plant&& plant, hal::CanBus& bus,
                                                        hal::Clock& clock, TelemetrySink* sink);
  ControlLoop(ControlLoop&&) noexcept;
  ControlLoop& operator=(ControlLoop&&) noexcept;
  ControlLoop(const ControlLoop&) = delete;
  ControlLoop& operator=(const ControlLoop&) = delete;
  ~ControlLoop();

  // One period. Uses clock.now_ns().
  CycleReport cycle();

  // Periodic loop on absolute deadlines (PeriodicRunner, runner.hpp) until stop_requested; then
  // a controlled stop: zero commands until the chair is at rest (bounded), then returns. The
  // observer (optional, must not block or allocate) sees every cycle, the stopping ones too.
  void run(const std::atomic<bool>& stop_requested, CycleObserver* observer = nullptr);

  // Request a controlled stop from inside the process (as a supervisor disable would).
  void request_stop();

  [[nodiscard]] ControllerState state() const;
  [[nodiscard]] const LoopStats& stats() const;
  [[nodiscard]] const CycleReport& last_report() const;
  [[nodiscard]] std::int64_t period_ns() const;
  // The wheel odometry (odom frame, REP 105) as of the last cycle: pose and twist, without the
  // map corrections that last_report().pose carries with [localization]. Read it in the loop's
  // thread (an observer's on_cycle) or while the loop is not running.
  [[nodiscard]] const DiffDriveOdometry& odometry() const;
  // Where a ReferenceService (reference_service.hpp, off this thread) hands run-time
  // references to the loop; valid as long as the loop.
  [[nodiscard]] ReferenceChannel& reference_channel();
  // Where a localizer (off this thread, through CorrectionService) hands pose corrections to
  // the loop; null when [localization] mode = "off". Valid as long as the loop.
  [[nodiscard]] CorrectionChannel* correction_channel();

  // Write the loop stats in a form a person reads (start-up/exit only: uses stdio).
  void print_stats(std::FILE* out) const;

  struct Impl;

 private:
  explicit ControlLoop(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace tclf::firmware
