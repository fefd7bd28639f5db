// tclf-controller: load and validate the config, lock memory, go real-time, open SocketCAN, run
// the control loop until SIGINT/SIGTERM, stop under control (zero commands), print loop stats.
#include <getopt.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <optional>
#include <string>

#include "tclf/cli.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/runner.hpp"
#include "tclf/firmware/service_log.hpp"
#include "tclf/firmware/service_notify.hpp"
#include "tclf/firmware/telemetry.hpp"
#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/socketcan_bus.hpp"
#ifdef TCLF_WITH_DDS
#include "tclf/ros2/controller_node.hpp"
#endif

namespace {

#ifdef TCLF_WITH_DDS
using Ros2Node = tclf::ros2::ControllerNode;
#else
struct Ros2Node {};  // a build without TCLF_WITH_DDS refuses [ros2] mode = "on" (start_up)
#endif

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");

extern "C" void on_signal(int /*signal*/) { g_stop.store(true, std::memory_order_release); }

constexpr const char* kUsage =
    "usage: tclf-controller --config FILE [--can IFACE] [--drive-profile NAME] [--log DIR]\n"
    "       tclf-controller --check-config FILE [--can IFACE] [--drive-profile NAME]\n"
    "       tclf-controller --sil ARGS...   (runs tclf-sil from the same directory)\n"
    "\n"
    "  -c, --config FILE  firmware TOML (see firmware/deploy/*.toml); every error is printed,\n"
    "                     as FILE:LINE:COLUMN, before anything opens or moves\n"
    "      --check-config FILE\n"
    "                     validate FILE as --config does (certificate included), open no bus,\n"
    "                     print what fell back to a default, and exit\n"
    "  -i, --can IFACE    CAN interface, overrides [can] interface\n"
    "  -p, --drive-profile NAME\n"
    "                     tclf, cia402 or odrive: overrides [drive] profile\n"
    "  -l, --log DIR      write telemetry to DIR/telemetry-N-UTCTIME.csv from a logger thread\n"
    "                     (never blocks the loop): a new file per start and per [telemetry]\n"
    "                     max_file_mib, the newest keep_files kept, DIR/telemetry.csv links to\n"
    "                     the current one\n"
    "      --sil          exec tclf-sil next to this binary with the other arguments\n"
    "  -h, --help         this text\n"
    "  -V, --version      print the version and exit\n"
    "\n"
    "SIGINT/SIGTERM: controlled stop (ramp to zero), then exit printing the loop statistics.\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "stopped by SIGINT/SIGTERM (--check-config: the config is valid)"},
    {1, "the loop ended in FAULT, or the telemetry file cannot be written"},
    {tclf::cli::kUsageStatus, "usage error, or the config is invalid or its certificate stale"},
    {3, "the CAN interface cannot be opened"},
    {4, "[ros2] mode = \"on\" and the DDS participant cannot be created or started"},
};
constexpr int kExitRos2 = 4;
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-controller", kUsage, kExitStatuses};

// --sil: replace this process by the sibling tclf-sil with the same arguments minus --sil.
[[noreturn]] void exec_sil(int argc, char** argv) {
  char self[4096];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) {
    std::fprintf(stderr, "tclf-controller: cannot read /proc/self/exe: %s\n", std::strerror(errno));
    std::exit(1);
  }
  self[n] = '\0';
  std::string path(self);
  path.resize(path.rfind('/') + 1);
  path += "tclf-sil";
  std::unique_ptr<char*[]> args(new char*[static_cast<std::size_t>(argc) + 1]);
  int k = 0;
  args[k++] = const_cast<char*>("tclf-sil");
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--sil") != 0) args[k++] = argv[i];
  }
  args[k] = nullptr;
  execv(path.c_str(), args.get());
  std::fprintf(stderr, "tclf-controller: cannot run %s: %s (build the tclf_sil target)\n",
               path.c_str(), std::strerror(errno));
  std::exit(1);
}

// The firmware's real-time set-up (tclf/firmware/runner.hpp): mlockall + stack prefault, timer
// slack 1 ns, [loop] cpu, a PM QoS request of 0 µs on /dev/cpu_dma_latency (what cyclictest does
// by default: idle CPUs poll instead of halting, so the timer wakes the loop sooner) and
// SCHED_FIFO [loop] rt_priority. A refused step is a warning naming what to grant; the loop still
// runs. The returned object holds the PM QoS request: keep it alive while the loop runs.
tclf::firmware::RealTimeSetup go_realtime(const tclf::firmware::LoopConfig& loop) {
  tclf::firmware::RealTimeRequest request;
  request.rt_priority = loop.rt_priority;
  request.cpu = loop.cpu;
  tclf::firmware::RealTimeSetup setup = tclf::firmware::RealTimeSetup::apply(request);
  using Step = tclf::firmware::RealTimeSetup::Step;
  for (int i = 0; i < Step::kSteps; ++i) {
    const auto step = static_cast<Step>(i);
    const auto& result = setup.result(step);
    if (result.requested && !result.ok) {
      tclf::firmware::log_line(tclf::firmware::LogPriority::warning,
                               "tclf-controller: warning: %s: %s",
                               tclf::firmware::RealTimeSetup::name(step), result.detail.c_str());
    }
  }
  return setup;
}

struct Options {
  const char* config_path = nullptr;
  const char* can_override = nullptr;
  const char* profile_override = nullptr;
  const char* log_dir = nullptr;
  bool check_only = false;
};

// 0: run; -1: exit 0 (--help, --version); else the exit status.
int parse_arguments(int argc, char** argv, Options& o) {
  enum { kCheckConfig = 256 };
  static const option kOptions[] = {{"config", required_argument, nullptr, 'c'},
                                    {"check-config", required_argument, nullptr, kCheckConfig},
                                    {"can", required_argument, nullptr, 'i'},
                                    {"log", required_argument, nullptr, 'l'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {"drive-profile", required_argument, nullptr, 'p'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  for (int opt = 0; (opt = getopt_long(argc, argv, ":c:i:l:p:hV", kOptions, nullptr)) != -1;) {
    switch (opt) {
      case 'c':
        o.config_path = optarg;
        break;
      case kCheckConfig:
        o.config_path = optarg;
        o.check_only = true;
        break;
      case 'i':
        o.can_override = optarg;
        break;
      case 'l':
        o.log_dir = optarg;
        break;
      case 'p':
        o.profile_override = optarg;
        break;
      default:
        return tclf::cli::common_option(opt, kProgram, argv, -1);
    }
  }
  if (optind < argc) {
    return tclf::cli::usage_error(kProgram, std::string("unexpected argument ") + argv[optind]);
  }
  if (o.config_path == nullptr) return tclf::cli::usage_error(kProgram, "--config FILE is needed");
  return 0;
}

// The chair's start-up (bootstrap.hpp) through the plant: every error printed, the overrides
// applied, the certificate of W checked before anything opens or moves; the warnings (keys left
// to a default the file should state, W unknown) printed once. --check-config stops after the
// certificate.
std::optional<tclf::firmware::Startup> start_up(const Options& o) {
  namespace fw = tclf::firmware;
  using fw::LogPriority;
  fw::StartupRequest request;
  request.config_path = o.config_path;
  request.use = fw::ConfigUse::deployment;
  request.can_interface = o.can_override;
  request.drive_profile = o.profile_override;
  request.through = o.check_only ? fw::StartupStage::certified : fw::StartupStage::built;
  fw::Startup startup = fw::bootstrap(request);
  for (const std::string& warning : startup.warnings) {
    fw::log_line(LogPriority::warning, "tclf-controller: warning: %s", warning.c_str());
  }
  const bool certificate = startup.failed_at == fw::StartupStage::certified;
  for (const std::string& error : startup.errors) {
    fw::log_line(LogPriority::err, "tclf-controller: %s%s",
                 certificate ? "refusing to start: " : "error: ", error.c_str());
  }
  if (!startup.ok()) return std::nullopt;
#ifndef TCLF_WITH_DDS
  if (startup.config->config().ros2.mode == fw::Ros2Mode::on) {
    fw::log_line(LogPriority::err,
                 "tclf-controller: error: ros2.mode = \"on\", but this build has no ROS 2 "
                 "transport (configured with TCLF_WITH_DDS=OFF): set [ros2] mode = \"off\", or "
                 "install cyclonedds-dev and cyclonedds-tools and rebuild");
    return std::nullopt;
  }
#endif
  return startup;
}

// The SocketCAN set-up of the plan: the drive profile's frames and the supervisor's only, and
// the native DriveCommand held latest-wins.
tclf::hal::SocketCanConfig socketcan_config(const tclf::firmware::FirmwareConfig& config,
                                            const tclf::firmware::BusPlan& plan) {
  static_assert(tclf::firmware::kMaxBusFilters <= tclf::hal::kSocketCanMaxFilters);
  tclf::hal::SocketCanConfig can;
  (void)can.set_interface(config.can.interface_name());
  for (std::size_t i = 0; i < plan.filter_count; ++i) (void)can.add_filter(plan.filters[i]);
  for (std::size_t i = 0; i < plan.cyclic_id_count; ++i) {
    (void)can.add_cyclic_id({plan.cyclic_ids[i], false});
  }
  return can;
}

// [ros2] mode = "on": the participant and its front end on the loop's reference and correction
// channels (start-up: allocates); out stays null when the mode is off. False: it could not be
// built (the reason is logged).
bool make_ros2(const tclf::firmware::FirmwareConfig& config, tclf::firmware::ControlLoop& loop,
               tclf::hal::Clock& clock, std::unique_ptr<Ros2Node>& out) {
#ifdef TCLF_WITH_DDS
  if (config.ros2.mode != tclf::firmware::Ros2Mode::on) return true;
  auto node = tclf::ros2::ControllerNode::create(config, loop, clock);
  if (!node) {
    tclf::firmware::log_line(tclf::firmware::LogPriority::err, "tclf-controller: ros2: %s",
                             node.error().text.data());
    return false;
  }
  out = std::move(*node);
#else
  (void)config, (void)loop, (void)clock, (void)out;
#endif
  return true;
}

// --log DIR: the telemetry files of [telemetry] (telemetry_files.hpp); what goes wrong later
// (rotation, deleting old files) is a warning in the journal.
bool start_telemetry(tclf::firmware::CsvTelemetryLogger& logger,
                     tclf::firmware::TelemetrySink& sink, const char* log_dir,
                     const tclf::firmware::TelemetryConfig& config) {
  tclf::firmware::TelemetryFileOptions files;
  files.directory = log_dir;
  files.max_file_bytes = static_cast<std::uint64_t>(config.max_file_mib) << 20;
  files.keep_files = static_cast<std::uint32_t>(config.keep_files);
  files.warn = [](const char* message) {
    tclf::firmware::log_line(tclf::firmware::LogPriority::warning,
                             "tclf-controller: warning: telemetry: %s", message);
  };
  auto started = logger.start(sink, std::move(files));
  if (!started) {
    tclf::firmware::log_line(tclf::firmware::LogPriority::err, "tclf-controller: %s",
                             started.error().text.data());
  }
  return started.has_value();
}

// Until SIGINT/SIGTERM, then the controlled stop (ControlLoop::run), real-time and watched by
// systemd. False: the ROS 2 node did not start (nothing moved).
bool run_until_signal(tclf::firmware::ControlLoop& loop, tclf::hal::Clock& clock,
                      const tclf::firmware::FirmwareConfig& config, Ros2Node* ros2) {
  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  // systemd (Type=notify, WatchdogSec=): READY=1 after the first cycle on time, then WATCHDOG=1
  // while the cycles meet their deadlines, STOPPING=1 on SIGTERM (service_notify.hpp). Started
  // before go_realtime(), so the thread keeps SCHED_OTHER; the loop thread only stores a time.
  const tclf::firmware::ServiceNotifier notifier;
  tclf::firmware::DeadlineHeartbeat heartbeat;
  tclf::firmware::ServiceWatchdog watchdog(notifier, heartbeat, clock, &g_stop);
  watchdog.start();
  tclf::firmware::CycleObserver* observer = &heartbeat;
#ifdef TCLF_WITH_DDS
  // The ROS 2 participant's thread, started here too so that it keeps SCHED_OTHER and the CPU
  // mask without [loop] cpu; the loop thread only posts to its outbox (LoopFeed).
  if (ros2 != nullptr) {
    if (auto started = ros2->start(); !started) {
      tclf::firmware::log_line(tclf::firmware::LogPriority::err, "tclf-controller: ros2: %s",
                               started.error().text.data());
      watchdog.stop();
      return false;
    }
    observer = ros2->observer(&heartbeat);
  }
#else
  (void)ros2;
#endif

  const tclf::firmware::RealTimeSetup realtime = go_realtime(config.loop);
  tclf::firmware::log_line(tclf::firmware::LogPriority::info,
                           "tclf-controller: running on %s, period %d ms (%s / %s / %s)",
                           config.can.interface_name(), config.loop.period_ms,
                           tclf::firmware::to_string(config.trajectory.type),
                           tclf::firmware::to_string(config.constraint.model),
                           tclf::firmware::to_string(config.controller.type));

  loop.run(g_stop, observer);
  watchdog.stop();
#ifdef TCLF_WITH_DDS
  if (ros2 != nullptr) ros2->stop();
#endif
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--sil") == 0) exec_sil(argc, argv);
  }
  Options options;
  if (const int rc = parse_arguments(argc, argv, options); rc != 0) return rc < 0 ? 0 : rc;
  auto startup = start_up(options);
  if (!startup) return 2;
  const tclf::firmware::FirmwareConfig* config = &startup->config->config();
  if (options.check_only) {
    std::printf("tclf-controller: %s is valid (%s profile on %s)\n", options.config_path,
                tclf::firmware::to_string(config->drive.profile), config->can.interface_name());
    return 0;
  }
  const char* log_dir = options.log_dir;

  // The logger thread starts before the loop goes real-time, so it keeps normal scheduling, and
  // off the loop's CPU.
  tclf::firmware::keep_helpers_off_cpu(config->loop.cpu);
  auto sink = std::make_unique<tclf::firmware::TelemetrySink>();
  tclf::firmware::CsvTelemetryLogger logger;
  if (log_dir != nullptr && !start_telemetry(logger, *sink, log_dir, config->telemetry)) return 1;

  auto bus = tclf::hal::SocketCanBus::open(socketcan_config(*config, startup->bus));
  if (!bus) {
    tclf::firmware::log_line(tclf::firmware::LogPriority::err, "tclf-controller: %.*s",
                             static_cast<int>(bus.error().message().size()),
                             bus.error().message().data());
    return 3;
  }

  tclf::hal::MonotonicClock clock;
  auto loop = tclf::firmware::ControlLoop::create(*startup->config, std::move(*startup->plant),
                                                  *bus, clock, sink.get());
  if (!loop) {
    tclf::firmware::log_line(tclf::firmware::LogPriority::err, "tclf-controller: %s",
                             loop.error().text.data());
    return 2;
  }

  std::unique_ptr<Ros2Node> ros2;
  if (!make_ros2(*config, *loop, clock, ros2)) return kExitRos2;
  if (!run_until_signal(*loop, clock, *config, ros2.get())) return kExitRos2;
  logger.stop();
  loop->print_stats(stdout);
#ifdef TCLF_WITH_DDS
  if (ros2) ros2->print_stats(stdout);
#endif
  return loop->state() == tclf::firmware::ControllerState::fault ? 1 : 0;
}
