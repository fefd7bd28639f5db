// tclf-supervisor --can IFACE [--counter N | --state-file PATH] enable|disable|estop|reset|select N
// Sends one E2E-valid SupervisorCommand. The alive counter must advance by one per frame for the
// controller's E2E check, so it is kept in a small state file between calls (default
// /tmp/tclf-supervisor-IFACE.counter, or $TCLF_SUPERVISOR_STATE), or given with --counter.
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/socketcan_bus.hpp"
#include "tclf/protocol/protocol.hpp"

namespace {

int usage(const char* why) {
  std::fprintf(stderr,
               "tclf-supervisor: %s\n"
               "usage: tclf-supervisor --can IFACE [--counter N | --state-file PATH] "
               "enable|disable|estop|reset|select N\n",
               why);
  return 2;
}

int read_counter(const char* path) {
  std::FILE* file = std::fopen(path, "r");
  if (file == nullptr) return 0;  // first use
  int value = 0;
  if (std::fscanf(file, "%d", &value) != 1 || value < 0 || value > 14) value = 0;
  std::fclose(file);
  return value;
}

void write_counter(const char* path, int value) {
  std::FILE* file = std::fopen(path, "w");
  if (file == nullptr) {
    std::fprintf(stderr,
                 "tclf-supervisor: cannot write the counter to %s (next call starts at 0)\n", path);
    return;
  }
  std::fprintf(file, "%d\n", value);
  std::fclose(file);
}

}  // namespace

int main(int argc, char** argv) {
  const char* interface = nullptr;
  const char* state_file = std::getenv("TCLF_SUPERVISOR_STATE");
  int counter = -1;
  const char* action_name = nullptr;
  long trajectory_index = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--can" && has_value) {
      interface = argv[++i];
    } else if (arg == "--counter" && has_value) {
      counter = std::atoi(argv[++i]);
      if (counter < 0 || counter > 14) return usage("--counter must be 0..14");
    } else if (arg == "--state-file" && has_value) {
      state_file = argv[++i];
    } else if (action_name == nullptr && !arg.starts_with("--")) {
      action_name = argv[i];
      if (arg == "select") {
        if (!has_value) return usage("select needs a trajectory index");
        char* end = nullptr;
        trajectory_index = std::strtol(argv[++i], &end, 10);
        if (*end != '\0' || trajectory_index < 0 || trajectory_index > 255) {
          return usage("the trajectory index must be 0..255");
        }
      }
    } else {
      return usage("unknown or incomplete option");
    }
  }
  if (interface == nullptr || action_name == nullptr)
    return usage("--can and an action are needed");

  using tclf::protocol::SupervisorAction;
  tclf::protocol::SupervisorCommand command;
  command.trajectory_index = static_cast<std::uint8_t>(trajectory_index);
  const std::string_view action = action_name;
  if (action == "enable") {
    command.action = SupervisorAction::enable;
  } else if (action == "disable") {
    command.action = SupervisorAction::disable;
  } else if (action == "estop") {
    command.action = SupervisorAction::estop;
  } else if (action == "reset") {
    command.action = SupervisorAction::fault_reset;
  } else if (action == "select") {
    command.action = SupervisorAction::select_trajectory;
  } else {
    return usage("the action must be enable, disable, estop, reset or select N");
  }

  char default_state[96];
  if (state_file == nullptr) {
    std::snprintf(default_state, sizeof default_state, "/tmp/tclf-supervisor-%s.counter",
                  interface);
    state_file = default_state;
  }
  if (counter < 0) counter = read_counter(state_file);

  tclf::hal::SocketCanConfig config;
  if (!config.set_interface(interface)) return usage("bad interface name");
  config.add_filter({0x7FF, 0x7FF, false});  // we only send: accept (almost) nothing
  auto bus = tclf::hal::SocketCanBus::open(config);
  if (!bus) {
    std::fprintf(stderr, "tclf-supervisor: %.*s\n", static_cast<int>(bus.error().message().size()),
                 bus.error().message().data());
    return 1;
  }
  const tclf::hal::CanFrame frame =
      tclf::protocol::encode(command, static_cast<std::uint8_t>(counter));
  tclf::hal::MonotonicClock clock;
  tclf::hal::IoResult result = tclf::hal::IoResult::would_block();
  for (int attempt = 0; attempt < 50 && !result.ok(); ++attempt) {
    result = bus->send(frame);
    if (result.status == tclf::hal::IoStatus::error) break;
    if (!result.ok()) clock.sleep_until_ns(clock.now_ns() + 2'000'000);  // TX queue full: retry
  }
  if (!result.ok()) {
    std::fprintf(stderr, "tclf-supervisor: send on %s failed: %s\n", interface, result.message);
    return 1;
  }
  write_counter(state_file, counter >= 14 ? 0 : counter + 1);
  std::printf("tclf-supervisor: sent %s (counter %d) on %s\n", action_name, counter, interface);
  return 0;
}
