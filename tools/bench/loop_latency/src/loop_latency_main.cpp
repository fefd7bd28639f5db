// tclf-loop-latency [--seconds S] [--out DIR] [--config FILE] [--cyclictest PATH]
// The firmware's ControlLoop in real time: MonotonicClock, absolute deadlines (clock_nanosleep
// TIMER_ABSTIME through Clock::sleep_until_ns), cycle() called once per period on the virtual bus
// with the simulated drive polled in the same thread, so no bus or second process is measured.
// Per cycle it records the wake-up latency (actual − planned wake) and the compute time of
// cycle(); at 1 kHz and 100 Hz. Then cyclictest runs with the same period, priority and duration
// and our percentiles are given as ratios to its. Prints a table, writes DIR/loop_latency.json.
#include <sched.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/utsname.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "tclf/bench/json_text.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/virtual_can.hpp"
#include "tclf/protocol/protocol.hpp"
#include "tclf/robot_sim/robot_sim_node.hpp"
#include "tclf/robot_sim/sim_config.hpp"

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

constexpr int kRtPriority = 80;
constexpr std::int64_t kWarmupCycles = 10;  // first cycles fault in caches and pages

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

Percentiles percentiles_of(std::vector<std::int64_t>& samples_ns) {
  std::sort(samples_ns.begin(), samples_ns.end());
  Percentiles p;
  p.p50_us = quantile_us(samples_ns, 0.50);
  p.p99_us = quantile_us(samples_ns, 0.99);
  p.p999_us = quantile_us(samples_ns, 0.999);
  p.max_us = samples_ns.empty() ? kNaN : static_cast<double>(samples_ns.back()) * 1e-3;
  return p;
}

struct RealTimeSetup {
  bool fifo = false;
  bool locked = false;
  std::string fifo_detail;
  std::string lock_detail;
};

RealTimeSetup try_real_time() {
  RealTimeSetup rt;
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    rt.locked = true;
    rt.lock_detail = "mlockall(MCL_CURRENT | MCL_FUTURE) ok";
  } else {
    rt.lock_detail = std::string("not permitted: mlockall: ") + std::strerror(errno) +
                     " (needs CAP_IPC_LOCK or a large RLIMIT_MEMLOCK)";
  }
  sched_param param{};
  param.sched_priority = kRtPriority;
  if (::sched_setscheduler(0, SCHED_FIFO, &param) == 0) {
    rt.fifo = true;
    rt.fifo_detail = "SCHED_FIFO priority 80 ok";
  } else {
    rt.fifo_detail = std::string("not permitted: sched_setscheduler(SCHED_FIFO, 80): ") +
                     std::strerror(errno) +
                     " (run as root, with CAP_SYS_NICE, or raise RLIMIT_RTPRIO); measured under "
                     "SCHED_OTHER";
  }
  return rt;
}

struct OurResult {
  int period_ms = 0;
  std::uint64_t cycles = 0;
  std::uint64_t late_cycles = 0;      // ended after the next deadline
  std::uint64_t skipped_periods = 0;  // deadlines dropped to catch up
  std::uint64_t tracking_cycles = 0;
  std::string final_state;
  Percentiles wake;
  Percentiles compute;
};

// Our own absolute-deadline loop around cycle(): run() keeps only a 4 µs-bin histogram, we want
// every sample. Same clock calls as run(): sleep_until_ns(deadline), then now_ns().
std::optional<OurResult> measure_loop(const char* config_path, int period_ms, double seconds) {
  auto config = tclf::firmware::load_config(config_path);
  if (!config) {
    std::fprintf(stderr, "tclf-loop-latency: %s\n", config.error().text.data());
    return std::nullopt;
  }
  auto sim_config = tclf::robot_sim::load_sim_config(config_path);
  if (!sim_config) {
    std::fprintf(stderr, "tclf-loop-latency: %s\n", sim_config.error().text.data());
    return std::nullopt;
  }
  config->loop.period_ms = period_ms;
  if (auto valid = tclf::firmware::validate_config(*config); !valid) {
    std::fprintf(stderr, "tclf-loop-latency: period %d ms: %s\n", period_ms,
                 valid.error().text.data());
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
  auto loop = tclf::firmware::ControlLoop::create(*config, **controller_bus, clock, nullptr);
  if (!loop) {
    std::fprintf(stderr, "tclf-loop-latency: %s\n", loop.error().text.data());
    return std::nullopt;
  }
  tclf::robot_sim::RobotSimNode drive(*sim_config, **drive_bus, clock);
  drive.start();

  const std::int64_t period_ns = loop->period_ns();
  const auto total_cycles =
      static_cast<std::int64_t>(std::ceil(seconds * 1e9 / static_cast<double>(period_ns)));
  std::vector<std::int64_t> wake_ns;
  std::vector<std::int64_t> compute_ns;
  wake_ns.reserve(static_cast<std::size_t>(total_cycles));
  compute_ns.reserve(static_cast<std::size_t>(total_cycles));

  OurResult result;
  result.period_ms = period_ms;
  tclf::protocol::AliveCounter supervisor_counter;
  const std::int64_t start_ns = clock.now_ns();
  std::int64_t next_enable_ns = start_ns + 300'000'000;
  int enable_attempts = 0;
  bool ever_tracking = false;
  std::int64_t deadline_ns = start_ns + period_ns;

  for (std::int64_t k = 0; k < total_cycles; ++k) {
    clock.sleep_until_ns(deadline_ns);
    const std::int64_t woke_ns = clock.now_ns();
    // The supervisor's enable (as in the SIL) so that the controller really tracks.
    if (!ever_tracking && enable_attempts < 10 && woke_ns >= next_enable_ns &&
        loop->state() == tclf::firmware::ControllerState::idle) {
      const tclf::protocol::SupervisorCommand enable{tclf::protocol::SupervisorAction::enable, 0};
      (void)(*supervisor_bus)->send(tclf::protocol::encode(enable, supervisor_counter.next()));
      ++enable_attempts;
      next_enable_ns = woke_ns + 200'000'000;
    }
    drive.poll();
    const std::int64_t begin_ns = clock.now_ns();
    const tclf::firmware::CycleReport report = loop->cycle();
    const std::int64_t end_ns = clock.now_ns();
    if (report.state == tclf::firmware::ControllerState::tracking) {
      ever_tracking = true;
      ++result.tracking_cycles;
    }
    if (k >= kWarmupCycles) {
      wake_ns.push_back(woke_ns - deadline_ns);
      compute_ns.push_back(end_ns - begin_ns);
    }
    ++result.cycles;
    deadline_ns += period_ns;
    if (end_ns > deadline_ns) {
      ++result.late_cycles;
      // Catch up as run() does: drop the deadlines already missed.
      while (deadline_ns < end_ns) {
        deadline_ns += period_ns;
        ++result.skipped_periods;
      }
    }
  }
  result.final_state = tclf::firmware::to_string(loop->state());
  result.wake = percentiles_of(wake_ns);
  result.compute = percentiles_of(compute_ns);
  return result;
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
  double avg_us = kNaN;
  Percentiles latency;
};

// cyclictest -q -h prints "bin count" lines (1 µs bins) and "# Total/Min/Avg/Max/Histogram
// Overflows" lines. Percentiles by nearest rank; ranks in the overflow go to the max.
CyclictestResult run_cyclictest(const std::string& exe, int period_ms, double seconds,
                                int histogram_max_us) {
  CyclictestResult r;
  if (exe.empty()) {
    r.unavailable = "unavailable: cyclictest not found (Debian package rt-tests)";
    return r;
  }
  const long duration_s = std::max(1L, std::lround(seconds));
  char command[512];
  std::snprintf(command, sizeof command, "%s -m -p%d -i%d -D%ld -q -h%d 2>&1", exe.c_str(),
                kRtPriority, period_ms * 1000, duration_s, histogram_max_us);
  r.command = command;
  std::FILE* pipe = ::popen(command, "r");
  if (pipe == nullptr) {
    r.unavailable = std::string("unavailable: popen failed: ") + std::strerror(errno);
    return r;
  }
  std::vector<std::uint64_t> histogram(static_cast<std::size_t>(histogram_max_us) + 1, 0);
  std::string first_other_line;
  bool saw_total = false;
  char line[512];
  while (std::fgets(line, sizeof line, pipe) != nullptr) {
    unsigned long long a = 0;
    unsigned long long b = 0;
    if (line[0] != '#' && std::sscanf(line, "%llu %llu", &a, &b) == 2) {
      if (a < histogram.size()) histogram[a] += b;
    } else if (std::sscanf(line, "# Total: %llu", &a) == 1) {
      r.samples = a;
      saw_total = true;
    } else if (std::sscanf(line, "# Max Latencies: %llu", &a) == 1) {
      r.latency.max_us = static_cast<double>(a);
    } else if (std::sscanf(line, "# Avg Latencies: %llu", &a) == 1) {
      r.avg_us = static_cast<double>(a);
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
  const auto quantile = [&](double q) {
    const auto rank =
        static_cast<std::uint64_t>(std::max(1.0, std::ceil(q * static_cast<double>(r.samples))));
    std::uint64_t seen = 0;
    for (std::size_t us = 0; us < histogram.size(); ++us) {
      seen += histogram[us];
      if (seen >= rank) return static_cast<double>(us);
    }
    return r.latency.max_us;  // in the overflow
  };
  r.latency.p50_us = quantile(0.50);
  r.latency.p99_us = quantile(0.99);
  r.latency.p999_us = quantile(0.999);
  r.ok = true;
  return r;
}

double ratio(double ours, double theirs) {
  // cyclictest has 1 µs resolution; a 0 µs reading has no meaningful ratio.
  if (!std::isfinite(ours) || !std::isfinite(theirs) || theirs <= 0.0) return kNaN;
  return ours / theirs;
}

std::string percentiles_json(const Percentiles& p, bool with_p999) {
  std::string out = "{\"p50\": " + number(p.p50_us) + ", \"p99\": " + number(p.p99_us);
  if (with_p999) out += ", \"p99_9\": " + number(p.p999_us);
  out += ", \"max\": " + number(p.max_us) + "}";
  return out;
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

int usage(const char* why) {
  std::fprintf(stderr,
               "tclf-loop-latency: %s\nusage: tclf-loop-latency [--seconds S] [--out DIR] "
               "[--config FILE] [--cyclictest PATH]\n",
               why);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 10.0;
  std::string out_dir = ".";
  std::string config_path = TCLF_DEFAULT_CONFIG;
  std::string cyclictest_name = "cyclictest";
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--seconds" && has_value) {
      seconds = std::strtod(argv[++i], nullptr);
    } else if (arg == "--out" && has_value) {
      out_dir = argv[++i];
    } else if (arg == "--config" && has_value) {
      config_path = argv[++i];
    } else if (arg == "--cyclictest" && has_value) {
      cyclictest_name = argv[++i];
    } else {
      return usage("unknown or incomplete option");
    }
  }
  if (!(seconds > 0.0 && seconds <= 3600.0)) return usage("--seconds must be in (0, 3600]");
  if (::mkdir(out_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "tclf-loop-latency: cannot create %s: %s\n", out_dir.c_str(),
                 std::strerror(errno));
    return 1;
  }

  const RealTimeSetup rt = try_real_time();
  std::printf("real time: %s\n           %s\n", rt.fifo_detail.c_str(), rt.lock_detail.c_str());
  if (!rt.fifo) std::printf("WARNING: not real time; the numbers below are SCHED_OTHER numbers\n");
  const std::string cyclictest_exe = find_in_path(cyclictest_name);

  struct RateResult {
    OurResult ours;
    CyclictestResult theirs;
  };
  std::vector<RateResult> results;
  for (const int period_ms : {1, 10}) {
    std::printf("measuring the control loop at %d Hz for %.1f s...\n", 1000 / period_ms, seconds);
    std::fflush(stdout);
    auto ours = measure_loop(config_path.c_str(), period_ms, seconds);
    if (!ours) return 1;
    std::printf("measuring cyclictest at %d Hz for %.1f s...\n", 1000 / period_ms, seconds);
    std::fflush(stdout);
    const int histogram_max_us = 10 * period_ms * 1000;
    results.push_back(
        {*ours, run_cyclictest(cyclictest_exe, period_ms, seconds, histogram_max_us)});
  }

  // Table.
  std::printf("\n%-7s %-10s %9s %9s %9s %9s   %s\n", "rate", "source", "p50 µs", "p99 µs",
              "p99.9 µs", "max µs", "notes");
  for (const RateResult& r : results) {
    const OurResult& o = r.ours;
    char rate[16];
    std::snprintf(rate, sizeof rate, "%d Hz", 1000 / o.period_ms);
    std::printf("%-7s %-10s %9.1f %9.1f %9.1f %9.1f   wake latency, %llu cycles, %llu late\n", rate,
                "tclf loop", o.wake.p50_us, o.wake.p99_us, o.wake.p999_us, o.wake.max_us,
                static_cast<unsigned long long>(o.cycles),
                static_cast<unsigned long long>(o.late_cycles));
    std::printf("%-7s %-10s %9.1f %9.1f %9s %9.1f   compute of cycle(), final state %s\n", rate,
                "tclf loop", o.compute.p50_us, o.compute.p99_us, "-", o.compute.max_us,
                o.final_state.c_str());
    if (r.theirs.ok) {
      const Percentiles& c = r.theirs.latency;
      std::printf("%-7s %-10s %9.0f %9.0f %9.0f %9.0f   %llu samples, %llu overflows\n", rate,
                  "cyclictest", c.p50_us, c.p99_us, c.p999_us, c.max_us,
                  static_cast<unsigned long long>(r.theirs.samples),
                  static_cast<unsigned long long>(r.theirs.overflows));
      std::printf("%-7s %-10s %9.2f %9.2f %9.2f %9.2f   ours / cyclictest\n", rate, "ratio",
                  ratio(o.wake.p50_us, c.p50_us), ratio(o.wake.p99_us, c.p99_us),
                  ratio(o.wake.p999_us, c.p999_us), ratio(o.wake.max_us, c.max_us));
    } else {
      std::printf("%-7s %-10s %s\n", rate, "cyclictest", r.theirs.unavailable.c_str());
    }
  }

  // JSON.
  utsname uts{};
  (void)::uname(&uts);
  std::string json = "{\n";
  json += "  \"machine\": {\"cpu\": \"" + json_escape(read_cpu_model()) +
          "\", \"cores\": " + std::to_string(::sysconf(_SC_NPROCESSORS_ONLN)) + ", \"kernel\": \"" +
          json_escape(uts.release) + "\", \"kernel_version\": \"" + json_escape(uts.version) +
          "\"},\n";
  json += "  \"config\": \"" + json_escape(config_path) + "\",\n";
  json += "  \"seconds_per_rate\": " + number(seconds) + ",\n";
  json += "  \"sched_fifo\": {\"priority\": 80, \"granted\": " +
          std::string(rt.fifo ? "true" : "false") + ", \"detail\": \"" +
          json_escape(rt.fifo_detail) + "\"},\n";
  json += "  \"mlockall\": {\"granted\": " + std::string(rt.locked ? "true" : "false") +
          ", \"detail\": \"" + json_escape(rt.lock_detail) + "\"},\n";
  const bool any_cyclictest =
      std::any_of(results.begin(), results.end(), [](const RateResult& r) { return r.theirs.ok; });
  json += "  \"cyclictest\": \"" +
          json_escape(any_cyclictest ? "available: " + cyclictest_exe
                                     : (results.empty() ? std::string("unavailable: not run")
                                                        : results.front().theirs.unavailable)) +
          "\",\n";
  json += "  \"rates\": [\n";
  for (std::size_t i = 0; i < results.size(); ++i) {
    const OurResult& o = results[i].ours;
    const CyclictestResult& c = results[i].theirs;
    json += "    {\"period_ms\": " + std::to_string(o.period_ms) +
            ", \"rate_hz\": " + std::to_string(1000 / o.period_ms) +
            ", \"cycles\": " + std::to_string(o.cycles) +
            ", \"warmup_cycles_excluded\": " + std::to_string(kWarmupCycles) +
            ", \"late_cycles\": " + std::to_string(o.late_cycles) +
            ", \"skipped_periods\": " + std::to_string(o.skipped_periods) +
            ", \"tracking_cycles\": " + std::to_string(o.tracking_cycles) +
            ", \"final_state\": \"" + o.final_state + "\",\n";
    json += "     \"wake_latency_us\": " + percentiles_json(o.wake, true) + ",\n";
    json += "     \"compute_us\": " + percentiles_json(o.compute, false) + ",\n";
    if (c.ok) {
      json += "     \"cyclictest\": {\"command\": \"" + json_escape(c.command) +
              "\", \"samples\": " + std::to_string(c.samples) +
              ", \"histogram_overflows\": " + std::to_string(c.overflows) +
              ", \"avg_us\": " + number(c.avg_us) +
              ", \"latency_us\": " + percentiles_json(c.latency, true) + "},\n";
      json += "     \"ratio_to_cyclictest\": {\"p50\": " +
              number(ratio(o.wake.p50_us, c.latency.p50_us)) +
              ", \"p99\": " + number(ratio(o.wake.p99_us, c.latency.p99_us)) +
              ", \"p99_9\": " + number(ratio(o.wake.p999_us, c.latency.p999_us)) +
              ", \"max\": " + number(ratio(o.wake.max_us, c.latency.max_us)) + "}}";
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
