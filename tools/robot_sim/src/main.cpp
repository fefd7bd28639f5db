// tclf-robot-sim: the simulated wheelchair drive in real time on SocketCAN. See kUsage.
// Polls once per shortest publication period (10 ms by default; --tick-ms) on absolute deadlines
// (CLOCK_MONOTONIC). SIGINT/SIGTERM stop it and print its counters. --rt-priority runs it
// SCHED_FIFO, like a drive's firmware, so that the gap between sampling the encoders and sending
// the frame stays small.
#include <getopt.h>
#include <sched.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tclf/cli.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/socketcan_bus.hpp"
#include "tclf/protocol/protocol.hpp"
#include "tclf/robot_sim/robot_sim_node.hpp"
#include "tclf/version.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int /*signal*/) { g_stop = 1; }

constexpr const char* kUsage =
    "usage: tclf-robot-sim --config FILE --can IFACE [--fault KIND@AT_S[:DUR_S[:VALUE]]]...\n"
    "                      [--drive-profile tclf|cia402|odrive] [--duration S]\n"
    "                      [--rt-priority N] [--tick-ms T] [--quiet]\n"
    "The simulated wheelchair and its drives in real time on a SocketCAN interface, for\n"
    "tclf-controller to drive. Runs until SIGINT/SIGTERM (or --duration), then prints its\n"
    "counters on stderr.\n"
    "\n"
    "  -c, --config FILE      firmware TOML with its [sim] section\n"
    "  -i, --can IFACE        CAN interface (vcan0 on a bench)\n"
    "  -f, --fault SPEC       inject a fault at AT_S seconds (for DUR_S, with VALUE); up to 8:\n"
    "                         stop_sending freeze_odometry drive_fault slip_burst;\n"
    "                         tclf profile: corrupt_crc repeat_counter; cia402: heartbeat_stop\n"
    "                         emcy_overcurrent statusword_fault sdo_abort_6060 sdo_no_answer\n"
    "                         node_reboot cia402_unsupported_1016 cia402_unsupported_1400_05\n"
    "                         cia402_unsupported_6080; odrive: heartbeat_stop odrive_watchdog\n"
    "                         odrive_axis_error\n"
    "  -p, --drive-profile NAME\n"
    "                         tclf, cia402 or odrive: overrides [drive] profile\n"
    "  -d, --duration S       stop after S seconds (default: until a signal)\n"
    "      --rt-priority N    run SCHED_FIFO at priority 1..99\n"
    "      --tick-ms T        poll period in ms, (0, 100] (default: the shortest publication\n"
    "                         period)\n"
    "  -q, --quiet            no start-up line\n"
    "  -h, --help             this text\n"
    "  -V, --version          print the version and exit\n"
    "\n"
    "Drive events (cia402, odrive) are printed as 'tclf-robot-sim: t=S s drive node=N event=E\n"
    "...' on stderr.\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "stopped by SIGINT/SIGTERM or after --duration"},
    {1, "error (config refused, CAN interface)"},
    {tclf::cli::kUsageStatus, "usage error (also a bad --fault or --drive-profile)"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-robot-sim", kUsage, kExitStatuses};

int usage(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

constexpr int kMaxCliFaults = 8;

struct Options {
  const char* config_path = nullptr;
  const char* interface = nullptr;
  const char* profile = nullptr;  // overrides [drive] profile
  double duration_s = 0.0;
  bool quiet = false;
  int rt_priority = 0;
  double tick_ms = 0.0;
  const char* faults[kMaxCliFaults] = {};
  int fault_count = 0;
};

using tclf::cli::parse_number;

// 0: go on; -1: exit 0 (--help, --version); otherwise the exit status.
int parse_options(int argc, char** argv, Options& o) {
  enum { kRtPriority = 256, kTickMs };
  static const option kOptions[] = {{"config", required_argument, nullptr, 'c'},
                                    {"can", required_argument, nullptr, 'i'},
                                    {"fault", required_argument, nullptr, 'f'},
                                    {"drive-profile", required_argument, nullptr, 'p'},
                                    {"duration", required_argument, nullptr, 'd'},
                                    {"rt-priority", required_argument, nullptr, kRtPriority},
                                    {"tick-ms", required_argument, nullptr, kTickMs},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  double value = 0.0;
  for (int opt; (opt = getopt_long(argc, argv, ":c:i:f:p:d:qhV", kOptions, nullptr)) != -1;) {
    switch (opt) {
      case 'c':
        o.config_path = optarg;
        break;
      case 'i':
        o.interface = optarg;
        break;
      case 'f':
        if (o.fault_count == kMaxCliFaults) return usage("too many --fault options (at most 8)");
        o.faults[o.fault_count++] = optarg;
        break;
      case 'p':
        o.profile = optarg;
        break;
      case 'd':
        if (!parse_number(optarg, o.duration_s) || o.duration_s < 0.0) {
          return usage("--duration must be a number of seconds >= 0");
        }
        break;
      case kRtPriority:
        if (!parse_number(optarg, value) || value < 1 || value > 99 || value != std::floor(value)) {
          return usage("--rt-priority must be 1..99");
        }
        o.rt_priority = static_cast<int>(value);
        break;
      case kTickMs:
        if (!parse_number(optarg, o.tick_ms) || !(o.tick_ms > 0.0 && o.tick_ms <= 100.0)) {
          return usage("--tick-ms must be in (0, 100]");
        }
        break;
      case 'q':
        o.quiet = true;
        break;
      default:
        return tclf::cli::common_option(opt, kProgram, argv, -1);
    }
  }
  if (optind < argc) return usage(std::string("unexpected argument ") + argv[optind]);
  if (o.config_path == nullptr || o.interface == nullptr)
    return usage("--config and --can are needed");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int rc = parse_options(argc, argv, o); rc != 0) return rc < 0 ? 0 : rc;
  const char* config_path = o.config_path;
  const char* interface = o.interface;
  const char* profile = o.profile;
  const double duration_s = o.duration_s;
  const bool quiet = o.quiet;
  const int rt_priority = o.rt_priority;
  const double tick_ms = o.tick_ms;
  const char* const* faults = o.faults;
  const int fault_count = o.fault_count;

  if (profile != nullptr) {
    tclf::firmware::DriveConfig probe;
    if (auto set = tclf::firmware::set_drive_profile(probe, profile); !set) {
      std::fprintf(stderr, "tclf-robot-sim: --drive-profile: %s\n", set.error().text.data());
      return 2;
    }
  }
  // The firmware's start-up as far as the config (the simulator runs no loop): read, the
  // override applied, validated once; then [sim] from the same text.
  tclf::firmware::StartupRequest request;
  request.config_path = config_path;
  request.use = tclf::firmware::ConfigUse::library;
  request.drive_profile = profile;
  request.through = tclf::firmware::StartupStage::validated;
  const tclf::firmware::Startup startup = tclf::firmware::bootstrap(request);
  if (!startup.ok()) {
    std::fprintf(stderr, "tclf-robot-sim: %s\n", startup.message().c_str());
    return 1;
  }
  auto config = tclf::robot_sim::sim_config_of(startup.config->config(), startup.text);
  if (!config) {
    std::fprintf(stderr, "tclf-robot-sim: %s\n", config.error().text.data());
    return 1;
  }
  for (int i = 0; i < fault_count; ++i) {
    auto fault = tclf::robot_sim::parse_fault(faults[i]);
    if (!fault) {
      std::fprintf(stderr, "tclf-robot-sim: %.*s\n",
                   static_cast<int>(fault.error().message().size()),
                   fault.error().message().data());
      return 2;
    }
    if (auto added = tclf::robot_sim::add_fault(*config, *fault); !added) {
      std::fprintf(stderr, "tclf-robot-sim: %s\n", added.error().text.data());
      return 2;
    }
  }

  tclf::hal::SocketCanConfig can_config;
  if (!can_config.set_interface(interface)) return usage("bad interface name");
  if (config->drive.profile == tclf::firmware::DriveProfileType::tclf) {
    // The native drive listens to DriveCommand only.
    (void)can_config.add_filter(
        {tclf::protocol::message_info(tclf::protocol::MessageKind::drive_command).can_id, 0x7FF,
         false});
  }  // cia402 / odrive: every frame (NMT, SYNC, SDO, PDOs; CANSimple IDs of two nodes); the
     // simulated drives pick their own by COB-ID / node ID.
  auto bus = tclf::hal::SocketCanBus::open(can_config);
  if (!bus) {
    std::fprintf(stderr, "tclf-robot-sim: %.*s\n", static_cast<int>(bus.error().message().size()),
                 bus.error().message().data());
    return 1;
  }

  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  if (rt_priority > 0) {
    sched_param param{};
    param.sched_priority = rt_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &param) != 0) {
      std::fprintf(stderr,
                   "tclf-robot-sim: SCHED_FIFO %d refused (%s): running at normal priority "
                   "(needs root or CAP_SYS_NICE)\n",
                   rt_priority, std::strerror(errno));
    }
  }

  tclf::hal::MonotonicClock clock;
  tclf::robot_sim::RobotSimNode node(*config, *bus, clock);
  node.start();
  // Wake once per shortest publication period, on absolute deadlines (a drive sends on a fixed
  // grid). Commands still act from their receive time: the node steps the model piecewise.
  const tclf::hal::TimeNs tick_ns =
      tick_ms > 0.0 ? static_cast<tclf::hal::TimeNs>(tick_ms * 1e6)
                    : static_cast<tclf::hal::TimeNs>(
                          1e9 / std::max({config->odometry_rate_hz, config->drive_status_rate_hz,
                                          config->ground_truth_rate_hz}));
  tclf::hal::TimeNs deadline_ns = clock.now_ns();
  const tclf::hal::TimeNs end_ns =
      duration_s > 0.0 ? deadline_ns + static_cast<tclf::hal::TimeNs>(duration_s * 1e9) : 0;
  if (!quiet) {
    std::fprintf(
        stderr, "tclf-robot-sim: on %s, drive profile %s, pose (%.3f, %.3f, %.3f), %zu fault(s)\n",
        interface, tclf::firmware::to_string(config->drive.profile), config->initial_pose_true.x_m,
        config->initial_pose_true.y_m, config->initial_pose_true.theta_rad, config->fault_count);
  }
  while (g_stop == 0 && (end_ns == 0 || clock.now_ns() < end_ns)) {
    bus->service(clock.now_ns());
    node.poll();
    // What the drives did on their own (a lost master, their watchdog, the standstill after
    // it), on the simulator's clock: the kill tests read it from the log.
    tclf::robot_sim::DriveEvent event;
    while (node.pop_drive_event(event)) {
      std::fprintf(stderr, "tclf-robot-sim: t=%.3f s drive %s\n",
                   static_cast<double>(event.at_ns - node.start_ns()) * 1e-9, event.text.data());
    }
    deadline_ns += tick_ns;
    const tclf::hal::TimeNs now_ns = clock.now_ns();
    if (deadline_ns < now_ns) deadline_ns = now_ns;  // late (e.g. in user-mode Linux): catch up
    clock.sleep_until_ns(deadline_ns);
  }
  const auto& s = node.stats();
  std::fprintf(stderr,
               "tclf-robot-sim: stopped after %.2f s: commands accepted %llu, bad frames %llu, "
               "repeated %llu, wrong sequence %llu, over limit %llu, drive limit clamps %llu, "
               "watchdog trips %llu, "
               "frames sent %llu (failed %llu, suppressed %llu, corrupted %llu, repeated %llu)\n",
               node.time_since_start_s(), static_cast<unsigned long long>(s.commands_accepted),
               static_cast<unsigned long long>(s.commands_bad_frame),
               static_cast<unsigned long long>(s.commands_repeated),
               static_cast<unsigned long long>(s.commands_wrong_sequence),
               static_cast<unsigned long long>(s.commands_over_limit),
               static_cast<unsigned long long>(
                   node.front_end() != nullptr ? node.front_end()->velocity_limit_clamps() : 0),
               static_cast<unsigned long long>(s.watchdog_trips),
               static_cast<unsigned long long>(s.frames_sent),
               static_cast<unsigned long long>(s.send_failures),
               static_cast<unsigned long long>(s.frames_suppressed),
               static_cast<unsigned long long>(s.frames_corrupted),
               static_cast<unsigned long long>(s.frames_repeated));
  return 0;
}
