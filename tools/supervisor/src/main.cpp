// tclf-supervisor --can IFACE [--counter N | --state-file PATH] [--wait-ms MS]
//                 enable|disable|estop|reset|select N
// Sends one E2E-valid SupervisorCommand. The alive counter must advance by one per frame for the
// controller's E2E check, so it is kept in a small state file between calls (default
// /tmp/tclf-supervisor-IFACE.counter, or $TCLF_SUPERVISOR_STATE), or given with --counter.
//
// enable and reset do the freshness handshake: wait for a ControllerStatus, copy its challenge
// into the command, send, then read the next ControllerStatus (the controller sends one at once
// when the challenge changes) to tell whether the request was accepted.
// Exit status: 0 sent (enable/reset: and accepted), 1 error, 2 usage, 3 enable/reset refused,
// 4 no ControllerStatus within --wait-ms (is tclf-controller running on IFACE?).
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string_view>

#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/socketcan_bus.hpp"
#include "tclf/protocol/protocol.hpp"

namespace {

int usage(const char* why) {
  std::fprintf(stderr,
               "tclf-supervisor: %s\n"
               "usage: tclf-supervisor --can IFACE [--counter N | --state-file PATH] "
               "[--wait-ms MS] enable|disable|estop|reset|select N\n",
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

const char* state_name(tclf::protocol::ControllerState state) {
  switch (state) {
    case tclf::protocol::ControllerState::idle:
      return "IDLE";
    case tclf::protocol::ControllerState::tracking:
      return "TRACKING";
    case tclf::protocol::ControllerState::stopping:
      return "STOPPING";
    case tclf::protocol::ControllerState::fault:
      return "FAULT";
  }
  return "?";
}

// The next valid ControllerStatus (with a challenge other than `other`, if given) within
// wait_ns, or nothing.
std::optional<tclf::protocol::ControllerStatus> next_status(tclf::hal::SocketCanBus& bus,
                                                            tclf::hal::MonotonicClock& clock,
                                                            tclf::hal::TimeNs wait_ns,
                                                            std::optional<std::uint16_t> other) {
  const tclf::hal::TimeNs end_ns = clock.now_ns() + wait_ns;
  for (tclf::hal::TimeNs now = clock.now_ns(); now < end_ns; now = clock.now_ns()) {
    tclf::hal::CanFrame frame;
    if (!bus.receive(frame, end_ns - now).ok()) continue;
    const auto status = tclf::protocol::decode_controller_status(frame);
    if (status && (!other || status->msg.challenge != *other)) return status->msg;
  }
  return std::nullopt;
}

}  // namespace

int main(int argc, char** argv) {
  const char* interface = nullptr;
  const char* state_file = std::getenv("TCLF_SUPERVISOR_STATE");
  int counter = -1;
  const char* action_name = nullptr;
  long trajectory_index = 0;
  long wait_ms = 1000;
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
    } else if (arg == "--wait-ms" && has_value) {
      char* end = nullptr;
      wait_ms = std::strtol(argv[++i], &end, 10);
      if (*end != '\0' || wait_ms < 1 || wait_ms > 60'000) {
        return usage("--wait-ms must be 1..60000");
      }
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

  // enable and fault_reset must carry the controller's current challenge (README, "Fresh enable
  // and reset"); the other actions are accepted without one (stopping is always allowed).
  const bool handshake =
      command.action == SupervisorAction::enable || command.action == SupervisorAction::fault_reset;
  const std::uint32_t status_id =
      tclf::protocol::message_info(tclf::protocol::MessageKind::controller_status).can_id;

  tclf::hal::SocketCanConfig config;
  if (!config.set_interface(interface)) return usage("bad interface name");
  // Only ControllerStatus is read (the handshake); 0x7FF alone accepts (almost) nothing.
  config.add_filter({handshake ? status_id : 0x7FFU, 0x7FF, false});
  auto bus = tclf::hal::SocketCanBus::open(config);
  if (!bus) {
    std::fprintf(stderr, "tclf-supervisor: %.*s\n", static_cast<int>(bus.error().message().size()),
                 bus.error().message().data());
    return 1;
  }
  tclf::hal::MonotonicClock clock;
  const tclf::hal::TimeNs wait_ns = static_cast<tclf::hal::TimeNs>(wait_ms) * 1'000'000;
  if (handshake) {
    const auto status = next_status(*bus, clock, wait_ns, std::nullopt);
    if (!status) {
      std::fprintf(stderr,
                   "tclf-supervisor: no ControllerStatus on %s within %ld ms: is tclf-controller "
                   "running there? (%s needs its challenge; nothing sent)\n",
                   interface, wait_ms, action_name);
      return 4;
    }
    command.challenge = status->challenge;
  }
  const tclf::hal::CanFrame frame =
      tclf::protocol::encode(command, static_cast<std::uint8_t>(counter));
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
  if (!handshake) {
    std::printf("tclf-supervisor: sent %s (counter %d) on %s\n", action_name, counter, interface);
    return 0;
  }
  std::printf("tclf-supervisor: sent %s (counter %d, challenge 0x%04X) on %s\n", action_name,
              counter, static_cast<unsigned>(command.challenge), interface);
  // Accepted or refused, the attempt changes the challenge: the first status with another one
  // shows the outcome.
  const auto after = next_status(*bus, clock, wait_ns, command.challenge);
  if (!after) {
    std::fprintf(stderr, "tclf-supervisor: no answer from the controller within %ld ms\n", wait_ms);
    return 4;
  }
  const bool accepted = command.action == SupervisorAction::enable
                            ? after->state == tclf::protocol::ControllerState::tracking
                            : after->state != tclf::protocol::ControllerState::fault;
  if (!accepted) {
    std::fprintf(
        stderr,
        "tclf-supervisor: %s refused, controller in %s (faults 0x%04X). enable needs IDLE, "
        "fresh odometry and drive status, a drive at rest; reset needs the cause gone\n",
        action_name, state_name(after->state), static_cast<unsigned>(after->fault_bits));
    return 3;
  }
  std::printf("tclf-supervisor: %s accepted, controller in %s\n", action_name,
              state_name(after->state));
  return 0;
}
