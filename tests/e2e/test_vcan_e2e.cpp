// End to end over a real vcan0, in real time: tclf-controller and tclf-robot-sim as separate
// processes, candump -L as a third observer recording the bus to a file, tclf-supervisor for
// enable / reset / e-stop. Every check decodes the recorded frames with the protocol codec; the
// controller's own report is not used.
//
// Timing inside user-mode Linux (where CI runs this) is functional, not real-time: the config
// below keeps the 10 ms period but uses timeouts of a few hundred ms, and every time bound here
// is generous (a second where the firmware needs tens of milliseconds).
//
// Skipped when there is no vcan0: run it with tools/with-vcan (ctest -L vcan inside it).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <net/if.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/protocol/protocol.hpp"

extern char** environ;

namespace {

using namespace std::chrono_literals;
using tclf::protocol::MessageKind;

// The wheelchair scenario with timeouts loose enough for user-mode Linux (see the top).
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
e2e_max_bad_in_row = 5
overruns_to_fault = 1000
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

double realtime_s() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

class Process {
 public:
  Process() = default;
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  ~Process() { stop(SIGKILL); }

  bool start(const std::vector<std::string>& args, const std::string& log_path) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    const int rc = posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) pid_ = -1;
    return rc == 0;
  }

  // Signal, then reap (SIGKILL after 3 s if it does not go).
  int stop(int signal_number = SIGTERM) {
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

  [[nodiscard]] bool running() const { return pid_ > 0 && waitpid(pid_, nullptr, WNOHANG) == 0; }

 private:
  pid_t pid_ = -1;
};

int run_and_wait(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0) return -1;
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

struct LoggedFrame {
  double t_s = 0.0;  // CLOCK_REALTIME, as candump -L stamps
  tclf::hal::CanFrame frame;
};

// Parses one candump -L line: "(1702524250.123456) vcan0 100#0102030405060708".
std::optional<LoggedFrame> parse_candump_line(const std::string& line) {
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

bool is(const LoggedFrame& f, MessageKind kind) {
  return f.frame.id == tclf::protocol::message_info(kind).can_id;
}

struct StatusSample {
  double t_s;
  tclf::protocol::ControllerStatus status;
};

std::vector<StatusSample> statuses(const std::vector<LoggedFrame>& frames, double from_s = 0.0) {
  std::vector<StatusSample> out;
  for (const LoggedFrame& f : frames) {
    if (f.t_s < from_s || !is(f, MessageKind::controller_status)) continue;
    if (auto d = tclf::protocol::decode_controller_status(f.frame)) out.push_back({f.t_s, d->msg});
  }
  return out;
}

struct CommandSample {
  double t_s;
  tclf::protocol::DriveCommand command;
};

std::vector<CommandSample> commands(const std::vector<LoggedFrame>& frames, double from_s = 0.0,
                                    double to_s = 1e300) {
  std::vector<CommandSample> out;
  for (const LoggedFrame& f : frames) {
    if (f.t_s < from_s || f.t_s >= to_s || !is(f, MessageKind::drive_command)) continue;
    if (auto d = tclf::protocol::decode_drive_command(f.frame)) out.push_back({f.t_s, d->msg});
  }
  return out;
}

std::vector<double> error_norms(const std::vector<LoggedFrame>& frames, double from_s,
                                double to_s) {
  std::vector<double> out;
  for (const LoggedFrame& f : frames) {
    if (f.t_s < from_s || f.t_s >= to_s || !is(f, MessageKind::telemetry_error)) continue;
    if (auto d = tclf::protocol::decode_telemetry_error(f.frame)) {
      const auto& e = d->msg;
      if (std::isfinite(e.e1_m) && std::isfinite(e.e2_m) && std::isfinite(e.e3_rad)) {
        out.push_back(std::sqrt(e.e1_m * e.e1_m + e.e2_m * e.e2_m + e.e3_rad * e.e3_rad));
      }
    }
  }
  return out;
}

double mean(const std::vector<double>& v) {
  double sum = 0.0;
  for (double x : v) sum += x;
  return v.empty() ? std::nan("") : sum / static_cast<double>(v.size());
}

bool is_zero(const tclf::protocol::DriveCommand& c) {
  return !c.enable || (c.left_wheel_radps == 0.0 && c.right_wheel_radps == 0.0);
}

using tclf::protocol::ControllerState;

class VcanEndToEnd : public ::testing::Test {
 protected:
  void SetUp() override {
    if (if_nametoindex("vcan0") == 0) {
      GTEST_SKIP() << "no vcan0 here: run inside tools/with-vcan (ctest -L vcan)";
    }
    char dir_template[] = "/tmp/tclf-e2e.XXXXXX";
    ASSERT_NE(mkdtemp(dir_template), nullptr);
    dir_ = dir_template;
    config_path_ = dir_ + "/e2e.toml";
    std::ofstream(config_path_) << kConfig;
    counter_path_ = dir_ + "/supervisor.counter";
    candump_log_ = dir_ + "/bus.log";
    log_.emplace(candump_log_);
    std::printf("e2e run directory (logs, candump -L bus.log): %s\n", dir_.c_str());
  }

  void start_candump() {
    // Line-buffered: the test reads the log while candump writes it.
    ASSERT_TRUE(candump_.start({"/usr/bin/stdbuf", "-oL", "/usr/bin/candump", "-L", "vcan0"},
                               candump_log_));
  }
  void start_controller() {
    ASSERT_TRUE(controller_.start({TCLF_CONTROLLER_BIN, "--config", config_path_, "--can", "vcan0"},
                                  dir_ + "/controller.log"));
  }
  void start_sim(Process& sim, const std::string& log, const std::vector<std::string>& extra = {}) {
    // The drive is its own hardware: nothing on the controller's computer starves it. Here it
    // shares one guest CPU with the controller (SCHED_FIFO 80), which on a loaded host can run
    // back to back and starve normal processes; SCHED_FIFO 90 keeps the simulated drive alive.
    std::vector<std::string> args{TCLF_ROBOT_SIM_BIN, "--config", config_path_, "--can", "vcan0",
                                  "--rt-priority",    "90"};
    args.insert(args.end(), extra.begin(), extra.end());
    ASSERT_TRUE(sim.start(args, dir_ + "/" + log));
  }
  int supervisor(const std::string& action) {
    return run_and_wait(
        {TCLF_SUPERVISOR_BIN, "--can", "vcan0", "--state-file", counter_path_, action});
  }

  const std::vector<LoggedFrame>& bus() { return log_->frames(); }

  // Waits (polling the recorded bus) until a ControllerStatus after from_s shows `state`.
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

  // Enable (tclf-supervisor copies the challenge of the latest ControllerStatus into it), and
  // again (up to 3 times) if the controller refused it: it refuses while odometry or drive
  // status is stale, which a stall of the guest can cause for a moment, and when the challenge
  // changed between the status read and the enable (exit status 3).
  std::optional<double> enable_until_tracking() {
    for (int attempt = 0; attempt < 3; ++attempt) {
      const double sent_at = realtime_s();
      const int rc = supervisor("enable");
      if (rc != 0 && rc != 3) return std::nullopt;
      if (auto t = wait_for_state(ControllerState::tracking, sent_at - 0.2, 5.0)) return t;
    }
    return std::nullopt;
  }

  void TearDown() override {
    controller_.stop(SIGTERM);
    candump_.stop(SIGTERM);
  }

  std::string dir_, config_path_, counter_path_, candump_log_;
  std::optional<BusLog> log_;
  Process candump_, controller_;
};

TEST_F(VcanEndToEnd, TracksWithinTheConstraintSurvivesASimulatorCrashAndStopsOnEstop) {
  auto config = tclf::firmware::parse_config(kConfig);
  ASSERT_TRUE(config.has_value()) << config.error().message();
  auto constraint = tclf::firmware::make_constraint(*config);
  ASSERT_TRUE(constraint.has_value()) << constraint.error().message();

  start_candump();
  std::this_thread::sleep_for(300ms);
  Process sim1;
  start_sim(sim1, "sim1.log");
  start_controller();
  ASSERT_TRUE(wait_for_state(ControllerState::idle, 0.0, 20.0)) << "no IDLE ControllerStatus";
  std::this_thread::sleep_for(1s);  // odometry and drive status healthy

  // --- 1. Tracking for at least 10 s --------------------------------------------------------
  const auto tracking_since = enable_until_tracking();
  ASSERT_TRUE(tracking_since) << "enable did not lead to TRACKING";
  std::this_thread::sleep_for(12s);
  const double tracked_until = realtime_s();
  {
    const auto frames = bus();
    // Still tracking at the end of the phase.
    const auto st = statuses(frames, tracked_until - 0.5);
    ASSERT_FALSE(st.empty());
    EXPECT_EQ(st.back().status.state, ControllerState::tracking);
    const auto early = error_norms(frames, *tracking_since, *tracking_since + 1.0);
    const auto late = error_norms(frames, tracked_until - 1.0, tracked_until);
    ASSERT_FALSE(early.empty());
    ASSERT_FALSE(late.empty());
    EXPECT_LT(mean(late), 0.5 * mean(early)) << "tracking error did not converge";
    EXPECT_LT(mean(late), 0.1);
    const auto moving = commands(frames, *tracking_since, tracked_until);
    ASSERT_GT(moving.size(), 500u) << "too few commands in 12 s of tracking";
    // The ground truth moved along a path (the simulator follows the commands it got).
    double path_m = 0.0;
    bool have_previous = false;
    tclf::protocol::SimGroundTruth previous{};
    for (const LoggedFrame& f : frames) {
      if (!is(f, MessageKind::sim_ground_truth) || f.t_s < *tracking_since) continue;
      if (auto d = tclf::protocol::decode_sim_ground_truth(f.frame)) {
        if (have_previous)
          path_m += std::hypot(d->msg.x_m - previous.x_m, d->msg.y_m - previous.y_m);
        previous = d->msg;
        have_previous = true;
      }
    }
    EXPECT_GT(path_m, 2.0) << "the simulated chair hardly moved in 12 s of tracking";
  }

  // --- 2. The simulator dies: zero commands within the timeout, then FAULT --------------------
  const double killed_at = realtime_s();
  sim1.stop(SIGKILL);
  const auto fault_at = wait_for_state(ControllerState::fault, killed_at, 10.0);
  ASSERT_TRUE(fault_at) << "no FAULT after the simulator died";
  {
    const auto after = commands(bus(), killed_at);
    double first_zero = -1.0;
    for (const CommandSample& c : after) {
      if (is_zero(c.command)) {
        first_zero = c.t_s;
        break;
      }
    }
    ASSERT_GT(first_zero, 0.0) << "no zero command after the simulator died";
    // Odometry timeout 150 ms (+ scheduling slack in user-mode Linux).
    EXPECT_LT(first_zero - killed_at, 1.0);
    for (const CommandSample& c : commands(bus(), *fault_at)) {
      EXPECT_TRUE(is_zero(c.command)) << "nonzero command in FAULT at " << c.t_s;
    }
  }

  // --- 3. Restart the simulator (with CRC and counter faults), reset, enable: tracking again --
  Process sim2;
  const double restarted_at = realtime_s();
  start_sim(sim2, "sim2.log",
            {"--fault", "corrupt_crc@3.0:0.025", "--fault", "repeat_counter@5.0:0.025"});
  std::this_thread::sleep_for(1500ms);
  ASSERT_EQ(supervisor("reset"), 0);
  ASSERT_TRUE(wait_for_state(ControllerState::idle, realtime_s() - 0.2, 5.0))
      << "fault-reset did not lead to IDLE";
  std::this_thread::sleep_for(300ms);
  const auto resumed_at = enable_until_tracking();
  ASSERT_TRUE(resumed_at) << "no TRACKING after restart + reset + enable";
  // Past both injections (3 s and 5 s after the restart), plus margin.
  while (realtime_s() < restarted_at + 8.0) std::this_thread::sleep_for(100ms);
  {
    const auto frames = bus();
    const auto st = statuses(frames, *resumed_at);
    ASSERT_FALSE(st.empty());
    // The injected bad frames were rejected and counted, and too few in a row to stop tracking.
    std::uint32_t before = 0;
    std::uint32_t after = 0;
    for (const StatusSample& s : st) {
      if (s.t_s < restarted_at + 2.8) before = s.status.e2e_error_count;
      after = s.status.e2e_error_count;
      EXPECT_EQ(s.status.state, ControllerState::tracking) << "left TRACKING at " << s.t_s;
    }
    EXPECT_GT(after, before) << "corrupted / repeated frames were not counted";
    const auto moving = commands(frames, *resumed_at + 1.0);
    std::size_t nonzero = 0;
    for (const CommandSample& c : moving) nonzero += is_zero(c.command) ? 0 : 1;
    EXPECT_GT(nonzero, moving.size() / 2) << "tracking did not resume";
  }

  // --- 4. E-stop: zero command on the next cycle, then FAULT --------------------------------
  ASSERT_EQ(supervisor("estop"), 0);
  ASSERT_TRUE(wait_for_state(ControllerState::fault, realtime_s() - 1.0, 5.0));
  std::this_thread::sleep_for(300ms);
  {
    const auto frames = bus();
    double estop_at = -1.0;
    for (const LoggedFrame& f : frames) {
      if (!is(f, MessageKind::supervisor_command)) continue;
      auto d = tclf::protocol::decode_supervisor_command(f.frame);
      if (d && d->msg.action == tclf::protocol::SupervisorAction::estop) estop_at = f.t_s;
    }
    ASSERT_GT(estop_at, 0.0) << "the e-stop frame is not on the recorded bus";
    const auto after = commands(frames, estop_at);
    ASSERT_GE(after.size(), 3u);
    // The cycle running when the frame arrived may already have sent its command; the next one
    // must be zero, and every one after it.
    for (std::size_t i = 1; i < after.size(); ++i) {
      EXPECT_TRUE(is_zero(after[i].command)) << "command " << i << " after the e-stop";
    }
    const auto st = statuses(frames, estop_at);
    ASSERT_FALSE(st.empty());
    EXPECT_NE(st.back().status.fault_bits & tclf::protocol::controller_fault::estop, 0);
  }

  sim2.stop(SIGTERM);
  controller_.stop(SIGTERM);
  std::this_thread::sleep_for(200ms);
  candump_.stop(SIGTERM);

  // --- 5. The constraint held on every command frame on the bus -----------------------------
  const auto all = commands(bus());
  ASSERT_GT(all.size(), 1000u);
  std::size_t violations = 0;
  double max_g = -INFINITY;
  for (const CommandSample& c : all) {
    const tclf::Vec<2> u = tclf::firmware::body_velocity_from(
        config->chair, {c.command.left_wheel_radps, c.command.right_wheel_radps});
    const double g = tclf::firmware::constraint_value(*constraint, tclf::Vec<3>::Zero(), u);
    max_g = std::max(max_g, g);
    const bool wheel_ok =
        std::abs(c.command.left_wheel_radps) <= config->limits.wheel_speed_radps &&
        std::abs(c.command.right_wheel_radps) <= config->limits.wheel_speed_radps;
    if (g > 0.0 || !wheel_ok) ++violations;
  }
  EXPECT_EQ(violations, 0u) << "max G over " << all.size() << " commands: " << max_g;
  std::printf("e2e: %zu command frames decoded from the bus, max G = %.4f\n", all.size(), max_g);
}

}  // namespace
