// Fault injection over a real vcan0 (issue 9, defect 1): tclf-controller and tclf-robot-sim run
// as two processes, candump -L records the bus, and this test is a second node on the bus that
// mixes random 8-byte payloads into the simulator's valid WheelOdometry on 0x110 (~700 frames/s
// for 2 s). Everything is judged from the recorded frames, decoded with the protocol codec:
// the commands reach zero within the deceleration ramp, and FAULT latches until `reset`.
//
// Timing in user-mode Linux is functional, not real-time (see test_vcan_e2e.cpp): the timeouts
// are relaxed as there, and the time bounds carry a second of slack.
//
// The process, candump and parsing helpers are a copy of test_vcan_e2e.cpp's, kept small.
// Skipped when there is no vcan0: run it with tools/with-vcan (ctest -L vcan inside it).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/protocol/protocol.hpp"

extern char** environ;

namespace {

using namespace std::chrono_literals;
using tclf::protocol::ControllerState;
using tclf::protocol::MessageKind;

// The wheelchair scenario of test_vcan_e2e.cpp; the E2E rules at their defaults.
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
overruns_to_fault = 1000
max_error_norm = 1.5
alpha_max = 0.0
reverse_heading_rad = 2.6
reverse_hold_ms = 1000
region = "uncertified"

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

  void stop(int signal_number = SIGTERM) {
    if (pid_ <= 0) return;
    kill(pid_, signal_number);
    int status = 0;
    for (int i = 0; i < 300; ++i) {
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return;
      }
      std::this_thread::sleep_for(10ms);
    }
    kill(pid_, SIGKILL);
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }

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

// One candump -L line: "(1702524250.123456) vcan0 100#0102030405060708".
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
  f.frame.id = static_cast<std::uint32_t>(std::stoul(b.substr(0, hash), nullptr, 16));
  f.frame.dlc = static_cast<std::uint8_t>(data.size() / 2);
  for (std::size_t i = 0; i < f.frame.dlc; ++i) {
    f.frame.data[i] = static_cast<std::uint8_t>(std::stoul(data.substr(2 * i, 2), nullptr, 16));
  }
  return f;
}

std::vector<LoggedFrame> read_bus(const std::string& path) {
  std::vector<LoggedFrame> frames;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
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

std::vector<CommandSample> commands(const std::vector<LoggedFrame>& frames, double from_s) {
  std::vector<CommandSample> out;
  for (const LoggedFrame& f : frames) {
    if (f.t_s < from_s || !is(f, MessageKind::drive_command)) continue;
    if (auto d = tclf::protocol::decode_drive_command(f.frame)) out.push_back({f.t_s, d->msg});
  }
  return out;
}

bool is_zero(const tclf::protocol::DriveCommand& c) {
  return !c.enable || (c.left_wheel_radps == 0.0 && c.right_wheel_radps == 0.0);
}

// A second node: random 8-byte payloads on `can_id`, about `rate_hz`, for `duration_s`.
// Returns the number of frames written.
int send_garbage(std::uint32_t can_id, double rate_hz, double duration_s) {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return -1;
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex("vcan0"));
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    return -1;
  }
  std::mt19937 rng(20261216);
  int sent = 0;
  const double end = realtime_s() + duration_s;
  const auto gap = std::chrono::microseconds(static_cast<long>(1e6 / rate_hz));
  while (realtime_s() < end) {
    can_frame frame{};
    frame.can_id = can_id;
    frame.can_dlc = 8;
    for (auto& byte : frame.data) byte = static_cast<std::uint8_t>(rng() & 0xFFU);
    if (write(fd, &frame, sizeof frame) == static_cast<ssize_t>(sizeof frame)) ++sent;
    std::this_thread::sleep_for(gap);
  }
  close(fd);
  return sent;
}

class VcanFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    if (if_nametoindex("vcan0") == 0) {
      GTEST_SKIP() << "no vcan0 here: run inside tools/with-vcan (ctest -L vcan)";
    }
    char dir_template[] = "/tmp/tclf-vcan-faults.XXXXXX";
    ASSERT_NE(mkdtemp(dir_template), nullptr);
    dir_ = dir_template;
    config_path_ = dir_ + "/faults.toml";
    std::ofstream(config_path_) << kConfig;
    counter_path_ = dir_ + "/supervisor.counter";
    bus_log_ = dir_ + "/bus.log";
    std::printf("vcan faults run directory (logs, candump -L bus.log): %s\n", dir_.c_str());
    ASSERT_TRUE(
        candump_.start({"/usr/bin/stdbuf", "-oL", "/usr/bin/candump", "-L", "vcan0"}, bus_log_));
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

  int supervisor(const std::string& action) {
    return run_and_wait(
        {TCLF_SUPERVISOR_BIN, "--can", "vcan0", "--state-file", counter_path_, action});
  }

  std::optional<double> wait_for_state(ControllerState state, double from_s, double timeout_s) {
    const double end = realtime_s() + timeout_s;
    while (realtime_s() < end) {
      for (const StatusSample& s : statuses(read_bus(bus_log_), from_s)) {
        if (s.status.state == state) return s.t_s;
      }
      std::this_thread::sleep_for(200ms);
    }
    return std::nullopt;
  }

  std::string dir_, config_path_, counter_path_, bus_log_;
  Process candump_, sim_, controller_;
};

TEST_F(VcanFaults, GarbageMixedIntoValidOdometryStopsWithinTheRampAndLatchesFaultUntilReset) {
  auto config = tclf::firmware::parse_config(kConfig);
  ASSERT_TRUE(config.has_value()) << config.error().message();
  ASSERT_TRUE(wait_for_state(ControllerState::idle, 0.0, 20.0)) << "no IDLE ControllerStatus";
  std::this_thread::sleep_for(1s);  // odometry and drive status healthy

  std::optional<double> tracking_at;
  for (int attempt = 0; attempt < 3 && !tracking_at; ++attempt) {
    const double sent_at = realtime_s();
    ASSERT_NE(supervisor("enable"), 1) << "tclf-supervisor failed";
    tracking_at = wait_for_state(ControllerState::tracking, sent_at - 0.2, 5.0);
  }
  ASSERT_TRUE(tracking_at) << "enable did not lead to TRACKING";
  std::this_thread::sleep_for(4s);  // up to speed

  // --- Garbage on 0x110 while the simulator goes on sending valid odometry -------------------
  const double garbage_from = realtime_s();
  const int garbage =
      send_garbage(tclf::protocol::message_info(MessageKind::wheel_odometry).can_id, 700.0, 2.0);
  const double garbage_until = realtime_s();
  ASSERT_GT(garbage, 200) << "could not send on vcan0";
  std::this_thread::sleep_for(1500ms);  // the garbage is over: FAULT must hold by itself
  const auto frames = read_bus(bus_log_);

  // The valid odometry really was interleaved with the garbage.
  int valid_odometry = 0;
  for (const LoggedFrame& f : frames) {
    if (f.t_s >= garbage_from && f.t_s < garbage_until && is(f, MessageKind::wheel_odometry) &&
        tclf::protocol::decode_wheel_odometry(f.frame)) {
      ++valid_odometry;
    }
  }
  EXPECT_GT(valid_odometry, 50) << "the simulator's odometry was not on the bus meanwhile";

  // Commands reach zero within the deceleration ramp from the last command before the garbage.
  const auto before = commands(frames, garbage_from - 0.5);
  ASSERT_FALSE(before.empty());
  tclf::protocol::DriveCommand last_before = before.front().command;
  for (const CommandSample& c : before) {
    if (c.t_s < garbage_from) last_before = c.command;
  }
  const tclf::Vec<2> u0 = tclf::firmware::body_velocity_from(
      config->chair, {last_before.left_wheel_radps, last_before.right_wheel_radps});
  ASSERT_GT(std::abs(u0(0)), 0.05) << "not moving when the garbage started";
  const double ramp_s = std::max(std::abs(u0(0)) / config->limits.accel_mps2,
                                 std::abs(u0(1)) / config->limits.yaw_accel_radps2);
  const auto after = commands(frames, garbage_from);
  double first_zero = -1.0;
  for (const CommandSample& c : after) {
    if (is_zero(c.command)) {
      first_zero = c.t_s;
      break;
    }
  }
  ASSERT_GT(first_zero, 0.0) << "garbage mixed into valid odometry did not stop the chair ("
                             << garbage << " random frames)";
  EXPECT_LT(first_zero - garbage_from, ramp_s + 1.0)
      << "zero " << first_zero - garbage_from << " s after the garbage began; ramp " << ramp_s;
  // The stop is a ramp within the deceleration limit (per command, with quantisation slack).
  double previous_v = u0(0);
  for (const CommandSample& c : after) {
    if (c.t_s > first_zero) break;
    const tclf::Vec<2> u = tclf::firmware::body_velocity_from(
        config->chair, {c.command.left_wheel_radps, c.command.right_wheel_radps});
    const double v = is_zero(c.command) ? 0.0 : u(0);
    EXPECT_LE(std::abs(v - previous_v), config->limits.accel_mps2 * 0.01 + 0.01) << c.t_s;
    previous_v = v;
  }

  // FAULT, with the odometry E2E bit, held after the garbage ended and until reset.
  const auto st = statuses(frames, garbage_from);
  double fault_at = -1.0;
  for (const StatusSample& s : st) {
    if (s.status.state == ControllerState::fault) {
      fault_at = s.t_s;
      EXPECT_NE(s.status.fault_bits & tclf::protocol::controller_fault::odometry_e2e, 0);
      break;
    }
  }
  ASSERT_GT(fault_at, 0.0) << "no FAULT after the garbage";
  for (const StatusSample& s : st) {
    if (s.t_s >= fault_at) {
      EXPECT_EQ(s.status.state, ControllerState::fault) << "left FAULT without reset at " << s.t_s;
    }
  }
  for (const CommandSample& c : commands(frames, fault_at)) {
    EXPECT_TRUE(is_zero(c.command)) << "nonzero command in FAULT at " << c.t_s;
  }

  // An enable without reset is refused (tclf-supervisor exits 3) and FAULT stays.
  const double enable_at = realtime_s();
  EXPECT_EQ(supervisor("enable"), 3) << "enable without reset was not refused";
  std::this_thread::sleep_for(500ms);
  for (const StatusSample& s : statuses(read_bus(bus_log_), enable_at)) {
    EXPECT_EQ(s.status.state, ControllerState::fault) << "enable without reset left FAULT";
  }
  const double reset_at = realtime_s();
  EXPECT_EQ(supervisor("reset"), 0);
  EXPECT_TRUE(wait_for_state(ControllerState::idle, reset_at - 0.2, 5.0))
      << "reset did not lead to IDLE";
}

}  // namespace
