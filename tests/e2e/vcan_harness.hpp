// Shared by the vcan end-to-end tests (test_vcan_e2e, test_vcan_replay, test_vcan_faults): the
// scenario config relaxed for user-mode Linux, child processes (tclf-controller, tclf-robot-sim,
// candump, cansend, tclf-supervisor) and the candump -L recording decoded with the protocol
// codec.
//
// Timing inside user-mode Linux (where CI runs these) is functional, not real-time: the config
// keeps the 10 ms period but uses timeouts of a few hundred ms.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "tclf/protocol/protocol.hpp"

extern char** environ;

namespace tclf::e2e {

// The wheelchair scenario with timeouts loose enough for user-mode Linux. `safety_extra` is
// inserted at the top of [safety] (one "key = value\n" per line), for what a test sets there.
inline std::string vcan_config(std::string_view safety_extra = "") {
  std::string config = R"(
[chair]
wheel_radius_m = 0.1325
track_m = 0.496
encoder_ticks_per_rev = 4096

[limits]
forward_speed_mps = 1.667
reverse_speed_mps = 0.556
wheel_speed_radps = 12.6
yaw_rate_radps = 1.5
accel_mps2 = 1.0
yaw_accel_radps2 = 3.0
jerk_mps3 = 0.0

[constraint]
model = "wheelchair"
p_norm = 16

[controller]
type = "proposed"
c_gain = 1.0
q_pos = 0.25
q_head = 0.0625

[trajectory]
type = "lemniscate"
size_m = 2.0
angular_rate_radps = 0.2
heading_rad = 0.0
duration_s = 60.0
initial_pose = [0.2, -0.2, 0.6]

[loop]
period_ms = 10
rt_priority = 80
cpu = -1
status_period_ms = 100

[can]
interface = "vcan0"

[timeouts]
odometry_ms = 150
odometry_fault_ms = 400
drive_status_ms = 400

[safety]
)";
  config += safety_extra;
  config += R"(overruns_to_fault = 1000
max_error_norm = 1.5
alpha_max = 0.0
region = "uncertified"  # a test config: W is not certified for it (reported as unknown)
reverse_heading_rad = 2.6
reverse_hold_ms = 1000

[sim]
motor_time_constant_s = 0.05
watchdog_ms = 300
initial_pose_true = [0.2, -0.2, 0.6]
)";
  return config;
}

inline double realtime_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

inline std::vector<char*> argv_of(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  return argv;
}

// A child process with stdout and stderr in a log file; killed when it goes out of scope.
// args[0] is a path or a name looked up in PATH.
class Process {
 public:
  Process() = default;
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  ~Process() { stop(SIGKILL); }

  bool start(const std::vector<std::string>& args, const std::string& log_path) {
    std::vector<char*> argv = argv_of(args);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    const int rc = posix_spawnp(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) pid_ = -1;
    return rc == 0;
  }

  // Signal, then reap (SIGKILL after 3 s if it does not go); the wait status, or -1.
  int stop(int signal_number = SIGTERM) {
    using namespace std::chrono_literals;
    if (pid_ <= 0) return -1;
    kill(pid_, signal_number);
    int status = 0;
    for (int i = 0; i < 300; ++i) {
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return status;
      }
      std::this_thread::sleep_for(10ms);
    }
    kill(pid_, SIGKILL);
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }

 private:
  pid_t pid_ = -1;
};

// Runs a program to its end; its exit status, or -1.
inline int run_and_wait(const std::vector<std::string>& args) {
  std::vector<char*> argv = argv_of(args);
  pid_t pid = -1;
  if (posix_spawnp(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0) return -1;
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline bool have_tool(const char* name) {
  const std::string command = std::string("command -v ") + name + " >/dev/null 2>&1";
  return std::system(command.c_str()) == 0;
}

// candump -L of vcan0 into log_path, line-buffered: the tests read the log while it grows.
inline bool start_candump(Process& candump, const std::string& log_path) {
  return candump.start({"/usr/bin/stdbuf", "-oL", "/usr/bin/candump", "-L", "vcan0"}, log_path);
}

// The drive is its own hardware: nothing on the controller's computer starves it. Here it
// shares one guest CPU with the controller (SCHED_FIFO 80), which on a loaded host can run
// back to back and starve normal processes; SCHED_FIFO 90 keeps the simulated drive alive.
inline bool start_sim(Process& sim, const std::string& config_path, const std::string& log_path,
                      const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args{TCLF_ROBOT_SIM_BIN, "--config", config_path, "--can", "vcan0",
                                "--rt-priority",    "90"};
  args.insert(args.end(), extra.begin(), extra.end());
  return sim.start(args, log_path);
}

inline bool start_controller(Process& controller, const std::string& config_path,
                             const std::string& log_path) {
  return controller.start({TCLF_CONTROLLER_BIN, "--config", config_path, "--can", "vcan0"},
                          log_path);
}

// candump, then (once it listens) the simulator and the controller; logs in dir.
inline bool start_rig(Process& candump, Process& sim, Process& controller, const std::string& dir,
                      const std::string& config_path) {
  using namespace std::chrono_literals;
  if (!start_candump(candump, dir + "/bus.log")) return false;
  std::this_thread::sleep_for(300ms);
  return start_sim(sim, config_path, dir + "/sim.log") &&
         start_controller(controller, config_path, dir + "/controller.log");
}

inline void stop_rig(Process& candump, Process& sim, Process& controller) {
  controller.stop(SIGTERM);
  sim.stop(SIGTERM);
  candump.stop(SIGTERM);
}

// A fresh /tmp/<prefix>.XXXXXX holding `config` as config_name; empty if it cannot be made.
inline std::string make_run_dir(const std::string& prefix, const std::string& config_name,
                                const std::string& config) {
  std::string path = "/tmp/" + prefix + ".XXXXXX";
  if (mkdtemp(path.data()) == nullptr) return {};
  std::ofstream(path + "/" + config_name) << config;
  std::printf("%s run directory (logs, candump -L bus.log): %s\n", prefix.c_str(), path.c_str());
  return path;
}

// tclf-supervisor `action` (enable, disable, reset, estop); its exit status.
inline int supervisor(const std::string& counter_path, const std::string& action) {
  return run_and_wait(
      {TCLF_SUPERVISOR_BIN, "--can", "vcan0", "--state-file", counter_path, action});
}

struct LoggedFrame {
  double t_s = 0.0;     // CLOCK_REALTIME, as candump -L stamps
  std::string cansend;  // "ID#DATA", as candump -L writes it and cansend reads it
  tclf::hal::CanFrame frame;
};

// Parses one candump -L line: "(1702524250.123456) vcan0 100#0102030405060708".
inline std::optional<LoggedFrame> parse_candump_line(const std::string& line) {
  double t = 0.0;
  char iface[32] = {};
  char body[64] = {};
  if (std::sscanf(line.c_str(), "(%lf) %31s %63s", &t, iface, body) != 3) return std::nullopt;
  const std::string b = body;
  const std::size_t hash = b.find('#');
  if (hash == std::string::npos || hash > 3) return std::nullopt;  // only 11-bit IDs are ours
  const std::string data = b.substr(hash + 1);
  if (data.size() % 2 != 0 || data.size() > 16 || data.find('R') != std::string::npos) {
    return std::nullopt;
  }
  LoggedFrame f;
  f.t_s = t;
  f.cansend = b;
  f.frame.id = static_cast<std::uint32_t>(std::stoul(b.substr(0, hash), nullptr, 16));
  f.frame.dlc = static_cast<std::uint8_t>(data.size() / 2);
  for (std::size_t i = 0; i < f.frame.dlc; ++i) {
    f.frame.data[i] = static_cast<std::uint8_t>(std::stoul(data.substr(2 * i, 2), nullptr, 16));
  }
  return f;
}

// The recorded bus, read incrementally (the file grows while the test runs; re-reading it
// whole every poll would load the guest noticeably).
class BusLog {
 public:
  explicit BusLog(std::string path) : path_(std::move(path)) {}

  const std::vector<LoggedFrame>& frames() {
    std::ifstream in(path_);
    in.seekg(offset_);
    std::string line;
    while (std::getline(in, line)) {
      if (in.eof()) break;  // a partial last line: read it next time
      offset_ = in.tellg();
      if (auto f = parse_candump_line(line)) frames_.push_back(*f);
    }
    return frames_;
  }

 private:
  std::string path_;
  std::streamoff offset_ = 0;
  std::vector<LoggedFrame> frames_;
};

// The whole recorded bus so far (a partial last line is left out).
inline std::vector<LoggedFrame> read_candump_log(const std::string& path) {
  return BusLog(path).frames();
}

inline bool is(const LoggedFrame& f, tclf::protocol::MessageKind kind) {
  return f.frame.id == tclf::protocol::message_info(kind).can_id;
}

struct StatusSample {
  double t_s;
  tclf::protocol::ControllerStatus status;
};

inline std::vector<StatusSample> statuses(const std::vector<LoggedFrame>& frames,
                                          double from_s = 0.0) {
  std::vector<StatusSample> out;
  for (const LoggedFrame& f : frames) {
    if (f.t_s < from_s || !is(f, tclf::protocol::MessageKind::controller_status)) continue;
    if (auto d = tclf::protocol::decode_controller_status(f.frame)) out.push_back({f.t_s, d->msg});
  }
  return out;
}

struct CommandSample {
  double t_s;
  tclf::protocol::DriveCommand command;
};

inline std::vector<CommandSample> commands(const std::vector<LoggedFrame>& frames,
                                           double from_s = 0.0, double to_s = 1e300) {
  std::vector<CommandSample> out;
  for (const LoggedFrame& f : frames) {
    if (f.t_s < from_s || f.t_s >= to_s || !is(f, tclf::protocol::MessageKind::drive_command)) {
      continue;
    }
    if (auto d = tclf::protocol::decode_drive_command(f.frame)) out.push_back({f.t_s, d->msg});
  }
  return out;
}

inline bool is_zero(const tclf::protocol::DriveCommand& c) {
  return !c.enable || (c.left_wheel_radps == 0.0 && c.right_wheel_radps == 0.0);
}

// Polls the recorded bus (bus() returns its frames) until a ControllerStatus after from_s
// shows `state`; its time, or nothing after timeout_s.
template <typename Bus>
std::optional<double> wait_for_state(Bus&& bus, tclf::protocol::ControllerState state,
                                     double from_s, double timeout_s) {
  using namespace std::chrono_literals;
  const double end = realtime_s() + timeout_s;
  while (realtime_s() < end) {
    for (const StatusSample& s : statuses(bus(), from_s)) {
      if (s.status.state == state) return s.t_s;
    }
    std::this_thread::sleep_for(200ms);
  }
  return std::nullopt;
}

}  // namespace tclf::e2e
