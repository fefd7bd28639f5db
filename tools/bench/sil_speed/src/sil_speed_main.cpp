// tclf-sil-speed: see kUsage.
// 1. Throughput: the lock-step SIL (tclf::sil::run_scenario: ControlLoop + simulated chair on the
//    virtual bus, SimulatedClock) on the wheelchair scenario, timed with a monotonic clock:
//    simulated seconds per wall-clock second, single thread; also per second of the thread's
//    CPU time (the same on an idle core, robust when other jobs share the machine).
// 2. Monte Carlo: initial errors (position offset in a random direction, heading offset with a
//    random sign, several magnitudes) x odometry noise ([sim] odom_noise) x controller
//    ([controller] type), for the wheelchair and the paper scenario. Success = final_error_norm
//    < threshold, no violating cycle, final state IDLE. Independent runs on a pool of
//    hardware_concurrency std::threads; each run builds its own bus, clock and loop.
// Prints tables, writes DIR/sil_speed.json.
#include <getopt.h>
#include <sys/stat.h>
#include <sys/utsname.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <numbers>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "tclf/bench/json_text.hpp"
#include "tclf/cli.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/sil/sil_runner.hpp"
#include "tclf/version.hpp"

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

constexpr std::array<const char*, 3> kControllers = {"proposed", "norm_constrained",
                                                     "scaled_sontag"};

using tclf::bench::json_escape;
std::string number(double value) { return tclf::bench::json_number(value); }

bool read_file(const std::string& path, std::string& text) {
  std::FILE* file = std::fopen(path.c_str(), "r");
  if (file == nullptr) return false;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, file)) > 0) text.append(buffer, n);
  std::fclose(file);
  return true;
}

bool write_file(const std::string& path, const std::string& text) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (file == nullptr) return false;
  const bool ok = std::fwrite(text.data(), 1, text.size(), file) == text.size();
  return std::fclose(file) == 0 && ok;
}

// A copy of the scenario TOML with [controller] type (and for another controller than proposed
// [safety] region and a certified [envelope] mode "uncertified"), [trajectory] initial_pose (the
// odometry's start), [sim] initial_pose_true (the chair's true start, the same pose), [sim]
// odom_noise and [sim] seed replaced. Line based: the deploy files keep one key per line.
std::string variant_toml(const std::string& base, const char* controller, const double pose[3],
                         double odom_noise, std::uint64_t seed) {
  char pose_text[128];
  std::snprintf(pose_text, sizeof pose_text, "[%.9g, %.9g, %.9g]", pose[0], pose[1], pose[2]);
  // W is certified for the proposed controller only (the file's certificate covers its
  // [controller]): the others run with W unknown, as tclf-controller would require.
  const bool uncertified = std::string_view(controller) != "proposed";
  const bool certified_envelope = base.find("\nmode = \"certified\"") != std::string::npos;
  std::string out;
  std::string section;
  std::size_t begin = 0;
  while (begin < base.size()) {
    std::size_t end = base.find('\n', begin);
    if (end == std::string::npos) end = base.size();
    const std::string line = base.substr(begin, end - begin);
    begin = end + 1;
    std::string_view trimmed = line;
    while (!trimmed.empty() && trimmed.front() == ' ') trimmed.remove_prefix(1);
    const auto key_is = [&](std::string_view key) {
      return trimmed.starts_with(key) &&
             trimmed.substr(key.size()).find_first_not_of(' ') != std::string_view::npos &&
             trimmed.substr(key.size())[trimmed.substr(key.size()).find_first_not_of(' ')] == '=';
    };
    if (trimmed.starts_with("[")) {
      section = std::string(trimmed.substr(0, trimmed.find(']') + 1));
      out += line + "\n";
      if (section == "[safety]" && uncertified)
        out += "region = \"uncertified\"\nalpha_max = 0.0\n";
      if (section == "[envelope]" && uncertified && certified_envelope)
        out += "mode = \"uncertified\"\nalpha_max = 0.0\n";
      if (section == "[sim]") {
        char sim_keys[320];
        std::snprintf(sim_keys, sizeof sim_keys,
                      "initial_pose_true = %s\nodom_noise = %.9g\nseed = %llu\n", pose_text,
                      odom_noise, static_cast<unsigned long long>(seed));
        out += sim_keys;
      }
      continue;
    }
    if (section == "[controller]" && key_is("type")) {
      out += std::string("type = \"") + controller + "\"\n";
    } else if (section == "[safety]" && uncertified &&
               (key_is("region") || key_is("alpha_max") || key_is("certificate"))) {
      // written right after the [safety] header
    } else if (section == "[envelope]" && uncertified && certified_envelope &&
               (key_is("mode") || key_is("alpha_max") || key_is("certificate"))) {
      // alpha_max(E) is certified for the proposed controller only: written after the header
    } else if (section == "[trajectory]" && key_is("initial_pose")) {
      out += std::string("initial_pose = ") + pose_text + "\n";
    } else if (section == "[sim]" &&
               (key_is("initial_pose_true") || key_is("odom_noise") || key_is("seed"))) {
      // replaced right after the [sim] header
    } else {
      out += line + "\n";
    }
  }
  if (base.find("\n[sim]") == std::string::npos) {
    char sim_table[320];
    std::snprintf(sim_table, sizeof sim_table,
                  "\n[sim]\ninitial_pose_true = %s\nodom_noise = %.9g\nseed = %llu\n", pose_text,
                  odom_noise, static_cast<unsigned long long>(seed));
    out += sim_table;
  }
  return out;
}

// A scenario file through the firmware's start-up as far as validate(): its config and the
// trajectory validation built.
tclf::firmware::Startup validated_scenario(const std::string& path) {
  tclf::firmware::StartupRequest request;
  request.config_path = path.c_str();
  request.use = tclf::firmware::ConfigUse::library;
  request.through = tclf::firmware::StartupStage::validated;
  return tclf::firmware::bootstrap(request);
}

// splitmix64: deterministic directions and signs for the initial errors.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}
double uniform01(std::uint64_t x) { return static_cast<double>(mix(x) >> 11) * 0x1.0p-53; }

struct Scenario {
  std::string name;
  std::string path;
  std::string text;
  std::array<double, 3> x_d0{};                // reference pose at t = 0
  std::vector<std::array<double, 2>> offsets;  // (position [m], heading [rad]) magnitudes
};

struct Job {
  std::size_t scenario = 0;
  std::size_t controller = 0;
  std::size_t offset = 0;
  std::size_t noise = 0;
  std::uint64_t sample = 0;
};

struct JobResult {
  bool ran = false;
  bool success = false;
  std::string error;
  double final_error_norm = kNaN;
  double final_true_error_norm = kNaN;
  double sim_s = 0.0;
  std::uint64_t violating_cycles = 0;
  std::string final_state;
};

struct Cell {
  std::uint64_t runs = 0;
  std::uint64_t successes = 0;
  std::uint64_t violating_runs = 0;
  std::uint64_t not_idle = 0;
  double sum_final_error = 0.0;
  double max_final_error = 0.0;
  double sum_true_error = 0.0;
  std::string invalid;  // the config error, when this controller does not accept the scenario
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// CPU time of the calling thread: on a machine shared with other jobs the wall time of a run
// also counts the time the thread waited for a core; this does not.
double thread_cpu_s() {
  timespec ts{};
  (void)::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

constexpr const char* kUsage =
    "usage: tclf-sil-speed [--quick] [--out DIR] [--deploy DIR] [--threshold E] [--threads N]\n"
    "                      [--samples K]\n"
    "Lock-step SIL throughput (simulated seconds per wall-clock and per CPU second) and a Monte\n"
    "Carlo sweep of initial errors x odometry noise x controller on the wheelchair and the paper\n"
    "scenario, on a pool of threads. Prints tables, writes DIR/sil_speed.json.\n"
    "\n"
    "  -q, --quick          a short throughput run and few samples (smoke tests)\n"
    "  -o, --out DIR        output directory (default .)\n"
    "  -d, --deploy DIR     where wheelchair.toml and paper.toml are (default firmware/deploy)\n"
    "      --threshold E    success: final error norm below E (default 0.05)\n"
    "  -j, --threads N      worker threads (default: the number of CPUs)\n"
    "      --samples K      Monte Carlo samples per cell (default 8; 125 gives 10,000 runs)\n"
    "  -h, --help           this text\n"
    "  -V, --version        print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "measured and DIR/sil_speed.json written"},
    {1, "error (a config refused, a run failed, DIR not writable)"},
    {tclf::cli::kUsageStatus, "usage error"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-sil-speed", kUsage, kExitStatuses};

int usage(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

using tclf::cli::parse_number;

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  std::string out_dir = ".";
  std::string deploy_dir = TCLF_DEPLOY_DIR;
  double threshold = 0.05;
  unsigned threads = std::max(1u, std::thread::hardware_concurrency());
  long samples_option = 0;  // 0: the default for --quick or not
  enum { kThreshold = 256, kSamples };
  static const option kOptions[] = {{"quick", no_argument, nullptr, 'q'},
                                    {"out", required_argument, nullptr, 'o'},
                                    {"deploy", required_argument, nullptr, 'd'},
                                    {"threshold", required_argument, nullptr, kThreshold},
                                    {"threads", required_argument, nullptr, 'j'},
                                    {"samples", required_argument, nullptr, kSamples},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  double value = 0.0;
  for (int opt; (opt = getopt_long(argc, argv, ":qo:d:j:hV", kOptions, nullptr)) != -1;) {
    const bool numeric = opt == kThreshold || opt == 'j' || opt == kSamples;
    if (numeric && (!parse_number(optarg, value) || !(value > 0.0))) {
      return usage(tclf::cli::given_option(argv) + " needs a positive number");
    }
    switch (opt) {
      case 'q':
        quick = true;
        break;
      case 'o':
        out_dir = optarg;
        break;
      case 'd':
        deploy_dir = optarg;
        break;
      case kThreshold:
        threshold = value;
        break;
      case 'j':
        threads = static_cast<unsigned>(std::clamp(value, 1.0, 4096.0));
        break;
      case kSamples:
        samples_option = static_cast<long>(std::clamp(value, 1.0, 1e6));
        break;
      default:
        return tclf::cli::common_option(opt, kProgram, argv, 0);
    }
  }
  if (optind < argc) return usage(std::string("unexpected argument ") + argv[optind]);
  if (::mkdir(out_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "tclf-sil-speed: cannot create %s: %s\n", out_dir.c_str(),
                 std::strerror(errno));
    return 1;
  }
  char tmp_template[] = "/tmp/tclf-sil-speed-XXXXXX";
  const char* tmp_dir = ::mkdtemp(tmp_template);
  if (tmp_dir == nullptr) {
    std::fprintf(stderr, "tclf-sil-speed: mkdtemp: %s\n", std::strerror(errno));
    return 1;
  }

  // 1. Throughput, single thread.
  const std::string wheelchair_path = deploy_dir + "/wheelchair.toml";
  const int throughput_runs = quick ? 1 : 5;
  std::vector<double> speeds;
  std::vector<double> cpu_speeds;  // simulated s per thread-CPU s
  double cycles_per_s = 0.0;
  double sim_s_per_run = 0.0;
  const auto wheelchair = validated_scenario(wheelchair_path);
  const double period_s =
      wheelchair.ok() ? wheelchair.config->config().loop.period_ms * 1e-3 : 0.01;
  for (int r = 0; r < throughput_runs; ++r) {
    tclf::sil::SilOptions options;
    options.config_path = wheelchair_path;
    options.quiet = true;
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0_s = thread_cpu_s();
    const auto summary = tclf::sil::run_scenario(options);
    const double cpu_s = thread_cpu_s() - cpu0_s;
    const double wall_s = seconds_since(t0);
    if (!summary) {
      std::fprintf(stderr, "tclf-sil-speed: %s: %s\n", wheelchair_path.c_str(),
                   summary.error().text.data());
      return 1;
    }
    sim_s_per_run = static_cast<double>(summary->cycles) * period_s;
    speeds.push_back(sim_s_per_run / wall_s);
    cpu_speeds.push_back(sim_s_per_run / cpu_s);
    cycles_per_s = std::max(cycles_per_s, static_cast<double>(summary->cycles) / wall_s);
  }
  std::sort(speeds.begin(), speeds.end());
  std::sort(cpu_speeds.begin(), cpu_speeds.end());
  const double median_speed = speeds[speeds.size() / 2];
  const double median_cpu_speed = cpu_speeds[cpu_speeds.size() / 2];
  std::printf(
      "SIL throughput (wheelchair.toml, lock-step, 1 thread, %d runs): median %.0f, best "
      "%.0f simulated s per wall s (%.1f s simulated per run, best %.0f cycles/s); median %.0f "
      "simulated s per thread-CPU s\n\n",
      throughput_runs, median_speed, speeds.back(), sim_s_per_run, cycles_per_s, median_cpu_speed);

  // 2. Monte Carlo.
  std::vector<Scenario> scenarios;
  scenarios.push_back({"wheelchair", wheelchair_path, {}, {}, {}});
  scenarios.push_back({"paper", deploy_dir + "/paper.toml", {}, {}, {}});
  scenarios[0].offsets = {{0.1, 0.1}, {0.3, 0.3}, {0.6, 0.6}, {1.0, 1.0}};
  scenarios[1].offsets = {{0.5, 0.2}, {1.5, 0.5}, {3.6, 1.05}, {5.0, 1.5}};
  const std::vector<double> noises =
      quick ? std::vector<double>{0.0, 0.05} : std::vector<double>{0.0, 0.01, 0.03, 0.1};
  const std::uint64_t samples =
      samples_option > 0 ? static_cast<std::uint64_t>(samples_option) : (quick ? 1 : 8);
  for (Scenario& s : scenarios) {
    if (!read_file(s.path, s.text)) {
      std::fprintf(stderr, "tclf-sil-speed: cannot read %s\n", s.path.c_str());
      return 1;
    }
    auto startup = validated_scenario(s.path);
    if (!startup.ok()) {
      std::fprintf(stderr, "tclf-sil-speed: %s\n", startup.message().c_str());
      return 1;
    }
    const auto ref = tclf::firmware::reference_at(startup.config->trajectory(), 0.0);
    s.x_d0 = {ref.x_d(0), ref.x_d(1), ref.x_d(2)};
  }
  if (quick) {
    for (Scenario& s : scenarios) s.offsets.resize(2);
  }

  // Which controllers each scenario accepts (config validation, e.g. norm_constrained needs the
  // ball constraint).
  std::vector<std::vector<std::string>> invalid(scenarios.size(),
                                                std::vector<std::string>(kControllers.size()));
  std::vector<Job> jobs;
  for (std::size_t si = 0; si < scenarios.size(); ++si) {
    for (std::size_t ci = 0; ci < kControllers.size(); ++ci) {
      const double pose[3] = {scenarios[si].x_d0[0], scenarios[si].x_d0[1], scenarios[si].x_d0[2]};
      const std::string text = variant_toml(scenarios[si].text, kControllers[ci], pose, 0.0, 1);
      if (auto parsed = tclf::firmware::parse_config(text); !parsed) {
        invalid[si][ci] = std::string("invalid: ") + parsed.error().text.data();
        continue;
      }
      for (std::size_t oi = 0; oi < scenarios[si].offsets.size(); ++oi) {
        for (std::size_t ni = 0; ni < noises.size(); ++ni) {
          for (std::uint64_t k = 0; k < samples; ++k) jobs.push_back({si, ci, oi, ni, k});
        }
      }
    }
  }

  std::vector<JobResult> results(jobs.size());
  std::atomic<std::size_t> next_job{0};
  const auto worker = [&](unsigned worker_index) {
    for (;;) {
      const std::size_t j = next_job.fetch_add(1, std::memory_order_relaxed);
      if (j >= jobs.size()) return;
      const Job& job = jobs[j];
      const Scenario& s = scenarios[job.scenario];
      // Same seed for the same (scenario, offset, noise, sample) across controllers: every
      // controller sees the same initial errors and noise sequence.
      // (Unique for samples < 101 as before; larger sweeps add the hundreds above 2^32.)
      const std::uint64_t seed = 1 + job.scenario * 1'000'003ULL + job.offset * 10'007ULL +
                                 job.noise * 101ULL + job.sample % 100 +
                                 (job.sample / 100) * 0x100000000ULL;
      const double direction = 2.0 * std::numbers::pi * uniform01(seed);
      const double sign = uniform01(seed ^ 0xABCDEFULL) < 0.5 ? -1.0 : 1.0;
      const auto [pos_m, head_rad] = s.offsets[job.offset];
      const double pose[3] = {s.x_d0[0] + pos_m * std::cos(direction),
                              s.x_d0[1] + pos_m * std::sin(direction), s.x_d0[2] + sign * head_rad};
      const std::string path =
          std::string(tmp_dir) + "/run_" + std::to_string(worker_index) + ".toml";
      JobResult& r = results[j];
      if (!write_file(path, variant_toml(s.text, kControllers[job.controller], pose,
                                         noises[job.noise], seed))) {
        r.error = "cannot write " + path;
        continue;
      }
      tclf::sil::SilOptions options;
      options.config_path = path;
      options.quiet = true;
      const auto summary = tclf::sil::run_scenario(options);
      (void)::unlink(path.c_str());
      if (!summary) {
        r.error = summary.error().text.data();
        continue;
      }
      r.ran = true;
      r.final_error_norm = summary->final_error_norm;
      r.final_true_error_norm = summary->final_true_error_norm;
      r.violating_cycles = summary->violating_cycles;
      r.final_state = summary->final_state;
      r.sim_s = static_cast<double>(summary->cycles) * 0.01;
      r.success = summary->tracking_cycles > 0 && summary->final_error_norm < threshold &&
                  summary->violating_cycles == 0 && summary->final_state == "IDLE";
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker, t);
  for (std::thread& t : pool) t.join();
  const double mc_wall_s = seconds_since(t0);
  (void)::rmdir(tmp_dir);

  // Aggregate per scenario x controller x offset x noise.
  const std::size_t n_off = scenarios[0].offsets.size();
  const auto cell_index = [&](std::size_t si, std::size_t ci, std::size_t oi, std::size_t ni) {
    return ((si * kControllers.size() + ci) * n_off + oi) * noises.size() + ni;
  };
  std::vector<Cell> cells(scenarios.size() * kControllers.size() * n_off * noises.size());
  double total_sim_s = 0.0;
  std::uint64_t failed_to_run = 0;
  std::string first_run_error;
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    const Job& job = jobs[j];
    const JobResult& r = results[j];
    Cell& c = cells[cell_index(job.scenario, job.controller, job.offset, job.noise)];
    ++c.runs;
    if (!r.ran) {
      ++failed_to_run;
      if (first_run_error.empty()) first_run_error = r.error;
      continue;
    }
    total_sim_s += r.sim_s;
    if (r.success) ++c.successes;
    if (r.violating_cycles > 0) ++c.violating_runs;
    if (r.final_state != "IDLE") ++c.not_idle;
    c.sum_final_error += r.final_error_norm;
    c.max_final_error = std::max(c.max_final_error, r.final_error_norm);
    c.sum_true_error += r.final_true_error_norm;
  }

  std::printf(
      "Monte Carlo: %zu runs on %u threads in %.2f s wall (%.0f simulated s per wall s "
      "in total); success = final ‖e‖ < %.3g, no violating cycle, final state IDLE\n",
      jobs.size(), threads, mc_wall_s, total_sim_s / mc_wall_s, threshold);
  if (failed_to_run > 0) {
    std::printf("WARNING: %llu runs failed to start; first: %s\n",
                static_cast<unsigned long long>(failed_to_run), first_run_error.c_str());
  }
  for (std::size_t si = 0; si < scenarios.size(); ++si) {
    const Scenario& s = scenarios[si];
    std::printf("\n%s (x_d(0) = [%.3f, %.3f, %.3f]), success rate, %llu samples per cell\n",
                s.name.c_str(), s.x_d0[0], s.x_d0[1], s.x_d0[2],
                static_cast<unsigned long long>(samples));
    std::printf("%-17s %-16s", "controller", "offset m / rad");
    for (const double noise : noises) std::printf("  noise %-5.3g", noise);
    std::printf("\n");
    for (std::size_t ci = 0; ci < kControllers.size(); ++ci) {
      if (!invalid[si][ci].empty()) {
        std::printf("%-17s %s\n", kControllers[ci], invalid[si][ci].c_str());
        continue;
      }
      for (std::size_t oi = 0; oi < s.offsets.size(); ++oi) {
        char offset[32];
        std::snprintf(offset, sizeof offset, "%.2f / %.2f", s.offsets[oi][0], s.offsets[oi][1]);
        std::printf("%-17s %-16s", oi == 0 ? kControllers[ci] : "", offset);
        for (std::size_t ni = 0; ni < noises.size(); ++ni) {
          const Cell& c = cells[cell_index(si, ci, oi, ni)];
          std::printf("  %10.0f%%", c.runs > 0 ? 100.0 * static_cast<double>(c.successes) /
                                                     static_cast<double>(c.runs)
                                               : 0.0);
        }
        std::printf("\n");
      }
    }
  }

  // JSON.
  utsname uts{};
  (void)::uname(&uts);
  std::string json = "{\n";
  json += "  \"machine\": {\"cores\": " + std::to_string(::sysconf(_SC_NPROCESSORS_ONLN)) +
          ", \"kernel\": \"" + json_escape(uts.release) + "\"},\n";
  json += "  \"quick\": " + std::string(quick ? "true" : "false") + ",\n";
  json += "  \"throughput\": {\"scenario\": \"wheelchair\", \"runs\": " +
          std::to_string(throughput_runs) +
          ", \"threads\": 1, \"simulated_s_per_run\": " + number(sim_s_per_run) +
          ", \"sim_s_per_wall_s_median\": " + number(median_speed) +
          ", \"sim_s_per_wall_s_best\": " + number(speeds.back()) +
          ", \"sim_s_per_cpu_s_median\": " + number(median_cpu_speed) +
          ", \"cycles_per_wall_s_best\": " + number(cycles_per_s) + "},\n";
  json += "  \"monte_carlo\": {\"threads\": " + std::to_string(threads) +
          ", \"runs\": " + std::to_string(jobs.size()) +
          ", \"failed_to_run\": " + std::to_string(failed_to_run) +
          ", \"wall_s\": " + number(mc_wall_s) +
          ", \"sim_s_per_wall_s_total\": " + number(total_sim_s / mc_wall_s) +
          ", \"samples_per_cell\": " + std::to_string(samples) +
          ", \"success_threshold_error_norm\": " + number(threshold) +
          ",\n    \"success_definition\": \"final_error_norm < threshold and violating_cycles == 0 "
          "and final_state == IDLE\",\n    \"odom_noise_levels\": [";
  for (std::size_t ni = 0; ni < noises.size(); ++ni) {
    json += number(noises[ni]) + (ni + 1 < noises.size() ? ", " : "");
  }
  json += "],\n    \"scenarios\": [\n";
  for (std::size_t si = 0; si < scenarios.size(); ++si) {
    const Scenario& s = scenarios[si];
    json += "      {\"name\": \"" + s.name + "\", \"config\": \"" + json_escape(s.path) +
            "\", \"x_d0\": [" + number(s.x_d0[0]) + ", " + number(s.x_d0[1]) + ", " +
            number(s.x_d0[2]) + "],\n       \"controllers\": [\n";
    for (std::size_t ci = 0; ci < kControllers.size(); ++ci) {
      json += "        {\"controller\": \"" + std::string(kControllers[ci]) + "\", ";
      if (!invalid[si][ci].empty()) {
        json += "\"valid\": false, \"reason\": \"" + json_escape(invalid[si][ci]) + "\"}";
      } else {
        std::uint64_t runs = 0;
        std::uint64_t successes = 0;
        std::string levels;
        for (std::size_t oi = 0; oi < s.offsets.size(); ++oi) {
          for (std::size_t ni = 0; ni < noises.size(); ++ni) {
            const Cell& c = cells[cell_index(si, ci, oi, ni)];
            runs += c.runs;
            successes += c.successes;
            const double n = static_cast<double>(std::max<std::uint64_t>(c.runs, 1));
            levels += "          {\"position_offset_m\": " + number(s.offsets[oi][0]) +
                      ", \"heading_offset_rad\": " + number(s.offsets[oi][1]) +
                      ", \"odom_noise\": " + number(noises[ni]) +
                      ", \"runs\": " + std::to_string(c.runs) +
                      ", \"successes\": " + std::to_string(c.successes) +
                      ", \"success_rate\": " + number(static_cast<double>(c.successes) / n) +
                      ", \"violating_runs\": " + std::to_string(c.violating_runs) +
                      ", \"not_idle_runs\": " + std::to_string(c.not_idle) +
                      ", \"mean_final_error_norm\": " + number(c.sum_final_error / n) +
                      ", \"max_final_error_norm\": " + number(c.max_final_error) +
                      ", \"mean_final_true_error_norm\": " + number(c.sum_true_error / n) + "}";
            levels += (oi + 1 < s.offsets.size() || ni + 1 < noises.size()) ? ",\n" : "\n";
          }
        }
        json += "\"valid\": true, \"runs\": " + std::to_string(runs) + ", \"success_rate\": " +
                number(static_cast<double>(successes) /
                       static_cast<double>(std::max<std::uint64_t>(runs, 1))) +
                ", \"levels\": [\n" + levels + "        ]}";
      }
      json += ci + 1 < kControllers.size() ? ",\n" : "\n";
    }
    json += "      ]}";
    json += si + 1 < scenarios.size() ? ",\n" : "\n";
  }
  json += "    ]}\n}\n";
  const std::string json_path = out_dir + "/sil_speed.json";
  if (!write_file(json_path, json)) {
    std::fprintf(stderr, "tclf-sil-speed: cannot write %s\n", json_path.c_str());
    return 1;
  }
  std::printf("\nwrote %s\n", json_path.c_str());
  return failed_to_run == 0 ? 0 : 1;
}
