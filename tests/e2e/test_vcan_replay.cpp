// Replay over a real vcan0 (issue 9, defect 2): tclf-controller and tclf-robot-sim as separate
// processes, candump -L recording the bus, tclf-supervisor for the real requests. A
// SupervisorCommand enable (and a fault_reset) is taken from the recorded wire and sent again
// verbatim with `cansend`, right after a disable and again after the supervisor E2E timeout;
// every ControllerStatus on the bus must then show that the controller never returned to
// TRACKING (never left FAULT for the reset). A fresh handshake still works afterwards.
//
// Skipped when there is no vcan0 or no can-utils: run it with tools/with-vcan (ctest -L vcan).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <net/if.h>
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
#include <thread>
#include <vector>

#include "tclf/protocol/protocol.hpp"

extern char** environ;

namespace {

using namespace std::chrono_literals;
using tclf::protocol::ControllerState;
using tclf::protocol::MessageKind;
using tclf::protocol::SupervisorAction;

// The vcan end-to-end scenario (tests/e2e/test_vcan_e2e.cpp), timeouts loose enough for
// user-mode Linux.
constexpr const char* kConfig = R"(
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
region = "uncertified"
e2e_max_bad_in_row = 5
overruns_to_fault = 1000
max_error_norm = 1.5
alpha_max = 0.0
reverse_heading_rad = 2.6
reverse_hold_ms = 1000

[sim]
motor_time_constant_s = 0.05
watchdog_ms = 300
initial_pose_true = [0.2, -0.2, 0.6]
)";

double realtime_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

std::vector<char*> argv_of(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  return argv;
}

// A child process with stdout and stderr in a log file; killed when it goes out of scope.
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

  void stop(int signal_number = SIGTERM) {
    if (pid_ <= 0) return;
    kill(pid_, signal_number);
    for (int i = 0; i < 300; ++i) {
      if (waitpid(pid_, nullptr, WNOHANG) == pid_) {
        pid_ = -1;
        return;
      }
      std::this_thread::sleep_for(10ms);
    }
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

 private:
  pid_t pid_ = -1;
};

// Runs a program to its end; its exit status, or -1.
int run_and_wait(const std::vector<std::string>& args) {
  std::vector<char*> argv = argv_of(args);
  pid_t pid = -1;
  if (posix_spawnp(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0) return -1;
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

bool have_tool(const char* name) {
  const std::string command = std::string("command -v ") + name + " >/dev/null 2>&1";
  return std::system(command.c_str()) == 0;
}

struct LoggedFrame {
  double t_s = 0.0;     // CLOCK_REALTIME, as candump -L stamps
  std::string cansend;  // "ID#DATA", as candump -L writes it and cansend reads it
  tclf::hal::CanFrame frame;
};

// "(1702524250.123456) vcan0 080#C930000000000000" -> frame; 11-bit data frames only.
std::optional<LoggedFrame> parse_candump_line(const std::string& line) {
  double t = 0.0;
  char iface[32] = {};
  char body[64] = {};
  if (std::sscanf(line.c_str(), "(%lf) %31s %63s", &t, iface, body) != 3) return std::nullopt;
  const std::string b = body;
  const std::size_t hash = b.find('#');
  if (hash == std::string::npos || hash > 3) return std::nullopt;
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

std::vector<LoggedFrame> read_log(const std::string& path) {
  std::vector<LoggedFrame> frames;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (in.eof()) break;  // a partial last line
    if (auto f = parse_candump_line(line)) frames.push_back(*f);
  }
  return frames;
}

bool is(const LoggedFrame& f, MessageKind kind) {
  return f.frame.id == tclf::protocol::message_info(kind).can_id;
}

struct StatusSample {
  double t_s;
  tclf::protocol::ControllerStatus status;
};

std::vector<StatusSample> statuses(const std::vector<LoggedFrame>& frames, double from_s) {
  std::vector<StatusSample> out;
  for (const LoggedFrame& f : frames) {
    if (f.t_s < from_s || !is(f, MessageKind::controller_status)) continue;
    if (auto d = tclf::protocol::decode_controller_status(f.frame)) out.push_back({f.t_s, d->msg});
  }
  return out;
}

// The last SupervisorCommand with `action` on the recorded bus, as it was on the wire.
std::optional<LoggedFrame> last_command(const std::vector<LoggedFrame>& frames,
                                        SupervisorAction action) {
  std::optional<LoggedFrame> found;
  for (const LoggedFrame& f : frames) {
    if (!is(f, MessageKind::supervisor_command)) continue;
    auto d = tclf::protocol::decode_supervisor_command(f.frame);
    if (d && d->msg.action == action) found = f;
  }
  return found;
}

std::size_t count_copies(const std::vector<LoggedFrame>& frames, const std::string& cansend,
                         double from_s) {
  std::size_t n = 0;
  for (const LoggedFrame& f : frames) n += f.t_s >= from_s && f.cansend == cansend ? 1 : 0;
  return n;
}

class VcanReplay : public ::testing::Test {
 protected:
  void SetUp() override {
    if (if_nametoindex("vcan0") == 0) {
      GTEST_SKIP() << "no vcan0 here: run inside tools/with-vcan (ctest -L vcan)";
    }
    if (!have_tool("cansend") || !have_tool("candump")) {
      GTEST_SKIP() << "can-utils not installed (apt-get install can-utils)";
    }
    char dir_template[] = "/tmp/tclf-replay.XXXXXX";
    ASSERT_NE(mkdtemp(dir_template), nullptr);
    dir_ = dir_template;
    config_path_ = dir_ + "/replay.toml";
    std::ofstream(config_path_) << kConfig;
    std::printf("replay run directory (logs, candump -L bus.log): %s\n", dir_.c_str());
    // Line-buffered: the test reads the log while candump writes it.
    ASSERT_TRUE(candump_.start({"stdbuf", "-oL", "candump", "-L", "vcan0"}, dir_ + "/bus.log"));
    std::this_thread::sleep_for(300ms);
    // SCHED_FIFO 90: the simulated drive is its own hardware (see test_vcan_e2e.cpp).
    ASSERT_TRUE(sim_.start(
        {TCLF_ROBOT_SIM_BIN, "--config", config_path_, "--can", "vcan0", "--rt-priority", "90"},
        dir_ + "/sim.log"));
    ASSERT_TRUE(controller_.start({TCLF_CONTROLLER_BIN, "--config", config_path_, "--can", "vcan0"},
                                  dir_ + "/controller.log"));
  }

  void TearDown() override {
    controller_.stop(SIGTERM);
    sim_.stop(SIGTERM);
    candump_.stop(SIGTERM);
  }

  std::vector<LoggedFrame> bus() { return read_log(dir_ + "/bus.log"); }

  int supervisor(const std::string& action) {
    return run_and_wait({TCLF_SUPERVISOR_BIN, "--can", "vcan0", "--state-file",
                         dir_ + "/supervisor.counter", action});
  }

  // The first ControllerStatus after from_s that shows `state`, polling up to timeout_s.
  std::optional<double> wait_for_state(ControllerState state, double from_s, double timeout_s) {
    const double end = realtime_s() + timeout_s;
    while (realtime_s() < end) {
      for (const StatusSample& s : statuses(bus(), from_s)) {
        if (s.status.state == state) return s.t_s;
      }
      std::this_thread::sleep_for(200ms);
    }
    return std::nullopt;
  }

  // tclf-supervisor `action` (with the handshake), retried up to 3 times until `state` shows.
  std::optional<double> request_until(const std::string& action, ControllerState state) {
    for (int attempt = 0; attempt < 3; ++attempt) {
      const double sent_at = realtime_s();
      const int rc = supervisor(action);
      if (rc != 0 && rc != 3) return std::nullopt;  // 3: refused, e.g. a stale guest moment
      if (auto t = wait_for_state(state, sent_at - 0.2, 5.0)) return t;
    }
    return std::nullopt;
  }

  // cansend of a recorded frame, verbatim: right away, once more 0.3 s later (inside the
  // supervisor E2E timeout), and twice after it (1.5 s and 3 s later).
  void replay(const LoggedFrame& recorded) {
    for (const auto pause : {0ms, 300ms, 1200ms, 1500ms}) {
      std::this_thread::sleep_for(pause);
      ASSERT_EQ(run_and_wait({"cansend", "vcan0", recorded.cansend}), 0) << recorded.cansend;
    }
    std::this_thread::sleep_for(1s);  // answers to the last copy are on the bus
  }

  std::string dir_, config_path_;
  Process candump_, sim_, controller_;
};

TEST_F(VcanReplay, AnEnableOrResetTakenFromTheWireAndSentAgainWithCansendIsRefused) {
  ASSERT_TRUE(wait_for_state(ControllerState::idle, 0.0, 20.0)) << "no IDLE ControllerStatus";
  std::this_thread::sleep_for(1s);  // odometry and drive status healthy

  // --- 1. A real enable, recorded by candump; track, then disable -------------------------
  ASSERT_TRUE(request_until("enable", ControllerState::tracking)) << "enable did not track";
  const auto recorded_enable = last_command(bus(), SupervisorAction::enable);
  ASSERT_TRUE(recorded_enable) << "the enable frame is not on the recorded bus";
  std::this_thread::sleep_for(2s);
  const double disabled_at = realtime_s();
  ASSERT_EQ(supervisor("disable"), 0);
  const auto idle_at = wait_for_state(ControllerState::idle, disabled_at, 10.0);
  ASSERT_TRUE(idle_at) << "disable did not end in IDLE";
  std::this_thread::sleep_for(500ms);  // the wheels at rest: an enable would be accepted now

  // --- 2. The recorded enable, replayed: never TRACKING ------------------------------------
  const double replayed_at = realtime_s();
  replay(*recorded_enable);
  {
    const auto frames = bus();
    EXPECT_EQ(count_copies(frames, recorded_enable->cansend, replayed_at), 4u)
        << "the replayed frames are not on the bus";
    const auto st = statuses(frames, *idle_at);
    ASSERT_GT(st.size(), 20u) << "the controller stopped reporting";
    for (const StatusSample& s : st) {
      EXPECT_NE(s.status.state, ControllerState::tracking)
          << "TRACKING again at " << s.t_s - replayed_at << " s after the first replay of "
          << recorded_enable->cansend;
    }
    EXPECT_EQ(st.back().status.state, ControllerState::idle);
  }

  // --- 3. A fresh handshake still enables (the replays failed for freshness alone) ----------
  ASSERT_TRUE(request_until("enable", ControllerState::tracking))
      << "a fresh enable after the replays did not track";

  // --- 4. The same for fault_reset: e-stop, reset (recorded), e-stop, replay: FAULT stays ---
  ASSERT_EQ(supervisor("estop"), 0);
  ASSERT_TRUE(wait_for_state(ControllerState::fault, realtime_s() - 1.0, 5.0));
  ASSERT_TRUE(request_until("reset", ControllerState::idle)) << "reset did not lead to IDLE";
  const auto recorded_reset = last_command(bus(), SupervisorAction::fault_reset);
  ASSERT_TRUE(recorded_reset);
  const double estop_at = realtime_s();
  ASSERT_EQ(supervisor("estop"), 0);
  // From estop_at on: just before it the controller was still in the FAULT the reset cleared.
  const auto fault_at = wait_for_state(ControllerState::fault, estop_at, 5.0);
  ASSERT_TRUE(fault_at);
  replay(*recorded_reset);
  {
    const auto st = statuses(bus(), *fault_at);
    ASSERT_GT(st.size(), 20u);
    for (const StatusSample& s : st) {
      EXPECT_EQ(s.status.state, ControllerState::fault)
          << "left FAULT at " << s.t_s << " after a replayed reset " << recorded_reset->cansend;
    }
  }
  ASSERT_TRUE(request_until("reset", ControllerState::idle)) << "a fresh reset did not work";
}

}  // namespace
