// tclf-loop-latency: see kUsage.
// The firmware's own ControlLoop::run() (PeriodicRunner: MonotonicClock, clock_nanosleep
// TIMER_ABSTIME, catch-up after overruns) in real time, after the firmware's own RealTimeSetup
// (mlockall + stack prefault, timer slack, [loop] cpu, PM QoS 0 µs on /dev/cpu_dma_latency,
// SCHED_FIFO [loop] rt_priority), on the in-process virtual bus with the simulated drive polled by
// the cycle observer, so no bus or second process is measured. The observer records, per cycle,
// the wake-up latency (actual − planned wake) and the work time of the cycle.
// Against cyclictest (rt-tests) at the same period, priority and CPU, in alternating blocks of B
// seconds (ABBA order), S seconds per rate and program: the machine's noise lands on both. Per
// block the ratios ours / cyclictest; over the blocks their spread, and the pooled percentiles.
// In the middle of each block the same runner with no work ("bare runner") separates what the
// runner costs from what the loop's work between wake-ups costs (its cache and TLB footprint).
// At 1 kHz and 100 Hz. Prints a table, writes DIR/loop_latency.json.
// --requests-per-s N: each block's loop part runs twice, without requests and with a thread at
// normal priority submitting N run-time references per second (and pose corrections) through the
// firmware's ReferenceService and CorrectionService (request_flood.hpp), the two in ABBA order
// over the blocks; [localization] mode = "report" in both, so corrections have a channel. The
// loop's own figures (and the comparison with cyclictest) are those without requests; the flood's
// are reported beside them with the ratio p99(flood) / p99(none), pooled and per block.
// --dds-traffic N (builds with TCLF_WITH_DDS): each block's loop part runs twice with the
// controller's ROS 2 node (ControllerNode::create, as tclf-controller), once with the front end
// idle (no peer) and once while a peer process sends N paths per second on each path topic and
// map -> odom at 20 Hz and takes odom, tf, diagnostics and the results (dds_traffic.hpp), in ABBA
// order; p99(traffic) / p99(idle), pooled and per block, and the traffic both ends counted.
#include <getopt.h>
#include <sched.h>
#include <sys/stat.h>
#include <sys/utsname.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "request_flood.hpp"
#ifdef TCLF_WITH_DDS
#include "dds_traffic.hpp"
#include "tclf/ros2/controller_node.hpp"
#endif
#include "tclf/bench/json_text.hpp"
#include "tclf/cli.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/runner.hpp"
#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/virtual_can.hpp"
#include "tclf/protocol/protocol.hpp"
#include "tclf/robot_sim/robot_sim_node.hpp"
#include "tclf/robot_sim/sim_config.hpp"
#include "tclf/version.hpp"

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

constexpr std::int64_t kWarmupCycles = 10;  // first cycles of a block fault in caches

using tclf::bench::json_escape;
std::string number(double value) { return tclf::bench::json_number(value); }

struct Percentiles {
  double p50_us = kNaN;
  double p99_us = kNaN;
  double p999_us = kNaN;
  double max_us = kNaN;
};

// Nearest-rank quantile of sorted samples [ns], in µs.
double quantile_us(const std::vector<std::int64_t>& sorted, double q) {
  if (sorted.empty()) return kNaN;
  const auto n = static_cast<double>(sorted.size());
  auto rank = static_cast<std::size_t>(std::ceil(q * n));
  rank = std::clamp<std::size_t>(rank, 1, sorted.size());
  return static_cast<double>(sorted[rank - 1]) * 1e-3;
}

Percentiles percentiles_of(std::vector<std::int64_t> samples_ns) {
  std::sort(samples_ns.begin(), samples_ns.end());
  Percentiles p;
  p.p50_us = quantile_us(samples_ns, 0.50);
  p.p99_us = quantile_us(samples_ns, 0.99);
  p.p999_us = quantile_us(samples_ns, 0.999);
  p.max_us = samples_ns.empty() ? kNaN : static_cast<double>(samples_ns.back()) * 1e-3;
  return p;
}

// The firmware's start-up set-up, from the same config (tclf-controller does the same).
// --pm-qos-us -1 leaves power management alone (as before the firmware held a PM QoS request):
// for the A/B comparison; cyclictest still makes its own request (it does by default).
tclf::firmware::RealTimeSetup go_real_time(const tclf::firmware::LoopConfig& loop,
                                           std::int32_t pm_qos_latency_us) {
  tclf::firmware::RealTimeRequest request;
  request.rt_priority = loop.rt_priority;
  request.cpu = loop.cpu;
  request.pm_qos_latency_us = pm_qos_latency_us;
  return tclf::firmware::RealTimeSetup::apply(request);
}

struct Samples {
  std::vector<std::int64_t> wake_ns;
  std::vector<std::int64_t> work_ns;
};

// What a flood did in one block, and what the loop made of it.
struct RequestOutcome {
  tclf::bench::FloodCounters counters;
  std::uint64_t swaps = 0;  // changes of the active reference the loop made (ReferenceStatus)
  std::uint64_t corrections_accepted = 0;  // by the loop (LocalizationCounters)
  std::uint64_t corrections_refused = 0;   // by the loop, the off-thread verdicts included
  std::uint64_t corrections_superseded = 0;

  void add(const RequestOutcome& o) {
    tclf::bench::FloodCounters& c = counters;
    c.submitted += o.counters.submitted;
    c.accepted += o.counters.accepted;
    c.accepted_path += o.counters.accepted_path;
    c.accepted_timed += o.counters.accepted_timed;
    c.refused += o.counters.refused;
    for (std::size_t i = 0; i < c.refused_by_reason.size(); ++i) {
      c.refused_by_reason[i] += o.counters.refused_by_reason[i];
    }
    c.late_turns += o.counters.late_turns;
    c.corrections_submitted += o.counters.corrections_submitted;
    c.corrections_refused_off_thread += o.counters.corrections_refused_off_thread;
    c.elapsed_s += o.counters.elapsed_s;
    swaps += o.swaps;
    corrections_accepted += o.corrections_accepted;
    corrections_refused += o.corrections_refused;
    corrections_superseded += o.corrections_superseded;
  }
  // Accepted by the service but never active: superseded at the hand-off, or still pending when
  // the block ended.
  [[nodiscard]] std::uint64_t dropped() const {
    return counters.accepted > swaps ? counters.accepted - swaps : 0;
  }
};

struct OurBlock {
  std::uint64_t cycles = 0;
  std::uint64_t late_cycles = 0;      // ended after the next deadline
  std::uint64_t skipped_periods = 0;  // deadlines dropped to catch up
  std::uint64_t tracking_cycles = 0;
  std::string final_state;
  Percentiles wake;
  RequestOutcome requests;  // with --requests-per-s, the flooded run
#ifdef TCLF_WITH_DDS
  tclf::bench::DdsTraffic dds;  // with --dds-traffic: both runs (the peer's part: traffic only)
#endif
};

// The bench's cycle observer: records the runner's timing, polls the simulated drive (after the
// cycle, outside the measured window), sends the supervisor's enable as the SIL does, and asks
// run() to stop after the block's cycles. No allocation: the sample vectors are reserved.
class BenchObserver final : public tclf::firmware::CycleObserver {
 public:
  BenchObserver(tclf::firmware::ControlLoop& loop, tclf::robot_sim::RobotSimNode& drive,
                tclf::hal::CanBus& supervisor, std::int64_t cycles, Samples& samples,
                std::atomic<bool>& stop, tclf::bench::LoopViewExchange* view)
      : loop_(loop),
        drive_(drive),
        supervisor_(supervisor),
        cycles_(cycles),
        samples_(samples),
        stop_(stop),
        view_(view) {}

  void on_cycle(const tclf::firmware::CycleTiming& timing) override {
    drive_.poll();
    if (view_ != nullptr) {  // what a planner reads from telemetry, for the request flood
      const tclf::firmware::CycleReport& report = loop_.last_report();
      tclf::bench::LoopView& v = view_->back();
      v.now_ns = report.now_ns;
      v.pose = report.pose;
      v.valid = true;
      view_->publish();
    }
    if (stop_.load(std::memory_order_relaxed)) return;  // the controlled stop: not recorded
    const auto k = static_cast<std::int64_t>(timing.index);
    if (first_ns_ == 0) first_ns_ = timing.woke_ns;
    if (k >= kWarmupCycles) {
      samples_.wake_ns.push_back(timing.wake_latency_ns());
      samples_.work_ns.push_back(timing.work_ns());
      block_wake_ns_.push_back(timing.wake_latency_ns());
    }
    if (timing.overran) ++block.late_cycles;
    block.skipped_periods += timing.skipped_periods;
    ++block.cycles;
    const tclf::firmware::ControllerState state = loop_.state();
    if (state == tclf::firmware::ControllerState::tracking) {
      ever_tracking_ = true;
      ++block.tracking_cycles;
    }
    // The supervisor's enable, 300 ms in and every 200 ms until it tracks (as in the SIL), with
    // the challenge of the last ControllerStatus (the loop refuses an enable without it).
    if (!ever_tracking_) read_challenge();
    if (!ever_tracking_ && enable_attempts_ < 10 &&
        timing.end_ns >= first_ns_ + 300'000'000 + 200'000'000 * enable_attempts_ &&
        state == tclf::firmware::ControllerState::idle) {
      const tclf::protocol::SupervisorCommand enable{tclf::protocol::SupervisorAction::enable, 0,
                                                     challenge_};
      (void)supervisor_.send(tclf::protocol::encode(enable, counter_.next()));
      ++enable_attempts_;
    }
    if (k + 1 >= cycles_) stop_.store(true, std::memory_order_release);
  }

  void reserve(std::size_t n) { block_wake_ns_.reserve(n); }
  std::vector<std::int64_t>& block_wake_ns() { return block_wake_ns_; }
  OurBlock block;

 private:
  tclf::firmware::ControlLoop& loop_;
  tclf::robot_sim::RobotSimNode& drive_;
  tclf::hal::CanBus& supervisor_;
  std::int64_t cycles_;
  Samples& samples_;
  std::atomic<bool>& stop_;
  tclf::bench::LoopViewExchange* view_;
  std::vector<std::int64_t> block_wake_ns_;
  void read_challenge() {
    tclf::hal::CanFrame frame;
    while (supervisor_.receive(frame, 0).ok()) {
      if (frame.id != status_id_) continue;
      if (auto status = tclf::protocol::decode_controller_status(frame)) {
        challenge_ = status->msg.challenge;
      }
    }
  }

  tclf::protocol::AliveCounter counter_;
  std::uint32_t status_id_ =
      tclf::protocol::message_info(tclf::protocol::MessageKind::controller_status).can_id;
  std::uint16_t challenge_ = 0;
  tclf::hal::TimeNs first_ns_ = 0;
  std::int64_t enable_attempts_ = 0;
  bool ever_tracking_ = false;
};

// The same runner with no work at all, on the same clock: what the runner itself costs against
// cyclictest, apart from the cache and TLB footprint of the loop's real work between wake-ups.
Percentiles measure_bare_runner(std::int64_t period_ns, std::int64_t cycles,
                                std::vector<std::int64_t>& pooled_ns) {
  tclf::hal::MonotonicClock clock;
  tclf::firmware::PeriodicRunner runner(clock, period_ns);
  std::vector<std::int64_t> block_ns;
  block_ns.reserve(static_cast<std::size_t>(cycles));
  runner.start();
  for (std::int64_t k = 0; k < cycles; ++k) {
    const tclf::firmware::CycleTiming& t = runner.run_cycle([](const auto&) {}, nullptr);
    if (k >= kWarmupCycles) block_ns.push_back(t.wake_latency_ns());
  }
  pooled_ns.insert(pooled_ns.end(), block_ns.begin(), block_ns.end());
  return percentiles_of(std::move(block_ns));
}

struct LoopInputs {
  tclf::firmware::FirmwareConfig config;
  tclf::robot_sim::SimConfig sim;
};

// --dds-traffic: the peer's rate, its domain and what the child reads; the process's CPU mask
// before RealTimeSetup, which the node's threads get (tclf-controller starts them before).
struct DdsMode {
  double paths_per_s = 0.0;  // per path topic; 0: off
  int domain_id = 0;
  std::string config_path;
  std::string uri;  // CYCLONEDDS_URI
  cpu_set_t start_mask{};
};

#ifdef TCLF_WITH_DDS
constexpr double kDdsTfPerSForJson = tclf::bench::kDdsTfPerS;
#else
constexpr double kDdsTfPerSForJson = 0.0;
#endif

struct RequestMode {
  double requests_per_s = 0.0;   // 0: off
  bool flood = false;            // this run: with the flood (else the same set-up without it)
  const DdsMode* dds = nullptr;  // --dds-traffic: the node in both runs, the peer in one
  bool traffic = false;          // this run: with the peer
};

// While alive, the calling thread is as tclf-controller's main thread is when it builds and
// starts its ROS 2 node: SCHED_OTHER and the process's CPU mask (before RealTimeSetup), so the
// threads made now (the participant's, Cyclone DDS's, the peer process) get those, not the loop's.
class AsAtStartUp {
 public:
  explicit AsAtStartUp(const cpu_set_t& mask) {
    policy_ = ::sched_getscheduler(0);
    (void)::sched_getparam(0, &param_);
    (void)::sched_getaffinity(0, sizeof mask_, &mask_);
    const sched_param normal{};
    if (policy_ != SCHED_OTHER) (void)::sched_setscheduler(0, SCHED_OTHER, &normal);
    (void)::sched_setaffinity(0, sizeof mask, &mask);
  }
  AsAtStartUp(const AsAtStartUp&) = delete;
  AsAtStartUp& operator=(const AsAtStartUp&) = delete;
  ~AsAtStartUp() {
    (void)::sched_setaffinity(0, sizeof mask_, &mask_);
    if (policy_ != SCHED_OTHER) (void)::sched_setscheduler(0, policy_, &param_);
  }

 private:
  int policy_ = SCHED_OTHER;
  sched_param param_{};
  cpu_set_t mask_{};
};

#ifdef TCLF_WITH_DDS
// The node of one run, built and started as at start-up, and the peer when the run has traffic
// (ready: its endpoints matched the node's). Null with the reason printed.
std::unique_ptr<tclf::ros2::ControllerNode> start_dds(const tclf::firmware::FirmwareConfig& config,
                                                      tclf::firmware::ControlLoop& loop,
                                                      tclf::hal::Clock& clock,
                                                      const RequestMode& mode,
                                                      tclf::bench::DdsPeerProcess& peer) {
  const AsAtStartUp start_up(mode.dds->start_mask);
  auto node = tclf::ros2::ControllerNode::create(config, loop, clock);
  if (!node) {
    std::fprintf(stderr, "tclf-loop-latency: %s\n", node.error().text.data());
    return nullptr;
  }
  if (auto started = (*node)->start(); !started) {
    std::fprintf(stderr, "tclf-loop-latency: ros2: %s\n", started.error().text.data());
    return nullptr;
  }
  std::string why;
  if (mode.traffic &&
      (!peer.spawn(mode.dds->config_path, mode.dds->domain_id, mode.dds->paths_per_s, why) ||
       !peer.wait_ready(15'000, why))) {
    std::fprintf(stderr, "tclf-loop-latency: %s\n", why.c_str());
    return nullptr;
  }
  return std::move(*node);
}
#endif

// One block: a fresh loop, drive and bus (built outside the measurement), then the real run().
std::optional<OurBlock> measure_block(const LoopInputs& in, int period_ms, std::int64_t cycles,
                                      Samples& samples, const RequestMode& requests) {
  tclf::firmware::FirmwareConfig config = in.config;
  config.loop.period_ms = period_ms;
  // The config with this period, validated and built as start-up does (bootstrap.hpp stages).
  auto validated = tclf::firmware::validate(config);
  auto plant =
      validated
          ? tclf::firmware::build(*validated)
          : std::expected<tclf::firmware::Plant, tclf::Error>(std::unexpected(validated.error()));
  if (!plant) {
    std::fprintf(stderr, "tclf-loop-latency: period %d ms: %s\n", period_ms,
                 plant.error().text.data());
    return std::nullopt;
  }
  tclf::hal::MonotonicClock clock;
  tclf::hal::VirtualCanBus bus(clock, tclf::hal::VirtualCanConfig{});
  auto controller_bus = bus.attach();
  auto drive_bus = bus.attach();
  auto supervisor_bus = bus.attach();
  if (!controller_bus || !drive_bus || !supervisor_bus) {
    std::fprintf(stderr, "tclf-loop-latency: virtual bus: cannot attach 3 endpoints\n");
    return std::nullopt;
  }
  auto loop = tclf::firmware::ControlLoop::create(*validated, std::move(*plant), **controller_bus,
                                                  clock, nullptr);
  if (!loop) {
    std::fprintf(stderr, "tclf-loop-latency: %s\n", loop.error().text.data());
    return std::nullopt;
  }
  tclf::robot_sim::RobotSimNode drive(in.sim, **drive_bus, clock);
  drive.start();
  std::atomic<bool> stop{false};
  auto view = std::make_unique<tclf::bench::LoopViewExchange>();
  const bool with_view = requests.requests_per_s > 0.0;  // both variants: the same loop work
  BenchObserver observer(*loop, drive, **supervisor_bus, cycles, samples, stop,
                         with_view ? view.get() : nullptr);
  observer.reserve(static_cast<std::size_t>(cycles));
  tclf::firmware::CycleObserver* first_observer = &observer;
#ifdef TCLF_WITH_DDS
  tclf::bench::DdsPeerProcess peer;  // before the node: ends first
  std::unique_ptr<tclf::ros2::ControllerNode> node;
  if (requests.dds != nullptr) {
    node = start_dds(config, *loop, clock, requests, peer);
    if (!node) return std::nullopt;
    first_observer = node->observer(&observer);  // the feed, then the bench (as the heartbeat)
    if (requests.traffic && !peer.go()) {
      std::fprintf(stderr, "tclf-loop-latency: the DDS peer ended before its run\n");
      return std::nullopt;
    }
  }
#endif
  std::optional<tclf::bench::RequestFlood> flood;
  if (requests.flood) {
    flood.emplace(config, loop->reference_channel(), loop->correction_channel(), *view,
                  requests.requests_per_s);
    if (!flood->ok() || !flood->start()) {
      std::fprintf(stderr, "tclf-loop-latency: cannot start the request flood\n");
      return std::nullopt;
    }
  }
  loop->run(stop, first_observer);
#ifdef TCLF_WITH_DDS
  if (node) {
    tclf::bench::DdsTraffic& t = observer.block.dds;
    std::string why;
    if (requests.traffic && !peer.finish(t, why)) {
      std::fprintf(stderr, "tclf-loop-latency: %s\n", why.c_str());
      return std::nullopt;
    }
    node->stop();
    t.read_node(*node);
    const tclf::firmware::CycleReport& last = loop->last_report();
    t.swaps = last.reference.swaps;
    t.corrections_accepted = last.localization.counters.accepted;
  }
#endif
  if (flood) {
    flood->stop();
    RequestOutcome& r = observer.block.requests;
    r.counters = flood->counters();
    const tclf::firmware::CycleReport& last = loop->last_report();
    r.swaps = last.reference.swaps;
    r.corrections_accepted = last.localization.counters.accepted;
    r.corrections_refused = last.localization.counters.refused_total();
    r.corrections_superseded = last.localization.superseded;
  }
  observer.block.final_state = tclf::firmware::to_string(loop->state());
  observer.block.wake = percentiles_of(observer.block_wake_ns());
  return observer.block;
}

std::string find_in_path(const std::string& name) {
  if (name.find('/') != std::string::npos) {
    return ::access(name.c_str(), X_OK) == 0 ? name : std::string();
  }
  const char* env = std::getenv("PATH");
  std::string path = env != nullptr ? env : "";
  path += ":/usr/sbin:/sbin:/usr/bin:/bin";
  std::size_t begin = 0;
  while (begin <= path.size()) {
    std::size_t end = path.find(':', begin);
    if (end == std::string::npos) end = path.size();
    if (end > begin) {
      const std::string candidate = path.substr(begin, end - begin) + "/" + name;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    }
    begin = end + 1;
  }
  return {};
}

struct CyclictestResult {
  bool ok = false;
  std::string unavailable;  // reason, when !ok
  std::string command;
  std::uint64_t samples = 0;
  std::uint64_t overflows = 0;
  double sum_us = 0.0;  // Avg × samples, to pool the mean over blocks
  double max_us = kNaN;
  std::vector<std::uint64_t> histogram;  // 1 µs bins
  Percentiles latency;
};

// Nearest-rank percentiles of a 1 µs histogram; ranks in the overflow go to the max.
Percentiles histogram_percentiles(const CyclictestResult& r) {
  Percentiles p;
  const auto quantile = [&](double q) {
    const auto rank =
        static_cast<std::uint64_t>(std::max(1.0, std::ceil(q * static_cast<double>(r.samples))));
    std::uint64_t seen = 0;
    for (std::size_t us = 0; us < r.histogram.size(); ++us) {
      seen += r.histogram[us];
      if (seen >= rank) return static_cast<double>(us);
    }
    return r.max_us;  // in the overflow
  };
  p.p50_us = quantile(0.50);
  p.p99_us = quantile(0.99);
  p.p999_us = quantile(0.999);
  p.max_us = r.max_us;
  return p;
}

// While cyclictest runs, this thread drops to SCHED_OTHER, so that the shell and cyclictest's
// main thread do not inherit SCHED_FIFO (cyclictest sets its measuring thread's priority itself).
class NormalSchedulingWhileAlive {
 public:
  NormalSchedulingWhileAlive() {
    policy_ = ::sched_getscheduler(0);
    (void)::sched_getparam(0, &param_);
    const sched_param normal{};
    if (policy_ == SCHED_FIFO) (void)::sched_setscheduler(0, SCHED_OTHER, &normal);
  }
  NormalSchedulingWhileAlive(const NormalSchedulingWhileAlive&) = delete;
  NormalSchedulingWhileAlive& operator=(const NormalSchedulingWhileAlive&) = delete;
  ~NormalSchedulingWhileAlive() {
    if (policy_ == SCHED_FIFO) (void)::sched_setscheduler(0, SCHED_FIFO, &param_);
  }

 private:
  int policy_ = SCHED_OTHER;
  sched_param param_{};
};

// cyclictest -q -h prints "bin count" lines (1 µs bins) and "# Total/Min/Avg/Max/Histogram
// Overflows" lines. -l: exactly as many wake-ups as our block has cycles.
CyclictestResult run_cyclictest(const std::string& exe, int period_ms, std::int64_t loops,
                                const tclf::firmware::LoopConfig& loop, int histogram_max_us) {
  CyclictestResult r;
  if (exe.empty()) {
    r.unavailable = "unavailable: cyclictest not found (Debian package rt-tests)";
    return r;
  }
  char affinity[32] = "";
  if (loop.cpu >= 0) std::snprintf(affinity, sizeof affinity, " -a%d", static_cast<int>(loop.cpu));
  char command[512];
  std::snprintf(command, sizeof command, "%s -m -p%d -i%d -l%lld -q -h%d%s 2>&1", exe.c_str(),
                static_cast<int>(loop.rt_priority), period_ms * 1000, static_cast<long long>(loops),
                histogram_max_us, affinity);
  r.command = command;
  const NormalSchedulingWhileAlive normal;
  std::FILE* pipe = ::popen(command, "r");
  if (pipe == nullptr) {
    r.unavailable = std::string("unavailable: popen failed: ") + std::strerror(errno);
    return r;
  }
  r.histogram.assign(static_cast<std::size_t>(histogram_max_us) + 1, 0);
  std::string first_other_line;
  bool saw_total = false;
  double avg_us = kNaN;
  char line[512];
  while (std::fgets(line, sizeof line, pipe) != nullptr) {
    unsigned long long a = 0;
    unsigned long long b = 0;
    if (line[0] != '#' && std::sscanf(line, "%llu %llu", &a, &b) == 2) {
      if (a < r.histogram.size()) r.histogram[a] += b;
    } else if (std::sscanf(line, "# Total: %llu", &a) == 1) {
      r.samples = a;
      saw_total = true;
    } else if (std::sscanf(line, "# Max Latencies: %llu", &a) == 1) {
      r.max_us = static_cast<double>(a);
    } else if (std::sscanf(line, "# Avg Latencies: %llu", &a) == 1) {
      avg_us = static_cast<double>(a);
    } else if (std::sscanf(line, "# Histogram Overflows: %llu", &a) == 1) {
      r.overflows = a;
    } else if (first_other_line.empty() && line[0] != '#') {
      first_other_line = line;
      while (!first_other_line.empty() &&
             (first_other_line.back() == '\n' || first_other_line.back() == '\r')) {
        first_other_line.pop_back();
      }
    }
  }
  const int status = ::pclose(pipe);
  const int exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (exit_code != 0 || !saw_total || r.samples == 0) {
    char why[160];
    std::snprintf(why, sizeof why, "unavailable: cyclictest exit status %d: ", exit_code);
    r.unavailable = why + (first_other_line.empty() ? std::string("no histogram in its output")
                                                    : first_other_line);
    return r;
  }
  r.sum_us = avg_us * static_cast<double>(r.samples);
  r.latency = histogram_percentiles(r);
  r.ok = true;
  return r;
}

void pool_into(CyclictestResult& pooled, const CyclictestResult& block) {
  if (!block.ok) return;
  if (!pooled.ok) {
    pooled = block;
    return;
  }
  pooled.samples += block.samples;
  pooled.overflows += block.overflows;
  pooled.sum_us += block.sum_us;
  pooled.max_us = std::max(pooled.max_us, block.max_us);
  for (std::size_t i = 0; i < pooled.histogram.size() && i < block.histogram.size(); ++i) {
    pooled.histogram[i] += block.histogram[i];
  }
  pooled.latency = histogram_percentiles(pooled);
}

// Ours is floored to whole µs first: cyclictest's histogram bins truncate to whole µs.
double ratio(double ours_us, double theirs_us) {
  // cyclictest has 1 µs resolution; a 0 µs reading has no meaningful ratio.
  if (!std::isfinite(ours_us) || !std::isfinite(theirs_us) || theirs_us <= 0.0) return kNaN;
  return std::floor(ours_us) / theirs_us;
}

struct Spread {
  double min = kNaN;
  double median = kNaN;
  double max = kNaN;
};

Spread spread_of(std::vector<double> values) {
  values.erase(
      std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }),
      values.end());
  Spread s;
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  s.min = values.front();
  s.max = values.back();
  const std::size_t n = values.size();
  s.median = n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  return s;
}

std::string percentiles_json(const Percentiles& p, bool with_p999) {
  std::string out = "{\"p50\": " + number(p.p50_us) + ", \"p99\": " + number(p.p99_us);
  if (with_p999) out += ", \"p99_9\": " + number(p.p999_us);
  out += ", \"max\": " + number(p.max_us) + "}";
  return out;
}

std::string spread_json(const Spread& s) {
  return "{\"min\": " + number(s.min) + ", \"median\": " + number(s.median) +
         ", \"max\": " + number(s.max) + "}";
}

std::string read_cpu_model() {
  std::FILE* file = std::fopen("/proc/cpuinfo", "r");
  if (file == nullptr) return "unknown";
  char line[512];
  std::string model = "unknown";
  while (std::fgets(line, sizeof line, file) != nullptr) {
    if (std::strncmp(line, "model name", 10) == 0) {
      const char* colon = std::strchr(line, ':');
      if (colon != nullptr) {
        model = colon + 1;
        while (!model.empty() && (model.front() == ' ' || model.front() == '\t')) {
          model.erase(0, 1);
        }
        while (!model.empty() && model.back() == '\n') model.pop_back();
      }
      break;
    }
  }
  std::fclose(file);
  return model;
}

std::string read_loadavg() {
  std::FILE* file = std::fopen("/proc/loadavg", "r");
  if (file == nullptr) return "unknown";
  char line[128] = "";
  if (std::fgets(line, sizeof line, file) == nullptr) line[0] = '\0';
  std::fclose(file);
  std::string text = line;
  while (!text.empty() && text.back() == '\n') text.pop_back();
  return text;
}

constexpr const char* kUsage =
    "usage: tclf-loop-latency [--seconds S] [--block-seconds B] [--out DIR] [--config FILE]\n"
    "                         [--cyclictest PATH] [--cpu N] [--pm-qos-us N]\n"
    "                         [--requests-per-s N] [--dds-traffic N [--dds-domain D]]\n"
    "The firmware's control loop in real time (its own runner and real-time set-up) against\n"
    "cyclictest at the same period, priority and CPU, in alternating blocks, at 1 kHz and\n"
    "100 Hz: wake-up latency and work per cycle. Prints a table, writes DIR/loop_latency.json.\n"
    "\n"
    "  -s, --seconds S        seconds per rate and program, (0, 3600] (default 10)\n"
    "  -b, --block-seconds B  block length, [0.1, 3600] (default 3)\n"
    "  -o, --out DIR          output directory (default .)\n"
    "  -c, --config FILE      firmware TOML (default firmware/deploy/wheelchair.toml)\n"
    "      --cyclictest PATH  the cyclictest program (default: cyclictest on PATH)\n"
    "      --cpu N            pin to CPU N (default [loop] cpu)\n"
    "      --pm-qos-us N      PM QoS request on /dev/cpu_dma_latency in us (default 0)\n"
    "      --requests-per-s N run each block's loop twice, without requests and with N\n"
    "                         run-time references per second (and pose corrections) sent\n"
    "                         through ReferenceService from a normal-priority thread, in\n"
    "                         ABBA order: p99 with / without, side by side (default 0: off)\n"
    "      --dds-traffic N    (a build with TCLF_WITH_DDS) run each block's loop twice with\n"
    "                         the controller's ROS 2 node: idle, and while a peer process\n"
    "                         sends N paths per second on each path topic (timed, untimed)\n"
    "                         and map -> odom at 20 Hz and takes odom, tf, diagnostics and\n"
    "                         results; ABBA order: p99 traffic / idle (default 0: off; not\n"
    "                         with --requests-per-s). DDS on tests/ros2/cyclonedds-loopback.xml\n"
    "      --dds-domain D     DDS domain of both (default 201 + pid % 31, apart from tests')\n"
    "      --dds-peer-child   internal: the peer process of --dds-traffic\n"
    "  -h, --help             this text\n"
    "  -V, --version          print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "measured and DIR/loop_latency.json written"},
    {1, "error (config refused, cyclictest failed, DIR not writable)"},
    {tclf::cli::kUsageStatus, "usage error"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-loop-latency", kUsage, kExitStatuses};

int usage(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

using tclf::cli::parse_number;

struct BlockResult {
  OurBlock ours;
  std::optional<OurBlock> flooded;  // --requests-per-s: the same block with the flood
  bool flood_first = false;
  Percentiles bare;  // the runner with no work
  CyclictestResult theirs;
  bool ours_first = true;
};

struct RateResult {
  int period_ms = 0;
  std::int64_t cycles_per_block = 0;
  std::vector<BlockResult> blocks;
  OurBlock ours_total;      // cycles, late, skipped, tracking summed; state of the last block
  Percentiles wake;         // pooled over the blocks
  Percentiles compute;      // work of each cycle, pooled
  Percentiles bare;         // the runner with no work, pooled
  CyclictestResult theirs;  // pooled histogram
  Spread p50_ratio;
  Spread p99_ratio;
  // --requests-per-s: the flooded runs, pooled, and p99(flood) / p99(none) per block.
  OurBlock flood_total;
  Percentiles flood_wake;
  Percentiles flood_compute;
  Spread flood_p99_ratio;
};

// p99(flood) / p99(none): both ours, at ns resolution.
double flood_ratio(double flood_us, double none_us) {
  if (!std::isfinite(flood_us) || !std::isfinite(none_us) || none_us <= 0.0) return kNaN;
  return flood_us / none_us;
}

std::string requests_json(const RequestOutcome& r) {
  const tclf::bench::FloodCounters& c = r.counters;
  std::string reasons;
  for (std::size_t i = 0; i < c.refused_by_reason.size(); ++i) {
    if (c.refused_by_reason[i] == 0) continue;
    reasons += std::string(reasons.empty() ? "" : ", ") + "\"" +
               tclf::to_string(static_cast<tclf::ReferenceReason>(i)) +
               "\": " + std::to_string(c.refused_by_reason[i]);
  }
  return "{\"submitted\": " + std::to_string(c.submitted) +
         ", \"accepted\": " + std::to_string(c.accepted) +
         ", \"accepted_by_kind\": {\"path\": " + std::to_string(c.accepted_path) +
         ", \"timed\": " + std::to_string(c.accepted_timed) +
         "}, \"refused\": " + std::to_string(c.refused) +
         ", \"dropped\": " + std::to_string(r.dropped()) +
         ", \"swaps\": " + std::to_string(r.swaps) + ", \"refused_by_reason\": {" + reasons +
         "}, \"late_turns\": " + std::to_string(c.late_turns) + ", \"achieved_per_s\": " +
         number(c.elapsed_s > 0.0 ? static_cast<double>(c.submitted) / c.elapsed_s : kNaN) +
         ", \"corrections\": {\"submitted\": " + std::to_string(c.corrections_submitted) +
         ", \"refused_off_thread\": " + std::to_string(c.corrections_refused_off_thread) +
         ", \"accepted_by_loop\": " + std::to_string(r.corrections_accepted) +
         ", \"refused_by_loop\": " + std::to_string(r.corrections_refused) +
         ", \"superseded\": " + std::to_string(r.corrections_superseded) + "}}";
}

// The second run of each block (flooded, or with DDS traffic): its work per cycle and its p99
// against the first run's.
void print_second_run(const RateResult& r, const char* rate, const char* label,
                      const char* ratio_text) {
  std::printf("%-7s %-10s %9.1f %9.1f %9s %9.1f   work of each cycle, final state %s\n", rate,
              label, r.flood_compute.p50_us, r.flood_compute.p99_us, "-", r.flood_compute.max_us,
              r.flood_total.final_state.c_str());
  std::printf("%-7s %-10s p99 %s %.2f pooled, per block %.2f–%.2f (median %.2f)\n", rate, "ratio",
              ratio_text, flood_ratio(r.flood_wake.p99_us, r.wake.p99_us), r.flood_p99_ratio.min,
              r.flood_p99_ratio.max, r.flood_p99_ratio.median);
}
void print_flood(const RateResult& r, const char* rate, double requests_per_s) {
  const OurBlock& f = r.flood_total;
  const RequestOutcome& q = f.requests;
  std::printf(
      "%-7s %-10s %9.1f %9.1f %9.1f %9.1f   wake latency, %.0f requests/s, %llu cycles, "
      "%llu late\n",
      rate, "flooded", r.flood_wake.p50_us, r.flood_wake.p99_us, r.flood_wake.p999_us,
      r.flood_wake.max_us, requests_per_s, static_cast<unsigned long long>(f.cycles),
      static_cast<unsigned long long>(f.late_cycles));
  print_second_run(r, rate, "flooded", "flooded / none");
  std::printf(
      "%-7s %-10s submitted %llu (%.0f/s), accepted %llu, refused %llu, dropped %llu, swaps "
      "%llu; corrections %llu, accepted by the loop %llu\n",
      rate, "requests", static_cast<unsigned long long>(q.counters.submitted),
      q.counters.elapsed_s > 0.0 ? static_cast<double>(q.counters.submitted) / q.counters.elapsed_s
                                 : 0.0,
      static_cast<unsigned long long>(q.counters.accepted),
      static_cast<unsigned long long>(q.counters.refused),
      static_cast<unsigned long long>(q.dropped()), static_cast<unsigned long long>(q.swaps),
      static_cast<unsigned long long>(q.counters.corrections_submitted),
      static_cast<unsigned long long>(q.corrections_accepted));
}

#ifdef TCLF_WITH_DDS
void print_dds(const RateResult& r, const char* rate, double paths_per_s) {
  const OurBlock& f = r.flood_total;
  const tclf::bench::DdsTraffic& t = f.dds;
  const tclf::bench::DdsTraffic& idle = r.ours_total.dds;
  const auto u = [](std::uint64_t v) { return static_cast<unsigned long long>(v); };
  std::printf(
      "%-7s %-10s %9.1f %9.1f %9.1f %9.1f   wake latency, %.0f paths/s per topic, %llu cycles, "
      "%llu late\n",
      rate, "traffic", r.flood_wake.p50_us, r.flood_wake.p99_us, r.flood_wake.p999_us,
      r.flood_wake.max_us, paths_per_s, u(f.cycles), u(f.late_cycles));
  print_second_run(r, rate, "traffic", "traffic / idle");
  std::printf(
      "%-7s %-10s peer sent %llu timed + %llu untimed paths, %llu tf (%.1f/s) in %.1f s; node "
      "received %llu paths (%llu rate-limited), %llu corrections (%.1f/s)\n",
      rate, "dds in", u(t.timed_sent), u(t.untimed_sent), u(t.tf_sent),
      t.per_s(t.paths_sent() + t.tf_sent), t.peer_elapsed_s, u(t.paths_received),
      u(t.paths_rate_limited), u(t.corrections_received),
      t.per_s(t.paths_received + t.corrections_received));
  std::printf(
      "%-7s %-10s accepted by ReferenceService %llu paths, refused %llu (%s); loop swaps %llu; "
      "corrections to the loop %llu, accepted by it %llu (%.1f/s accepted)\n",
      rate, "dds use", u(t.paths_accepted), u(t.paths_refused),
      tclf::bench::refused_reasons_text(t).c_str(), u(t.swaps), u(t.corrections_handed),
      u(t.corrections_accepted), t.per_s(t.paths_accepted + t.corrections_handed));
  std::printf(
      "%-7s %-10s node published odom %llu, tf %llu, diagnostics %llu, results %llu; peer took "
      "%llu, %llu, %llu, %llu (%.1f/s); idle runs: odom %llu, tf %llu published to no reader\n",
      rate, "dds out", u(t.odom_published), u(t.tf_published), u(t.diagnostics_published),
      u(t.results_published), u(t.odom_taken), u(t.tf_taken), u(t.diagnostics_taken),
      u(t.results_taken), t.per_s(t.peer_taken()), u(idle.odom_published), u(idle.tf_published));
}
#endif

}  // namespace

int main(int argc, char** argv) {
#ifdef TCLF_WITH_DDS
  if (argc >= 2 && std::string_view(argv[1]) == "--dds-peer-child") {
    return tclf::bench::run_dds_peer_child(argc - 2, argv + 2);
  }
#endif
  double seconds = 10.0;
  double block_seconds = 3.0;
  std::string out_dir = ".";
  std::string config_path = TCLF_DEFAULT_CONFIG;
  std::string cyclictest_name = "cyclictest";
  std::optional<int> cpu_override;  // else [loop] cpu
  std::int32_t pm_qos_us = 0;
  double requests_per_s = 0.0;
  DdsMode dds;
  dds.domain_id = 201 + static_cast<int>(::getpid() % 31);
  enum { kCyclictest = 256, kCpu, kPmQos, kRequests, kDdsTraffic, kDdsDomain, kDdsPeerChild };
  static const option kOptions[] = {{"seconds", required_argument, nullptr, 's'},
                                    {"block-seconds", required_argument, nullptr, 'b'},
                                    {"out", required_argument, nullptr, 'o'},
                                    {"config", required_argument, nullptr, 'c'},
                                    {"cyclictest", required_argument, nullptr, kCyclictest},
                                    {"cpu", required_argument, nullptr, kCpu},
                                    {"pm-qos-us", required_argument, nullptr, kPmQos},
                                    {"requests-per-s", required_argument, nullptr, kRequests},
                                    {"dds-traffic", required_argument, nullptr, kDdsTraffic},
                                    {"dds-domain", required_argument, nullptr, kDdsDomain},
                                    {"dds-peer-child", no_argument, nullptr, kDdsPeerChild},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  double value = 0.0;
  for (int opt; (opt = getopt_long(argc, argv, ":s:b:o:c:hV", kOptions, nullptr)) != -1;) {
    const bool numeric = opt == 's' || opt == 'b' || opt == kCpu || opt == kPmQos ||
                         opt == kRequests || opt == kDdsTraffic || opt == kDdsDomain;
    if (numeric && !parse_number(optarg, value)) {
      return usage(tclf::cli::given_option(argv) + " needs a number");
    }
    switch (opt) {
      case 's':
        seconds = value;
        break;
      case 'b':
        block_seconds = value;
        break;
      case 'o':
        out_dir = optarg;
        break;
      case 'c':
        config_path = optarg;
        break;
      case kCyclictest:
        cyclictest_name = optarg;
        break;
      case kCpu:
        if (value < 0 || value > 1023 || value != std::floor(value)) {
          return usage("--cpu must be a CPU number");
        }
        cpu_override = static_cast<int>(value);
        break;
      case kPmQos:
        if (value < 0 || value > 1e6 || value != std::floor(value)) {
          return usage("--pm-qos-us must be 0..1000000");
        }
        pm_qos_us = static_cast<std::int32_t>(value);
        break;
      case kRequests:
        if (!(value >= 0.0 && value <= 100000.0)) {
          return usage("--requests-per-s must be in [0, 100000]");
        }
        requests_per_s = value;
        break;
      case kDdsTraffic:
#ifndef TCLF_WITH_DDS
        return usage("--dds-traffic needs a build with TCLF_WITH_DDS (Cyclone DDS 0.10)");
#endif
        if (!(value > 0.0 && value <= 1000.0)) return usage("--dds-traffic must be in (0, 1000]");
        dds.paths_per_s = value;
        break;
      case kDdsDomain:
        if (value < 0 || value > 232 || value != std::floor(value)) {
          return usage("--dds-domain must be 0..232");
        }
        dds.domain_id = static_cast<int>(value);
        break;
      case kDdsPeerChild:
        return usage("--dds-peer-child must come first (it is internal to --dds-traffic)");
      default:
        return tclf::cli::common_option(opt, kProgram, argv, 0);
    }
  }
  if (optind < argc) return usage(std::string("unexpected argument ") + argv[optind]);
  if (requests_per_s > 0.0 && dds.paths_per_s > 0.0) {
    return usage("--requests-per-s and --dds-traffic are separate runs: give one");
  }
  const bool paired = requests_per_s > 0.0 || dds.paths_per_s > 0.0;
  if (!(seconds > 0.0 && seconds <= 3600.0)) return usage("--seconds must be in (0, 3600]");
  if (!(block_seconds >= 0.1 && block_seconds <= 3600.0)) {
    return usage("--block-seconds must be in [0.1, 3600]");
  }
  block_seconds = std::min(block_seconds, seconds);
  if (::mkdir(out_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "tclf-loop-latency: cannot create %s: %s\n", out_dir.c_str(),
                 std::strerror(errno));
    return 1;
  }

  LoopInputs inputs;
  {
    tclf::firmware::StartupRequest request;
    request.config_path = config_path.c_str();
    request.use = tclf::firmware::ConfigUse::library;
    request.through = tclf::firmware::StartupStage::validated;
    const tclf::firmware::Startup startup = tclf::firmware::bootstrap(request);
    if (!startup.ok()) {
      std::fprintf(stderr, "tclf-loop-latency: %s\n", startup.message().c_str());
      return 1;
    }
    auto sim_config = tclf::robot_sim::sim_config_of(startup.config->config(), startup.text);
    if (!sim_config) {
      std::fprintf(stderr, "tclf-loop-latency: %s\n", sim_config.error().text.data());
      return 1;
    }
    inputs.config = startup.config->config();
    inputs.sim = *sim_config;
    if (cpu_override) inputs.config.loop.cpu = *cpu_override;
    // As tclf-controller before its helpers start: the ROS 2 node, Cyclone DDS, the peer and
    // the request flood then run off the loop's CPU (start_mask below is this mask).
    tclf::firmware::keep_helpers_off_cpu(inputs.config.loop.cpu);
#ifdef TCLF_WITH_DDS
    if (dds.paths_per_s > 0.0) {
      std::string why;
      if (!tclf::bench::use_loopback_dds_config(dds.uri, why)) {
        std::fprintf(stderr, "tclf-loop-latency: %s\n", why.c_str());
        return 1;
      }
      tclf::bench::apply_dds_bench_config(inputs.config, dds.domain_id, dds.paths_per_s);
      dds.config_path = config_path;
      (void)::sched_getaffinity(0, sizeof dds.start_mask, &dds.start_mask);
    }
#endif
    // Corrections need the loop's channel: both variants run with it, so both do the same work.
    if (requests_per_s > 0.0 &&
        inputs.config.localization.mode == tclf::firmware::LocalizationMode::off) {
      inputs.config.localization.mode = tclf::firmware::LocalizationMode::report;
    }
  }
  const std::string load_before = read_loadavg();

  using Step = tclf::firmware::RealTimeSetup::Step;
  const tclf::firmware::RealTimeSetup rt = go_real_time(inputs.config.loop, pm_qos_us);
  std::printf("real time (the firmware's RealTimeSetup, [loop] of %s):\n", config_path.c_str());
  for (int i = 0; i < Step::kSteps; ++i) {
    const auto step = static_cast<Step>(i);
    if (!rt.result(step).requested) continue;
    std::printf("  %-13s %s\n", tclf::firmware::RealTimeSetup::name(step),
                rt.result(step).detail.c_str());
  }
  const bool fifo = rt.result(Step::fifo).ok;
  if (!fifo) std::printf("WARNING: not real time; the numbers below are SCHED_OTHER numbers\n");
  std::printf("load average before: %s\n", load_before.c_str());
  if (dds.paths_per_s > 0.0) {
    std::printf(
        "DDS: domain %d, CYCLONEDDS_URI=%s, [ros2] max_requests_per_s %d; the \"tclf loop\" rows "
        "are the runs with the ROS 2 node idle (built and started, no peer)\n",
        dds.domain_id, dds.uri.c_str(), static_cast<int>(inputs.config.ros2.max_requests_per_s));
  }
  const std::string cyclictest_exe = find_in_path(cyclictest_name);

  const auto block_count = std::max(1L, std::lround(seconds / block_seconds));
  std::vector<RateResult> results;
  for (const int period_ms : {1, 10}) {
    RateResult rate;
    rate.period_ms = period_ms;
    rate.cycles_per_block = std::max<std::int64_t>(
        kWarmupCycles + 1, std::llround(seconds / static_cast<double>(block_count) * 1000.0 /
                                        static_cast<double>(period_ms)));
    std::printf(
        "measuring at %d Hz: %ld blocks of %lld cycles, tclf loop and cyclictest "
        "alternating...\n",
        1000 / period_ms, block_count, static_cast<long long>(rate.cycles_per_block));
    std::fflush(stdout);
    Samples pooled;
    pooled.wake_ns.reserve(static_cast<std::size_t>(block_count * rate.cycles_per_block));
    pooled.work_ns.reserve(static_cast<std::size_t>(block_count * rate.cycles_per_block));
    Samples pooled_flood;
    if (paired) {
      pooled_flood.wake_ns.reserve(pooled.wake_ns.capacity());
      pooled_flood.work_ns.reserve(pooled.work_ns.capacity());
    }
    std::vector<double> flood_p99_ratios;
    const int histogram_max_us = 10 * period_ms * 1000;
    std::vector<std::int64_t> bare_pooled;
    bare_pooled.reserve(pooled.wake_ns.capacity());
    std::vector<double> p50_ratios;
    std::vector<double> p99_ratios;
    for (long b = 0; b < block_count; ++b) {
      BlockResult block;
      block.ours_first = b % 2 == 0;  // ABBA: a drift in the machine's load cancels
      for (int half = 0; half < 2; ++half) {
        // The bare runner always runs in the middle of the block.
        if (half == 1) {
          block.bare = measure_bare_runner(static_cast<std::int64_t>(period_ms) * 1'000'000,
                                           rate.cycles_per_block, bare_pooled);
        }
        if ((half == 0) == block.ours_first) {
          // With the flood (or DDS traffic): none / flood, then flood / none, flood / none,
          // none / flood (ABBA).
          block.flood_first = paired && (b % 4 == 1 || b % 4 == 2);
          for (int run = 0; run < (paired ? 2 : 1); ++run) {
            const bool flood = (run == 0) == block.flood_first && paired;
            const RequestMode mode{requests_per_s, flood && requests_per_s > 0.0,
                                   dds.paths_per_s > 0.0 ? &dds : nullptr,
                                   flood && dds.paths_per_s > 0.0};
            auto ours = measure_block(inputs, period_ms, rate.cycles_per_block,
                                      flood ? pooled_flood : pooled, mode);
            if (!ours) return 1;
            if (flood) {
              block.flooded = *ours;
            } else {
              block.ours = *ours;
            }
          }
        } else {
          block.theirs = run_cyclictest(cyclictest_exe, period_ms, rate.cycles_per_block,
                                        inputs.config.loop, histogram_max_us);
        }
      }
      rate.ours_total.cycles += block.ours.cycles;
      rate.ours_total.late_cycles += block.ours.late_cycles;
      rate.ours_total.skipped_periods += block.ours.skipped_periods;
      rate.ours_total.tracking_cycles += block.ours.tracking_cycles;
      rate.ours_total.final_state = block.ours.final_state;
      pool_into(rate.theirs, block.theirs);
      if (block.flooded) {
        const OurBlock& f = *block.flooded;
        rate.flood_total.cycles += f.cycles;
        rate.flood_total.late_cycles += f.late_cycles;
        rate.flood_total.skipped_periods += f.skipped_periods;
        rate.flood_total.tracking_cycles += f.tracking_cycles;
        rate.flood_total.final_state = f.final_state;
        rate.flood_total.requests.add(f.requests);
#ifdef TCLF_WITH_DDS
        rate.flood_total.dds.add(f.dds);
        rate.ours_total.dds.add(block.ours.dds);
#endif
        flood_p99_ratios.push_back(flood_ratio(f.wake.p99_us, block.ours.wake.p99_us));
      }
      if (block.theirs.ok) {
        p50_ratios.push_back(ratio(block.ours.wake.p50_us, block.theirs.latency.p50_us));
        p99_ratios.push_back(ratio(block.ours.wake.p99_us, block.theirs.latency.p99_us));
      }
      rate.blocks.push_back(std::move(block));
    }
    if (!rate.theirs.ok && !rate.blocks.empty()) rate.theirs = rate.blocks.front().theirs;
    rate.wake = percentiles_of(pooled.wake_ns);
    rate.bare = percentiles_of(std::move(bare_pooled));
    rate.compute = percentiles_of(pooled.work_ns);
    rate.p50_ratio = spread_of(p50_ratios);
    rate.p99_ratio = spread_of(p99_ratios);
    if (paired) {
      rate.flood_wake = percentiles_of(pooled_flood.wake_ns);
      rate.flood_compute = percentiles_of(pooled_flood.work_ns);
      rate.flood_p99_ratio = spread_of(flood_p99_ratios);
    }
    results.push_back(std::move(rate));
  }
  const std::string load_after = read_loadavg();

  // Table.
  std::printf("\n%-7s %-10s %9s %9s %9s %9s   %s\n", "rate", "source", "p50 µs", "p99 µs",
              "p99.9 µs", "max µs", "notes");
  for (const RateResult& r : results) {
    char rate[16];
    std::snprintf(rate, sizeof rate, "%d Hz", 1000 / r.period_ms);
    const OurBlock& o = r.ours_total;
    std::printf("%-7s %-10s %9.1f %9.1f %9.1f %9.1f   wake latency, %llu cycles, %llu late\n", rate,
                "tclf loop", r.wake.p50_us, r.wake.p99_us, r.wake.p999_us, r.wake.max_us,
                static_cast<unsigned long long>(o.cycles),
                static_cast<unsigned long long>(o.late_cycles));
    std::printf("%-7s %-10s %9.1f %9.1f %9s %9.1f   work of each cycle, final state %s\n", rate,
                "tclf loop", r.compute.p50_us, r.compute.p99_us, "-", r.compute.max_us,
                o.final_state.c_str());
    std::printf("%-7s %-10s %9.1f %9.1f %9.1f %9.1f   wake latency of the runner with no work\n",
                rate, "bare runner", r.bare.p50_us, r.bare.p99_us, r.bare.p999_us, r.bare.max_us);
    if (r.theirs.ok) {
      const Percentiles& c = r.theirs.latency;
      std::printf("%-7s %-10s %9.0f %9.0f %9.0f %9.0f   %llu samples, %llu overflows\n", rate,
                  "cyclictest", c.p50_us, c.p99_us, c.p999_us, c.max_us,
                  static_cast<unsigned long long>(r.theirs.samples),
                  static_cast<unsigned long long>(r.theirs.overflows));
      std::printf("%-7s %-10s %9.2f %9.2f %9.2f %9.2f   ours / cyclictest, pooled\n", rate, "ratio",
                  ratio(r.wake.p50_us, c.p50_us), ratio(r.wake.p99_us, c.p99_us),
                  ratio(r.wake.p999_us, c.p999_us), ratio(r.wake.max_us, c.max_us));
      std::printf("%-7s %-10s %9.2f %9.2f %9.2f %9.2f   bare runner / cyclictest, pooled\n", rate,
                  "ratio", ratio(r.bare.p50_us, c.p50_us), ratio(r.bare.p99_us, c.p99_us),
                  ratio(r.bare.p999_us, c.p999_us), ratio(r.bare.max_us, c.max_us));
      std::printf(
          "%-7s %-10s p50 %.2f–%.2f (median %.2f), p99 %.2f–%.2f (median %.2f) over %zu "
          "blocks\n",
          rate, "per block", r.p50_ratio.min, r.p50_ratio.max, r.p50_ratio.median, r.p99_ratio.min,
          r.p99_ratio.max, r.p99_ratio.median, r.blocks.size());
    } else {
      std::printf("%-7s %-10s %s\n", rate, "cyclictest", r.theirs.unavailable.c_str());
    }
    if (requests_per_s > 0.0) print_flood(r, rate, requests_per_s);
#ifdef TCLF_WITH_DDS
    if (dds.paths_per_s > 0.0) print_dds(r, rate, dds.paths_per_s);
#endif
    for (std::size_t b = 0; b < r.blocks.size(); ++b) {
      const BlockResult& block = r.blocks[b];
      std::printf("%-7s block %-4zu ours p50/p99 %6.1f/%6.1f   bare %6.1f/%6.1f", rate, b + 1,
                  block.ours.wake.p50_us, block.ours.wake.p99_us, block.bare.p50_us,
                  block.bare.p99_us);
      if (block.theirs.ok) {
        std::printf("   cyclictest %4.0f/%4.0f   ratio %.2f/%.2f", block.theirs.latency.p50_us,
                    block.theirs.latency.p99_us,
                    ratio(block.ours.wake.p50_us, block.theirs.latency.p50_us),
                    ratio(block.ours.wake.p99_us, block.theirs.latency.p99_us));
      }
      if (block.flooded) {
        const bool with_dds = dds.paths_per_s > 0.0;
        std::printf(
            "   %s %6.1f/%6.1f (%s first)", with_dds ? "dds traffic" : "flooded",
            block.flooded->wake.p50_us, block.flooded->wake.p99_us,
            block.flood_first ? (with_dds ? "traffic" : "flooded") : (with_dds ? "idle" : "none"));
      }
      std::printf("   (%s first)\n", block.ours_first ? "ours" : "cyclictest");
    }
  }
  std::printf("load average after: %s\n", load_after.c_str());

  // JSON.
  utsname uts{};
  (void)::uname(&uts);
  const auto step_json = [&](Step step) {
    const auto& result = rt.result(step);
    return std::string("{\"requested\": ") + (result.requested ? "true" : "false") +
           ", \"granted\": " + (result.ok ? "true" : "false") + ", \"detail\": \"" +
           json_escape(result.detail) + "\"}";
  };
  std::string json = "{\n";
  json += "  \"machine\": {\"cpu\": \"" + json_escape(read_cpu_model()) +
          "\", \"cores\": " + std::to_string(::sysconf(_SC_NPROCESSORS_ONLN)) + ", \"kernel\": \"" +
          json_escape(uts.release) + "\", \"kernel_version\": \"" + json_escape(uts.version) +
          "\", \"loadavg_before\": \"" + json_escape(load_before) + "\", \"loadavg_after\": \"" +
          json_escape(load_after) + "\"},\n";
  json += "  \"config\": \"" + json_escape(config_path) + "\",\n";
  json += "  \"seconds_per_rate\": " + number(seconds) + ",\n";
  json += "  \"blocks_per_rate\": " + std::to_string(block_count) + ",\n";
  json += "  \"requests_per_s\": " + number(requests_per_s) + ",\n";
  json += "  \"dds_traffic\": ";
  if (dds.paths_per_s > 0.0) {
    json += "{\"paths_per_s_per_topic\": " + number(dds.paths_per_s) +
            ", \"tf_per_s\": " + number(kDdsTfPerSForJson) +
            ", \"domain_id\": " + std::to_string(dds.domain_id) + ", \"cyclonedds_uri\": \"" +
            json_escape(dds.uri) +
            "\", \"max_requests_per_s\": " + std::to_string(inputs.config.ros2.max_requests_per_s) +
            ", \"baseline\": \"idle: the same node built and started, no peer\"},\n";
  } else {
    json += "null,\n";
  }
  json += "  \"sched_fifo\": {\"priority\": " + std::to_string(inputs.config.loop.rt_priority) +
          ", \"granted\": " + std::string(fifo ? "true" : "false") + ", \"detail\": \"" +
          json_escape(rt.result(Step::fifo).detail) + "\"},\n";
  json += "  \"mlockall\": " + step_json(Step::lock_memory) + ",\n";
  json += "  \"timer_slack\": " + step_json(Step::timer_slack) + ",\n";
  json += "  \"affinity\": " + step_json(Step::affinity) + ",\n";
  json += "  \"pm_qos\": " + step_json(Step::pm_qos) + ",\n";
  const bool any_cyclictest =
      std::any_of(results.begin(), results.end(), [](const RateResult& r) { return r.theirs.ok; });
  json += "  \"cyclictest\": \"" +
          json_escape(any_cyclictest ? "available: " + cyclictest_exe
                                     : (results.empty() ? std::string("unavailable: not run")
                                                        : results.front().theirs.unavailable)) +
          "\",\n";
  json += "  \"rates\": [\n";
  for (std::size_t i = 0; i < results.size(); ++i) {
    const RateResult& r = results[i];
    const OurBlock& o = r.ours_total;
    const CyclictestResult& c = r.theirs;
    json += "    {\"period_ms\": " + std::to_string(r.period_ms) +
            ", \"rate_hz\": " + std::to_string(1000 / r.period_ms) +
            ", \"cycles\": " + std::to_string(o.cycles) +
            ", \"cycles_per_block\": " + std::to_string(r.cycles_per_block) +
            ", \"warmup_cycles_excluded_per_block\": " + std::to_string(kWarmupCycles) +
            ", \"late_cycles\": " + std::to_string(o.late_cycles) +
            ", \"skipped_periods\": " + std::to_string(o.skipped_periods) +
            ", \"tracking_cycles\": " + std::to_string(o.tracking_cycles) +
            ", \"final_state\": \"" + o.final_state + "\",\n";
    json += "     \"wake_latency_us\": " + percentiles_json(r.wake, true) + ",\n";
    json += "     \"compute_us\": " + percentiles_json(r.compute, false) + ",\n";
    json += "     \"bare_runner_wake_latency_us\": " + percentiles_json(r.bare, true) + ",\n";
    if (requests_per_s > 0.0) {
      // wake_latency_us and compute_us above are the runs without requests.
      const OurBlock& f = r.flood_total;
      json += "     \"requests\": {\"requests_per_s\": " + number(requests_per_s) +
              ", \"cycles\": " + std::to_string(f.cycles) +
              ", \"late_cycles\": " + std::to_string(f.late_cycles) +
              ", \"tracking_cycles\": " + std::to_string(f.tracking_cycles) +
              ",\n       \"wake_latency_us\": " + percentiles_json(r.flood_wake, true) +
              ",\n       \"compute_us\": " + percentiles_json(r.flood_compute, false) +
              ",\n       \"p99_ratio_to_none\": " +
              number(flood_ratio(r.flood_wake.p99_us, r.wake.p99_us)) +
              ", \"p99_ratio_per_block\": " + spread_json(r.flood_p99_ratio) +
              ",\n       \"counters\": " + requests_json(f.requests) + "},\n";
    }
#ifdef TCLF_WITH_DDS
    if (dds.paths_per_s > 0.0) {
      // wake_latency_us and compute_us above are the runs with the front end idle.
      const OurBlock& f = r.flood_total;
      json += "     \"dds_traffic\": {\"paths_per_s_per_topic\": " + number(dds.paths_per_s) +
              ", \"tf_per_s\": " + number(tclf::bench::kDdsTfPerS) +
              ", \"cycles\": " + std::to_string(f.cycles) +
              ", \"late_cycles\": " + std::to_string(f.late_cycles) +
              ", \"tracking_cycles\": " + std::to_string(f.tracking_cycles) +
              ",\n       \"wake_latency_us\": " + percentiles_json(r.flood_wake, true) +
              ",\n       \"compute_us\": " + percentiles_json(r.flood_compute, false) +
              ",\n       \"p99_ratio_to_idle\": " +
              number(flood_ratio(r.flood_wake.p99_us, r.wake.p99_us)) +
              ", \"p99_ratio_per_block\": " + spread_json(r.flood_p99_ratio) +
              ",\n       \"traffic\": " + tclf::bench::dds_traffic_json(f.dds) +
              ",\n       \"idle_node\": " + tclf::bench::dds_traffic_json(r.ours_total.dds) +
              "},\n";
    }
#endif
    json += "     \"blocks\": [";
    for (std::size_t b = 0; b < r.blocks.size(); ++b) {
      const BlockResult& block = r.blocks[b];
      json += std::string(b == 0 ? "" : ", ") + "{\"first\": \"" +
              (block.ours_first ? "ours" : "cyclictest") +
              "\", \"wake_latency_us\": " + percentiles_json(block.ours.wake, false) +
              ", \"bare_runner_us\": " + percentiles_json(block.bare, false);
#ifdef TCLF_WITH_DDS
      if (block.flooded && dds.paths_per_s > 0.0) {
        const OurBlock& f = *block.flooded;
        json += ", \"dds_traffic\": {\"first\": \"" +
                std::string(block.flood_first ? "traffic" : "idle") +
                "\", \"wake_latency_us\": " + percentiles_json(f.wake, false) +
                ", \"p99_ratio\": " + number(flood_ratio(f.wake.p99_us, block.ours.wake.p99_us)) +
                ", \"traffic\": " + tclf::bench::dds_traffic_json(f.dds) +
                ", \"idle_node\": " + tclf::bench::dds_traffic_json(block.ours.dds) + "}";
      }
#endif
      if (block.flooded && requests_per_s > 0.0) {
        const OurBlock& f = *block.flooded;
        json += ", \"flood\": {\"first\": \"" + std::string(block.flood_first ? "flood" : "none") +
                "\", \"wake_latency_us\": " + percentiles_json(f.wake, false) +
                ", \"p99_ratio\": " + number(flood_ratio(f.wake.p99_us, block.ours.wake.p99_us)) +
                ", \"requests\": " + requests_json(f.requests) + "}";
      }
      if (block.theirs.ok) {
        json += ", \"cyclictest_us\": " + percentiles_json(block.theirs.latency, false) +
                ", \"ratio\": {\"p50\": " +
                number(ratio(block.ours.wake.p50_us, block.theirs.latency.p50_us)) +
                ", \"p99\": " + number(ratio(block.ours.wake.p99_us, block.theirs.latency.p99_us)) +
                "}";
      }
      json += "}";
    }
    json += "],\n";
    if (c.ok) {
      json += "     \"cyclictest\": {\"command\": \"" + json_escape(c.command) +
              "\", \"samples\": " + std::to_string(c.samples) +
              ", \"histogram_overflows\": " + std::to_string(c.overflows) +
              ", \"avg_us\": " + number(c.sum_us / static_cast<double>(c.samples)) +
              ", \"latency_us\": " + percentiles_json(c.latency, true) + "},\n";
      json += "     \"bare_runner_ratio_to_cyclictest\": {\"p50\": " +
              number(ratio(r.bare.p50_us, c.latency.p50_us)) +
              ", \"p99\": " + number(ratio(r.bare.p99_us, c.latency.p99_us)) + "},\n";
      json += "     \"ratio_per_block\": {\"p50\": " + spread_json(r.p50_ratio) +
              ", \"p99\": " + spread_json(r.p99_ratio) + "},\n";
      json += "     \"ratio_to_cyclictest\": {\"p50\": " +
              number(ratio(r.wake.p50_us, c.latency.p50_us)) +
              ", \"p99\": " + number(ratio(r.wake.p99_us, c.latency.p99_us)) +
              ", \"p99_9\": " + number(ratio(r.wake.p999_us, c.latency.p999_us)) +
              ", \"max\": " + number(ratio(r.wake.max_us, c.latency.max_us)) + "}}";
    } else {
      json += "     \"cyclictest\": \"" + json_escape(c.unavailable) +
              "\",\n     \"ratio_to_cyclictest\": null}";
    }
    json += i + 1 < results.size() ? ",\n" : "\n";
  }
  json += "  ]\n}\n";
  const std::string json_path = out_dir + "/loop_latency.json";
  std::FILE* file = std::fopen(json_path.c_str(), "w");
  if (file == nullptr) {
    std::fprintf(stderr, "tclf-loop-latency: cannot write %s: %s\n", json_path.c_str(),
                 std::strerror(errno));
    return 1;
  }
  std::fputs(json.c_str(), file);
  std::fclose(file);
  std::printf("\nwrote %s\n", json_path.c_str());
  return 0;
}
