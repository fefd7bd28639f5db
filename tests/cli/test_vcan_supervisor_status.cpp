// tclf-supervisor status on vcan0 against a running tclf-controller and tclf-robot-sim: the
// state, the fault flags by name, the telemetry and the FirmwareVersion the controller sends
// (its git hash and the fingerprint of the config it runs); --watch until SIGINT (exit 0); exit
// 4 without a controller. Label vcan: runs inside tools/with-vcan.
#include <gtest/gtest.h>
#include <net/if.h>
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../e2e/vcan_harness.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/config_fingerprint.hpp"
#include "tclf/version.hpp"

namespace {

using namespace std::chrono_literals;
using namespace tclf::e2e;

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// `tclf-supervisor --can vcan0 ARGS > out`: its exit status.
int supervisor_to(const std::string& args, const std::string& out) {
  const std::string command = std::string(TCLF_SUPERVISOR_BIN) + " --can vcan0 " + args + " > " +
                              out + " 2> " + out + ".err";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

class VcanSupervisorStatus : public ::testing::Test {
 protected:
  void SetUp() override {
    if (if_nametoindex("vcan0") == 0) {
      GTEST_SKIP() << "no vcan0 here: run inside tools/with-vcan (ctest -L vcan)";
    }
    dir_ = make_run_dir("tclf-status", "status.toml", config_text_);
    ASSERT_FALSE(dir_.empty());
    log_.emplace(dir_ + "/bus.log");
    ASSERT_TRUE(start_rig(candump_, sim_, controller_, dir_, dir_ + "/status.toml"));
  }
  void TearDown() override { stop_rig(candump_, sim_, controller_); }

  // version=X.Y.Z git=HASH config=0xHASH, as this build and this config give it.
  std::string expected_version_line() const {
    auto config = tclf::firmware::parse_config(config_text_);
    EXPECT_TRUE(config.has_value());
    config->can.interface = {'v', 'c', 'a', 'n', '0'};  // what --can vcan0 makes of it
    const tclf::version::BuildInfo build = tclf::version::build_info();
    char line[96];
    if (build.git_known) {
      std::snprintf(line, sizeof line, "version=%u.%u.%u git=%08x%s config=0x%08x",
                    unsigned{build.major}, unsigned{build.minor}, unsigned{build.patch},
                    static_cast<unsigned>(build.git_hash), build.git_dirty ? "-dirty" : "",
                    static_cast<unsigned>(tclf::firmware::fold_fingerprint(
                        tclf::firmware::config_fingerprint(*config))));
    } else {
      std::snprintf(line, sizeof line, "version=%u.%u.%u git=unknown config=0x%08x",
                    unsigned{build.major}, unsigned{build.minor}, unsigned{build.patch},
                    static_cast<unsigned>(tclf::firmware::fold_fingerprint(
                        tclf::firmware::config_fingerprint(*config))));
    }
    return line;
  }

  const std::string config_text_ = vcan_config();
  std::string dir_;
  std::optional<BusLog> log_;
  Process candump_, sim_, controller_;
};

TEST_F(VcanSupervisorStatus, ShowsStateFaultsTelemetryAndTheVersionTheControllerRuns) {
  const std::string out = dir_ + "/status.txt";
  // The controller's start-up (mlockall, the config checks) takes seconds in a guest.
  ASSERT_TRUE(wait_for_state(
      [this]() -> const auto& { return log_->frames(); }, tclf::protocol::ControllerState::idle,
      0.0, 20.0))
      << "no IDLE ControllerStatus";
  ASSERT_EQ(supervisor_to("--wait-ms 3000 status", out), 0) << read_text(out + ".err");
  const std::string idle = read_text(out);
  std::printf("%s", idle.c_str());
  EXPECT_EQ(idle.rfind("state=IDLE faults=none status=", 0), 0U) << idle;
  EXPECT_NE(idle.find("\n" + expected_version_line() + "\n"), std::string::npos) << idle;
  // No run-time request yet: the config's [trajectory], nothing answered, nothing refused.
  EXPECT_NE(idle.find("\nreference=config t=0.00 s remaining="), std::string::npos) << idle;
  EXPECT_NE(idle.find(" last_sequence=0 last_refusal=ok\n"), std::string::npos) << idle;

  const std::string counter = dir_ + "/supervisor.counter";
  ASSERT_TRUE(enable_until_tracking(
      [this]() -> const auto& { return log_->frames(); }, counter));
  Process watch;
  ASSERT_TRUE(watch.start({TCLF_SUPERVISOR_BIN, "--can", "vcan0", "status", "--watch"},
                          dir_ + "/watch.txt"));
  // Until it has printed a few TRACKING lines (a guest stall can delay its start by seconds).
  for (int i = 0; i < 100; ++i) {
    std::this_thread::sleep_for(100ms);
    const std::string so_far = read_text(dir_ + "/watch.txt");
    std::size_t lines_so_far = 0;
    for (std::size_t p = so_far.find("state=TRACKING "); p != std::string::npos;
         p = so_far.find("state=TRACKING ", p + 1)) {
      ++lines_so_far;
    }
    if (lines_so_far >= 5) break;
  }
  const int status = watch.stop(SIGINT);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  const std::string watched = read_text(dir_ + "/watch.txt");
  std::printf("%s", watched.c_str());
  int tracking_lines = 0;
  std::istringstream lines(watched);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("state=TRACKING ", 0) == 0) {
      ++tracking_lines;
      EXPECT_NE(line.find(" e1="), std::string::npos) << line;
      EXPECT_NE(line.find(" mu="), std::string::npos) << line;
    }
  }
  EXPECT_GE(tracking_lines, 5) << watched;  // ControllerStatus every 100 ms

  ASSERT_EQ(tclf::e2e::supervisor(counter, "estop"), 0);
  ASSERT_EQ(supervisor_to("status", out), 0);
  const std::string fault = read_text(out);
  EXPECT_EQ(fault.rfind("state=FAULT faults=estop status=", 0), 0U) << fault;

  controller_.stop(SIGTERM);
  EXPECT_EQ(supervisor_to("--wait-ms 300 status", out), 4);
  EXPECT_NE(read_text(out + ".err").find("no ControllerStatus"), std::string::npos);
}

}  // namespace
