#pragma once
// The cia402 drive profile: two CANopen CiA 402 servo drives (left and right wheel); the firmware
// is the NMT master, the SDO client, the SYNC producer and a heartbeat producer (CiA 301 v4.2,
// CiA 402 / IEC 61800-7-201). Members as in drive_profile.hpp.
//
// It composes one object per CANopen service, each with its own state and step:
//   canopen::HeartbeatProducer  the firmware's heartbeat (master_node_id): boot-up, then 05
//   canopen::HeartbeatConsumer  per node: its heartbeat, NMT state, boot-up, timeout
//   canopen::EmcyConsumer       per node: its EMCY
//   cia402::ConfigSequencer     per node: the SDO configuration (cia402_config_table.hpp)
//   cia402::PowerStateMachine   per node: statusword -> state, controlword, transition timeouts
//   cia402 PDO codec            RPDO1 / TPDO1, position unwrapping, SYNC pairing
// and the lifecycle (drive_profile.hpp), each step bounded work in write_cycle():
//   configure: for each node
//     1. Boot: the firmware's boot-up (0x700 + master_node_id, 00), then NMT reset communication
//        (000#82 id), which makes the node send its boot-up (0x700+id, 00) and restores its
//        communication defaults; a boot-up or any heartbeat counts. None within
//        drive.boot_timeout_ms: DriveFault::boot_timeout.
//     2. Configuration (pre-operational): the table's rows by expedited SDO (drive.sdo_timeout_ms,
//        drive.sdo_retries), including the drive-side monitoring of the firmware (0x6007 quick
//        stop, 0x1016 consumer of its heartbeat, 0x1400:05 RPDO1 deadline; times in
//        cia402_monitoring.hpp) and the chair's limits (0x6080, 0x607F, 0x6085). A refusal is a
//        drive fault and the node is not enabled (see cia402_config_table.hpp for the
//        exceptions).
//     3. NMT start (000#01 id): inactive once both nodes are started. From then on RPDO1 every
//        write_cycle() and a SYNC (080#) every drive.sync_period_ms (0: every write_cycle(),
//        i.e. the loop period).
//   activate: the controlword walk (kEnableWalk: 0x06, 0x07, 0x0F per the statusword) within
//     the transition timeouts; active once both nodes report operation enabled. Target velocity
//     is non-zero only while active.
//   deactivate: shutdown 0x06 (transition 8 from operation enabled, reaction per 0x605B),
//     target velocity 0; deactivating until no node reports operation enabled.
//   error: the loop's quick stop or a latched profile fault: quick stop 0x02 (reaction per
//     0x605A), target velocity 0. Fault reset: 0x80 (rising edge of bit 7) held until the drive
//     leaves FAULT (at most shutdown_timeout_ms), then the walk if asked; a node that rebooted,
//     lost its heartbeat, never booted or failed its configuration is configured again from 1.
// Supervision: heartbeat consumer (drive.heartbeat_timeout_ms, armed once 0x1017 is written),
// EMCY with a non-zero code, the statusword fault bit, leaving operation enabled while enabled,
// a heartbeat reporting a state other than operational after it was operational, and a boot-up
// mid-run. A fault latches (the first cause wins, with its node and code; the message is
// formatted only when fault_message() is asked) until setpoint.fault_reset; a node that
// rebooted, lost its heartbeat, never booted or failed its configuration is then re-initialised
// from step 1.
// Streams: position.fresh = every node's TPDO1 younger than max(timeouts.odometry_ms, 2 SYNC
// periods); status.fresh = also its heartbeat younger than heartbeat_timeout_ms and its TPDO1
// younger than max(timeouts.drive_status_ms, 2 SYNC periods); both false until the nodes run.
// moving = a wheel moved more than 1 increment over the last SYNC period.
//
// The config must have passed validate() (validate below: node IDs, COB-ID ranges and
// collisions).
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <expected>
#include <span>
#include <string_view>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/drive/canopen.hpp"
#include "tclf/firmware/drive/cia402_config_sequencer.hpp"
#include "tclf/firmware/drive/cia402_config_table.hpp"
#include "tclf/firmware/drive/cia402_fault.hpp"
#include "tclf/firmware/drive/cia402_monitoring.hpp"
#include "tclf/firmware/drive/cia402_pdo_codec.hpp"
#include "tclf/firmware/drive/cia402_power_state_machine.hpp"
#include "tclf/firmware/drive/cia402_units.hpp"
#include "tclf/firmware/drive/emcy_consumer.hpp"
#include "tclf/firmware/drive/heartbeat_consumer.hpp"
#include "tclf/firmware/drive/heartbeat_producer.hpp"
#include "tclf/firmware/drive/sdo_client.hpp"
#include "tclf/firmware/drive_profile.hpp"

namespace tclf::firmware::drive {

// What the CiA 402 profile reads from the config, taken once at start-up (params_from).
struct Cia402Params {
  std::array<std::int32_t, kWheelCount> node_ids{};  // [drive] left_node_id, right_node_id
  std::array<std::int32_t, kWheelCount> signs{};     // [drive] left_sign, right_sign
  cia402::UnitParams units;  // [drive] gear_ratio, encoder_increments_per_rev, velocity_unit
  std::int32_t boot_timeout_ms = 0;       // [drive]: a boot-up or heartbeat (0x700 + id)
  std::int32_t sdo_timeout_ms = 0;        // [drive]: per expedited SDO request (0x600 + id)
  std::int32_t sdo_retries = 0;           // [drive]: then a drive fault
  std::int32_t heartbeat_timeout_ms = 0;  // [drive]: each node's heartbeat (its 0x1017)
  // [drive]: the controlword (0x6040) walk, one timeout per transition.
  std::int32_t shutdown_timeout_ms = 0;          // 0x06: -> ready to switch on
  std::int32_t switch_on_timeout_ms = 0;         // 0x07: -> switched on
  std::int32_t enable_operation_timeout_ms = 0;  // 0x0F: -> operation enabled
  // [drive] cia402_monitoring: whether a refused 0x1016:01 / 0x6007 / 0x1400:05 is a fault.
  Cia402Monitoring monitoring = Cia402Monitoring::required;
  // The SDO configuration (cia402::config_values): mode, master_node_id, PDO COB-ID bases, the
  // loop and SYNC periods T and S.
  cia402::ConfigValues values;
  std::int32_t odometry_timeout_ms = 0;      // [timeouts]: TPDO (position) stream
  std::int32_t drive_status_timeout_ms = 0;  // [timeouts]: statusword stream
};

class Cia402Profile {
 public:
  // Where a node is in its life cycle.
  enum class NodePhase : std::uint8_t {
    reset_due,    // NMT reset communication goes out with the next write_cycle()
    wait_boot,    // waiting for its boot-up or a heartbeat
    configuring,  // SDO configuration step config_step()
    operational,  // NMT start sent; PDOs and the controlword walk
    lost,         // failed (boot, SDO, heartbeat, reboot): re-initialised after fault_reset
  };
  static const char* to_string(NodePhase phase);

  using Emergency = canopen::EmcyConsumer::Emergency;

  // How well a node watches the firmware (the configuration's outcomes of 0x1016:01, 0x6007 and
  // 0x1400:05; written and read back = verified).
  struct Monitoring {
    cia402::StepOutcome heartbeat_consumer = cia402::StepOutcome::pending;
    cia402::StepOutcome abort_connection = cia402::StepOutcome::pending;
    cia402::StepOutcome rpdo_deadline = cia402::StepOutcome::pending;
  };

  struct Stats {
    std::uint32_t sdo_retries = 0;
    std::uint32_t stale_sdo_responses = 0;
    std::uint32_t bad_frames = 0;  // PDO / heartbeat / EMCY frames too short to decode
    std::uint32_t emcy_received = 0;
    std::uint32_t syncs_sent = 0;
    std::uint32_t reinitialisations = 0;
  };

  static constexpr std::size_t kMaxConfigSteps = cia402::kMaxConfigSteps;

  using Params = Cia402Params;
  // [drive] for two CiA 402 nodes: wheel signs +1 or -1; node IDs 1..127 and different; the
  // heartbeat and SYNC periods against the loop; the PDO COB-IDs inside 0x181..0x57F and apart;
  // a master_node_id of its own (or 0, only with allow_unmonitored); a SYNC period that fits
  // 0x60C2:01 in cyclic_sync_velocity.
  [[nodiscard]] static std::expected<void, tclf::Error> validate(const FirmwareConfig& config);
  [[nodiscard]] static Params params_from(const FirmwareConfig& config);
  explicit Cia402Profile(const Params& params);

  // The seam (drive_profile.hpp).
  [[nodiscard]] LifecycleState state() const;
  void on_configure(hal::TimeNs now_ns);
  void on_activate(hal::TimeNs now_ns);
  void on_deactivate(hal::TimeNs now_ns);
  void on_error(hal::TimeNs now_ns, bool estop);
  void on_fault_reset(hal::TimeNs now_ns);  // clear the fault, configure lost nodes again
  bool on_frame(const hal::CanFrame& frame, hal::TimeNs now_ns);
  DriveInputs poll(hal::TimeNs now_ns);
  [[nodiscard]] std::array<double, kWheelCount> as_applied(
      const std::array<double, kWheelCount>& radps) const;
  void write_cycle(const std::array<double, kWheelCount>& radps, hal::TimeNs now_ns,
                   FrameSink& out);
  std::size_t receive_ids(std::span<std::uint32_t> out) const;
  [[nodiscard]] const RxCounters& rx_counters() const { return kNoRxCounters; }  // no E2E
  void print_notes(std::FILE* /*out*/) const {}  // a fault says it all (fault_message)
  // The SYNC period S (drive.sync_period_ms, 0: the loop period T; the shortest interval
  // between two SYNCs if S is no multiple of T): each SYNC samples 0x6064 and sends TPDO1
  // (transmission type 1).
  [[nodiscard]] hal::TimeNs position_sample_period_ns() const { return sync_sample_ns_; }
  // One increment of 0x6064 at the wheel.
  [[nodiscard]] double position_resolution_rad() const { return units_.wheel_rad_per_increment(); }
  // See "Streams" above; no E2E, so nothing trips.
  [[nodiscard]] const DriveStreamHealth& stream_health() const { return streams_; }

  // For the log, the status page and tests.
  [[nodiscard]] DriveFault fault() const { return fault_.fault; }
  [[nodiscard]] std::uint32_t fault_code() const { return fault_.code; }
  [[nodiscard]] const cia402::FaultRecord& fault_record() const { return fault_; }
  // What went wrong and what to check, e.g. "node 1: SDO write 0x6060:00 (modes of operation) =
  // 3 aborted with 0x06090030 (value range of parameter exceeded): ...". Empty while there is no
  // fault. Formats the message (snprintf): call it from the log or the status page, not from
  // the loop's cycle; the view is valid until the next call.
  [[nodiscard]] std::string_view fault_message() const;
  [[nodiscard]] NodePhase phase(std::size_t wheel) const { return nodes_[wheel].phase; }
  [[nodiscard]] std::size_t config_step(std::size_t wheel) const {
    return nodes_[wheel].config.step();
  }
  [[nodiscard]] std::size_t config_step_count() const { return nodes_[kLeft].config.step_count(); }
  [[nodiscard]] const cia402::ConfigSequencer& configuration(std::size_t wheel) const {
    return nodes_[wheel].config;
  }
  [[nodiscard]] Monitoring monitoring(std::size_t wheel) const;
  [[nodiscard]] cia402::PowerState power_state(std::size_t wheel) const {
    return nodes_[wheel].power.state();
  }
  [[nodiscard]] const Emergency& last_emergency(std::size_t wheel) const {
    return nodes_[wheel].emcy.last();
  }
  [[nodiscard]] const canopen::HeartbeatProducer& heartbeat_producer() const { return producer_; }
  [[nodiscard]] const Stats& stats() const { return stats_; }
  [[nodiscard]] const cia402::DriveUnits& units() const { return units_; }
  [[nodiscard]] const cia402::ConfigValues& config_values() const { return values_; }

 private:
  struct Node {
    std::uint8_t id = 0;
    std::int32_t sign = 1;
    NodePhase phase = NodePhase::reset_due;
    hal::TimeNs phase_since_ns = 0;
    bool nmt_start_due = false;
    canopen::HeartbeatConsumer heartbeat;
    canopen::EmcyConsumer emcy;
    cia402::ConfigSequencer config;
    cia402::PowerStateMachine power;
    cia402::PositionUnwrapper position;
    hal::TimeNs tpdo_ns = 0;
    bool tpdo_seen = false;
  };

  void raise(const cia402::FaultRecord& record, std::size_t wheel);
  void raise(DriveFault fault, cia402::FaultCause cause, std::size_t wheel, std::uint32_t code);
  void set_phase(std::size_t wheel, NodePhase phase, hal::TimeNs now_ns);
  // Read stage.
  void on_sdo_response(std::size_t wheel, const hal::CanFrame& frame, hal::TimeNs now_ns);
  void on_heartbeat(std::size_t wheel, const hal::CanFrame& frame, hal::TimeNs now_ns);
  void on_emergency(std::size_t wheel, const hal::CanFrame& frame, hal::TimeNs now_ns);
  void on_tpdo(std::size_t wheel, const hal::CanFrame& frame, hal::TimeNs now_ns);
  void on_config_event(std::size_t wheel, cia402::ConfigSequencer::Event event, hal::TimeNs now_ns);
  // Both stages.
  void supervise(hal::TimeNs now_ns);
  void supervise_power(std::size_t wheel, hal::TimeNs now_ns);
  // Write stage.
  void service_node(std::size_t wheel, hal::TimeNs now_ns, FrameSink& out);
  bool send_rpdos(const std::array<double, kWheelCount>& radps, hal::TimeNs now_ns, FrameSink& out);
  void send_sync(hal::TimeNs now_ns, FrameSink& out);
  [[nodiscard]] bool walking() const;
  [[nodiscard]] bool all_operation_enabled() const;
  void fill_streams(DriveInputs& in, hal::TimeNs now_ns);

  // Params' timeouts the supervision and the fault records read.
  std::int32_t boot_timeout_ms_;
  std::int32_t sdo_timeout_ms_;
  std::int32_t heartbeat_timeout_ms_;
  std::int32_t shutdown_timeout_ms_;
  cia402::DriveUnits units_;
  cia402::ConfigValues values_;
  std::array<Node, kWheelCount> nodes_{};
  canopen::HeartbeatProducer producer_;
  cia402::SyncPairing pairing_;
  hal::TimeNs sync_period_ns_;  // 0: every write_cycle()
  hal::TimeNs sync_sample_ns_;  // the shortest SYNC interval: S, or the multiple of T below it
  DriveStreamHealth streams_;
  // The lifecycle state the loop last asked for: unconfigured (not yet configured), inactive,
  // active or error; state() adds the nodes' facts.
  LifecycleState requested_ = LifecycleState::unconfigured;
  hal::TimeNs start_ns_ = 0;     // on_configure
  bool walk_start_due_ = false;  // on_activate: the walk's timeouts run from the next RPDO
  bool walk_commanded_ = false;  // the last write_cycle's RPDOs asked for the walk
  hal::TimeNs next_sync_ns_ = 0;
  cia402::FaultRecord fault_{};
  mutable std::array<char, 512> fault_text_{};
  std::uint32_t sdo_outside_configuration_ = 0;
  std::uint32_t bad_frames_ = 0;
  Stats stats_;  // updated by poll()
};

static_assert(DriveProfile<Cia402Profile>);

}  // namespace tclf::firmware::drive
