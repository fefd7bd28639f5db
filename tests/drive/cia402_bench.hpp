#pragma once
// The cia402 profile and two scripted fake nodes (cia402_fake_node.hpp) in lock-step on a
// simulated clock, like the loop: write, the nodes answer, heartbeats, poll, 10 ms pass. No heap
// after construction.
#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "cia402_fake_node.hpp"
#include "tclf/firmware/drive/cia402_profile.hpp"

namespace tclf::firmware::drive::test {

// The profile, the two fake nodes and a simulated time; lock-step like the loop: write, the
// nodes answer, poll, 10 ms pass.
class Bench {
 public:
  explicit Bench(const FirmwareConfig& cfg)
      : config(cfg), profile(Cia402Profile::params_from(cfg)) {
    nodes[0].id = static_cast<std::uint8_t>(config.drive.left_node_id);
    nodes[1].id = static_cast<std::uint8_t>(config.drive.right_node_id);
  }

  // One cycle of the write stage (drive_lifecycle, write_cycle); returns its frames as text.
  std::vector<std::string> write(const DriveSetpoint& sp = {}) {
    write_frames(sp);
    return sent();
  }
  // The frames of the last write.
  std::vector<std::string> sent() const {
    std::vector<std::string> out;
    for (std::size_t i = 0; i < sink.count; ++i) out.push_back(text(sink.frames[i]));
    return out;
  }
  void write_frames(const DriveSetpoint& sp) {
    sink.count = 0;
    // As the loop: the read stage configures, the write stage drives the lifecycle and writes.
    configure_if_unconfigured(profile, now);
    drive_lifecycle(profile, sp, now);
    profile.write_cycle(sp.wheel_radps, now, sink);
  }
  bool rx(std::string_view frame) { return profile.on_frame(parse(frame), now); }
  bool rx(const hal::CanFrame& frame) { return profile.on_frame(frame, now); }

  // The nodes react to this cycle's frames (no heap: used by the allocation test).
  void nodes_react() {
    bool sync = false;
    for (std::size_t i = 0; i < sink.count; ++i) {
      const hal::CanFrame& f = sink.frames[i];
      for (FakeNode& node : nodes) {
        hal::CanFrame resp;
        if (node.answer(f, resp)) rx(resp);
        if (f.id == 0x200U + node.id) node.on_rpdo(f);
        if (f.id == 0x000 && f.data[0] == 0x82 && f.data[1] == node.id) {
          hal::CanFrame boot;  // boot-up 0x700+id, 00
          boot.id = 0x700U + node.id;
          boot.dlc = 1;
          rx(boot);
        }
      }
      sync = sync || (f.id == 0x080 && f.dlc == 0);
    }
    if (sync && started) {
      for (FakeNode& node : nodes) {
        node.position += node.velocity_per_sync;
        if (node.drop_next_tpdo) {
          node.drop_next_tpdo = false;
          continue;
        }
        rx(node.tpdo());
      }
    }
  }

  // One lock-step cycle: write, the nodes answer, heartbeats, poll, 10 ms pass.
  DriveInputs cycle(const DriveSetpoint& sp = {}) {
    write_frames(sp);
    nodes_react();
    if (now % (100 * kMs) == 0) {
      for (FakeNode& node : nodes) {
        if (!node.heartbeat) continue;
        hal::CanFrame hb;
        hb.id = 0x700U + node.id;
        hb.dlc = 1;
        hb.data[0] = 0x05;  // operational
        rx(hb);
      }
    }
    const DriveInputs in = profile.poll(now);
    now += 10 * kMs;
    return in;
  }

  // Boot and configure both nodes, then NMT start: the profile is running (idle, shutdown).
  void bring_up() {
    for (int i = 0; i < 200 && !(profile.phase(kLeft) == Cia402Profile::NodePhase::operational &&
                                 profile.phase(kRight) == Cia402Profile::NodePhase::operational);
         ++i) {
      cycle();
    }
    started = true;
    cycle();  // NMT start + first SYNC
  }

  // Walk both drives to operation enabled.
  DriveInputs enable() {
    DriveSetpoint sp;
    sp.enable = true;
    DriveInputs in;
    for (int i = 0; i < 10 && !in.ready; ++i) in = cycle(sp);
    return in;
  }

  FirmwareConfig config;
  Cia402Profile profile;
  Recorder sink;
  std::array<FakeNode, 2> nodes{};
  hal::TimeNs now = 0;
  bool started = false;
};

}  // namespace tclf::firmware::drive::test
