#include "tclf/firmware/control_loop.hpp"

#include <sys/random.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <limits>
#include <numbers>
#include <variant>

#include "tclf/firmware/loop_stages.hpp"
#include "tclf/firmware/runner.hpp"

namespace tclf::firmware {

namespace {

// Where this run's challenge sequence starts (FreshnessChallenge): the kernel's random pool,
// mixed with the start-up time in case the pool is not ready this early in boot.
std::uint16_t start_up_challenge_seed(hal::TimeNs now_ns) {
  std::uint16_t random = 0;
  if (getrandom(&random, sizeof random, GRND_NONBLOCK) != static_cast<ssize_t>(sizeof random)) {
    random = 0;
  }
  const auto t = static_cast<std::uint64_t>(now_ns);
  return static_cast<std::uint16_t>(random ^ t ^ (t >> 16U) ^ (t >> 32U) ^ (t >> 48U));
}

}  // namespace

struct ControlLoop::Impl {
  Impl(const FirmwareConfig& cfg, hal::CanBus& can, hal::Clock& clk, TelemetrySink* sink,
       drive::DriveProfileVariant drive_profile, UpdateStage update_stage)
      : config(cfg),
        clock(&clk),
        drive(std::move(drive_profile)),
        out(can, clk, stats),
        reader(cfg, can, stats),
        updater(std::move(update_stage)),
        writer(cfg),
        publisher(cfg, sink, clk.now_ns()),
        period_ns(hal::ms_to_ns(cfg.loop.period_ms)) {}

  FirmwareConfig config;
  hal::Clock* clock;
  LoopStats stats{};
  drive::DriveProfileVariant drive;
  BusWriter out;
  ReadStage reader;
  UpdateStage updater;
  WriteStage writer;
  PublishStage publisher;
  std::int64_t period_ns;
  bool overruns_fault = false;            // set by run() from the runner
  std::int64_t last_wake_latency_ns = 0;  // set by run() before each cycle
  CycleReport report{};

  CycleReport cycle();
  void count(const Cycle& c);
  CycleReport report_of(const Cycle& c) const;
};

// read → update → write → publish, one Cycle through them.
CycleReport ControlLoop::Impl::cycle() {
  Cycle c;
  c.now_ns = clock->now_ns();
  c.wake_latency_ns = last_wake_latency_ns;
  c.loop_faults.set(FaultId::overruns, overruns_fault);
  c.loop_faults.set(FaultId::bus_off, out.take_error());  // a send error since the last cycle
  c.in = reader.read(c.now_ns, updater.state_machine().challenge(), drive);
  c.cmd = updater.update(c.in, c.loop_faults);

  const std::uint64_t failures_before = stats.send_failures;
  c.sent = writer.write(c.cmd, updater.constraint(), c.now_ns, drive, out);
  c.command_sent = stats.send_failures == failures_before;
  updater.after_write(c.sent, c.cmd);
  c.compute_ns = clock->now_ns() - c.now_ns;

  count(c);
  publisher.publish(c, stats, out);
  report = report_of(c);
  ++stats.cycles;
  return report;
}

// The loop's counters of what the cycle did (those publish reads included).
void ControlLoop::Impl::count(const Cycle& c) {
  if (c.cmd.enable_requested && !c.cmd.entered_tracking) ++stats.enables_rejected;
  if (c.cmd.drive_fault != drive::DriveFault::none) {
    stats.drive_fault = static_cast<std::uint8_t>(c.cmd.drive_fault);
    stats.drive_fault_code = c.cmd.drive_fault_code;
    stats.drive_fault_node = c.cmd.drive_fault_node;
  }
  stats.odometry_rejected = updater.odometry().rejected_count();
  if (c.sent.shrunk) ++stats.commands_shrunk;
  stats.compute.add(c.compute_ns);
}

CycleReport ControlLoop::Impl::report_of(const Cycle& c) const {
  CycleReport r;
  r.now_ns = c.now_ns;
  r.state = c.cmd.state;
  r.reasons = c.cmd.reasons;
  r.status = c.cmd.status;
  r.t_s = c.cmd.t_s;
  r.pose = {c.cmd.x(0), c.cmd.x(1), updater.pose().theta_rad};
  r.error = {c.cmd.e(0), c.cmd.e(1), c.cmd.e(2)};
  r.lyapunov_v = c.cmd.lyapunov_v;
  r.command = {c.sent.u_sent(0), c.sent.u_sent(1)};
  r.wheel_radps = {c.sent.wheels.left_radps, c.sent.wheels.right_radps};
  r.constraint_g = c.sent.constraint_g;
  r.command_sent = c.command_sent;
  r.compute_ns = c.compute_ns;
  r.reference = c.cmd.reference;
  r.localization = c.cmd.localization;
  return r;
}

// ---------------------------------------------------------------------------------------------

ControlLoop::ControlLoop(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ControlLoop::ControlLoop(ControlLoop&&) noexcept = default;
ControlLoop& ControlLoop::operator=(ControlLoop&&) noexcept = default;
ControlLoop::~ControlLoop() = default;

std::expected<ControlLoop, tclf::Error> ControlLoop::create(const ValidatedConfig& validated,
                                                            Plant&& plant, hal::CanBus& bus,
                                                            hal::Clock& clock,
                                                            TelemetrySink* sink) {
  UpdateStage update =
      UpdateStage::create(validated, plant, start_up_challenge_seed(clock.now_ns()));
  return ControlLoop(std::make_unique<Impl>(validated.config(), bus, clock, sink,
                                            std::move(plant.drive()), std::move(update)));
}

CycleReport ControlLoop::cycle() { return impl_->cycle(); }

void ControlLoop::request_stop() { impl_->updater.request_stop(); }

void ControlLoop::run(const std::atomic<bool>& stop_requested, CycleObserver* observer) {
  Impl& s = *impl_;
  // The loop's own accounting runs first, then the caller's observer sees the same cycle.
  struct Accounting final : CycleObserver {
    Accounting(Impl& impl, CycleObserver* then) : loop(impl), next(then) {}
    void on_cycle(const CycleTiming& timing) override {
      if (timing.overran) ++loop.stats.overruns;
      loop.stats.skipped_periods += timing.skipped_periods;
      // Raised in the next cycle.
      loop.overruns_fault =
          overruns_fault(timing.overruns_in_row, loop.config.safety.overruns_to_fault);
      loop.stats.overruns_in_row = timing.overruns_in_row;
      if (next != nullptr) next->on_cycle(timing);
    }
    Impl& loop;
    CycleObserver* next;
  };
  Accounting accounting(s, observer);
  PeriodicRunner runner(*s.clock, s.period_ns);
  auto one_period = [&] {
    (void)runner.run_cycle(
        [&s](const CycleTiming& timing) {
          s.last_wake_latency_ns = timing.wake_latency_ns();
          s.stats.wake_latency.add(s.last_wake_latency_ns);
          (void)s.cycle();
        },
        &accounting);
  };
  runner.start();
  while (!stop_requested.load(std::memory_order_acquire)) {
    one_period();
  }
  // Controlled stop: ramp to zero inside the limits, bounded by the worst-case ramp time.
  s.updater.request_stop();
  const double stop_s = controlled_stop_bound_s(s.config.limits, s.updater.constraint());
  const auto max_cycles =
      static_cast<std::int64_t>(stop_s * 1e9 / static_cast<double>(s.period_ns));
  for (std::int64_t i = 0; i < max_cycles; ++i) {
    one_period();
    const ControllerState state = s.updater.state_machine().state();
    if ((state == ControllerState::idle || state == ControllerState::fault) &&
        (s.updater.u_prev().array() == 0.0).all()) {
      break;
    }
  }
}

double controlled_stop_bound_s(const LimitsConfig& limits, const ConstraintVariant& constraint) {
  // The firmware's constraint models do not depend on x.
  const Vec<2> extent =
      std::visit([](const auto& c) { return input_extent(c, Vec<3>::Zero()); }, constraint);
  double v_s = extent(0) / limits.accel_mps2;
  if (limits.jerk_mps3 > 0.0) {
    // Turning the acceleration from +a to −a at the jerk limit takes 2a/j, during which the
    // speed grows by at most a²/j more.
    const double a = limits.accel_mps2;
    v_s += 2.0 * a / limits.jerk_mps3 + a / limits.jerk_mps3;
  }
  const double w_s = extent(1) / limits.yaw_accel_radps2;
  return std::max(v_s, w_s) + 1.0;
}

ControllerState ControlLoop::state() const { return impl_->updater.state_machine().state(); }
const LoopStats& ControlLoop::stats() const { return impl_->stats; }
const CycleReport& ControlLoop::last_report() const { return impl_->report; }
std::int64_t ControlLoop::period_ns() const { return impl_->period_ns; }
const DiffDriveOdometry& ControlLoop::odometry() const { return impl_->updater.odometry(); }
ReferenceChannel& ControlLoop::reference_channel() { return impl_->updater.reference_channel(); }
CorrectionChannel* ControlLoop::correction_channel() { return impl_->updater.correction_channel(); }

void ControlLoop::print_stats(std::FILE* out) const {
  const LoopStats& st = impl_->stats;
  std::fprintf(out,
               "tclf loop: %" PRIu64 " cycles, %" PRIu64 " overruns (%" PRIu64
               " periods skipped), final state %s\n",
               st.cycles, st.overruns, st.skipped_periods, to_string(state()));
  std::fprintf(out,
               "  wake-up latency: mean %.1f us, p50 <= %.0f us, p99 <= %.0f us, p99.9 <= %.0f us, "
               "max %.1f us\n",
               st.wake_latency.mean_ns() / 1e3,
               static_cast<double>(st.wake_latency.quantile_ns(0.5)) / 1e3,
               static_cast<double>(st.wake_latency.quantile_ns(0.99)) / 1e3,
               static_cast<double>(st.wake_latency.quantile_ns(0.999)) / 1e3,
               static_cast<double>(st.wake_latency.max_ns()) / 1e3);
  std::fprintf(out, "  compute: mean %.1f us, p99 <= %.0f us, max %.1f us\n",
               st.compute.mean_ns() / 1e3, static_cast<double>(st.compute.quantile_ns(0.99)) / 1e3,
               static_cast<double>(st.compute.max_ns()) / 1e3);
  std::fprintf(out,
               "  frames: %" PRIu64 " in, %" PRIu64 " out, %" PRIu64 " send failures, %" PRIu64
               " decode errors (%" PRIu64 " wrong CRC), %" PRIu64 " repeated, %" PRIu64
               " wrong sequence\n",
               st.frames_received, st.frames_sent, st.send_failures, st.decode_errors,
               st.e2e_wrong_crc, st.e2e_repeated, st.e2e_wrong_sequence);
  std::fprintf(out,
               "  commands shrunk for quantisation: %" PRIu64 ", odometry jumps rejected: %" PRIu64
               ", telemetry dropped: %" PRIu64 ", enables refused: %" PRIu64 "\n",
               st.commands_shrunk, st.odometry_rejected, st.telemetry_dropped, st.enables_rejected);
  if (st.drive_fault != 0) {
    std::fprintf(out, "  last drive fault: %s, code 0x%08" PRIX32 ", node %u\n",
                 drive::to_string(static_cast<drive::DriveFault>(st.drive_fault)),
                 st.drive_fault_code, static_cast<unsigned>(st.drive_fault_node));
  }
  drive::print_notes(impl_->drive, out);
}

}  // namespace tclf::firmware
