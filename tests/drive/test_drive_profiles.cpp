// The profile choice and the ID plan (profiles.hpp): every [drive] profile builds, and no drive
// may use a CAN ID of the controller's own messages (messages.hpp, "The ID plan"); and the facts
// each profile owns (position sample period and resolution, stream-health rules).
#include <gtest/gtest.h>

#include <array>
#include <concepts>
#include <numbers>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "tclf/firmware/drive/profiles.hpp"
#include "tclf/protocol/messages.hpp"

namespace tclf::firmware::drive {
namespace {

FirmwareConfig with_profile(DriveProfileType profile, int left, int right) {
  FirmwareConfig config;
  config.drive.profile = profile;
  config.drive.left_node_id = left;
  config.drive.right_node_id = right;
  return config;
}

TEST(DriveProfiles, EachProfileIsBuiltFromItsConfig) {
  const auto tclf = make_drive_profile(with_profile(DriveProfileType::tclf, 1, 2));
  ASSERT_TRUE(tclf.has_value());
  EXPECT_TRUE(std::holds_alternative<TclfProfile>(*tclf));
  const auto cia402 = make_drive_profile(with_profile(DriveProfileType::cia402, 1, 2));
  ASSERT_TRUE(cia402.has_value());
  EXPECT_TRUE(std::holds_alternative<Cia402Profile>(*cia402));
  const auto odrive = make_drive_profile(with_profile(DriveProfileType::odrive, 1, 2));
  ASSERT_TRUE(odrive.has_value());
  EXPECT_TRUE(std::holds_alternative<OdriveProfile>(*odrive));
}

// ---- each profile's [drive] rules (validate_profile: P::validate of the configured profile) ----

std::string refusal(const FirmwareConfig& config) {
  const auto valid = validate_profile(config);
  return valid ? std::string("accepted") : std::string(valid.error().message());
}

TEST(DriveProfileRules, TheDefaultsOfEveryProfileAreValid) {
  for (const DriveProfileType profile :
       {DriveProfileType::tclf, DriveProfileType::cia402, DriveProfileType::odrive}) {
    EXPECT_EQ(refusal(with_profile(profile, 1, 2)), "accepted") << to_string(profile);
  }
}

// The schema allows a sign of 0 (its range is -1..1); no profile runs a wheel with it.
TEST(DriveProfileRules, EveryProfileNeedsSignsOfPlusOrMinusOne) {
  for (const DriveProfileType profile :
       {DriveProfileType::tclf, DriveProfileType::cia402, DriveProfileType::odrive}) {
    FirmwareConfig config = with_profile(profile, 1, 2);
    config.drive.left_sign = 0;
    config.drive.right_sign = -1;
    EXPECT_EQ(refusal(config), "drive.left_sign = 0, drive.right_sign = -1: each must be +1 or -1")
        << to_string(profile);
  }
}

// The native profile has no node IDs: the same two are no conflict there.
TEST(DriveProfileRules, ServoDrivesNeedTwoNodeIdsInTheirProfilesRange) {
  EXPECT_EQ(refusal(with_profile(DriveProfileType::tclf, 3, 3)), "accepted");
  for (const DriveProfileType profile : {DriveProfileType::cia402, DriveProfileType::odrive}) {
    EXPECT_EQ(refusal(with_profile(profile, 3, 3)),
              "drive.left_node_id = drive.right_node_id = 3: the two drives need different node "
              "IDs")
        << to_string(profile);
  }
  // CiA 301 node IDs are 1..127 (0 is NMT's "all nodes"); CANSimple's are 6 bits.
  EXPECT_EQ(refusal(with_profile(DriveProfileType::cia402, 0, 2)),
            "drive node ID 0 is outside 1..127 for drive.profile = \"cia402\"");
  EXPECT_EQ(refusal(with_profile(DriveProfileType::odrive, 1, 64)),
            "drive node ID 64 is outside 0..63 for drive.profile = \"odrive\"");
  EXPECT_EQ(refusal(with_profile(DriveProfileType::odrive, 0, 63)), "accepted");
}

TEST(DriveProfileRules, ServoDrivesNeedAHeartbeatTimeoutOfTwoPeriodsAndNoFasterSync) {
  for (const DriveProfileType profile : {DriveProfileType::cia402, DriveProfileType::odrive}) {
    FirmwareConfig config = with_profile(profile, 1, 2);
    config.drive.heartbeat_timeout_ms = 150;  // < 2 x heartbeat_producer_ms = 100
    EXPECT_EQ(refusal(config),
              "drive.heartbeat_timeout_ms = 150 must be at least twice "
              "drive.heartbeat_producer_ms = 100 and loop.period_ms = 10")
        << to_string(profile);
    config.drive.heartbeat_timeout_ms = 200;
    config.drive.sync_period_ms = 5;
    EXPECT_EQ(refusal(config), "drive.sync_period_ms = 5 is shorter than loop.period_ms = 10")
        << to_string(profile);
  }
  FirmwareConfig native = with_profile(DriveProfileType::tclf, 1, 2);
  native.drive.heartbeat_timeout_ms = 2;
  EXPECT_EQ(refusal(native), "accepted") << "the native profile has no heartbeat";
}

// SupervisorCommand is 0x180: ODrive node 12 owns 0x180..0x19F (node << 5 | cmd).
TEST(DriveProfiles, AnOdriveNodeOverTheSupervisorsIdIsRefused) {
  const auto refused = check_id_plan(with_profile(DriveProfileType::odrive, 1, 12));
  ASSERT_FALSE(refused.has_value());
  const std::string message(refused.error().message());
  EXPECT_NE(message.find("0x180"), std::string::npos) << message;
  EXPECT_NE(message.find("SupervisorCommand"), std::string::npos) << message;
  EXPECT_NE(message.find("right_node_id = 12"), std::string::npos) << message;
}

// ReferenceStatus is 0x280: ODrive node 20 owns 0x280..0x29F.
TEST(DriveProfiles, AnOdriveNodeOverTheReferenceStatusIdIsRefused) {
  const auto refused = check_id_plan(with_profile(DriveProfileType::odrive, 20, 2));
  ASSERT_FALSE(refused.has_value());
  const std::string message(refused.error().message());
  EXPECT_NE(message.find("0x280"), std::string::npos) << message;
  EXPECT_NE(message.find("ReferenceStatus"), std::string::npos) << message;
}

// A PDO base moved so that RPDO1 of node 1 lands on ControllerStatus (0x200).
TEST(DriveProfiles, ACanopenPdoOverTheStatusIdIsRefused) {
  FirmwareConfig config = with_profile(DriveProfileType::cia402, 1, 2);
  config.drive.rpdo_cob_id_base = 0x1FF;
  const auto refused = check_id_plan(config);
  ASSERT_FALSE(refused.has_value());
  EXPECT_NE(refused.error().message().find("ControllerStatus"), std::string_view::npos);
}

// Every CiA 402 node ID gives a plan without collision (the shared messages sit on the node 0
// slots of the predefined connection set).
TEST(DriveProfiles, TheSharedIdsAreFreeForEveryCanopenNode) {
  for (int id = 1; id <= 126; ++id) {
    FirmwareConfig config = with_profile(DriveProfileType::cia402, id, id + 1);
    config.drive.master_node_id = id == 1 ? 127 : 1;  // an ID of its own
    EXPECT_TRUE(check_id_plan(config).has_value()) << "node " << id;
  }
}

// The firmware's heartbeat is 0x700 + master_node_id: on a drive's ID it would have two producers
// (and the drive would watch itself). 127 is the default, so a right drive at 127 collides.
TEST(DriveProfiles, AMasterHeartbeatOnADrivesIdIsRefused) {
  const FirmwareConfig config = with_profile(DriveProfileType::cia402, 1, 127);
  ASSERT_EQ(config.drive.master_node_id, 127);
  const auto refused = check_id_plan(config);
  ASSERT_FALSE(refused.has_value());
  const std::string message(refused.error().message());
  EXPECT_NE(message.find("drive.master_node_id = 127"), std::string::npos) << message;
  EXPECT_NE(message.find("0x77F"), std::string::npos) << message;
  FirmwareConfig moved = config;
  moved.drive.master_node_id = 126;
  EXPECT_TRUE(check_id_plan(moved).has_value());
}

// The bus's acceptance filters come from the profile's receive IDs: IDs that do not all fit the
// table are an error that says so, never a shorter list (the controller would miss frames).
TEST(DriveProfiles, ReceiveIdsThatDoNotFitAreAnErrorNotAShorterList) {
  const auto profile = make_drive_profile(with_profile(DriveProfileType::cia402, 1, 2));
  ASSERT_TRUE(profile.has_value());
  std::array<std::uint32_t, 8> all{};
  const auto n = receive_ids(*profile, all);
  ASSERT_TRUE(n.has_value()) << n.error().message();
  EXPECT_EQ(*n, 8U);  // EMCY, TPDO1, SDO response and heartbeat of two nodes
  EXPECT_EQ(all[1], 0x181U);
  std::array<std::uint32_t, 3> few{};
  const auto refused = receive_ids(*profile, few);
  ASSERT_FALSE(refused.has_value()) << "wrote " << *refused << " of 8 IDs";
  const std::string message(refused.error().message());
  EXPECT_NE(message.find("drive.profile = \"cia402\" receives 8 CAN IDs"), std::string::npos)
      << message;
  EXPECT_NE(message.find("room for 3"), std::string::npos) << message;
}

// ---- The facts each profile owns (drive_profile.hpp, DriveProfile) ------------------------------

constexpr hal::TimeNs kMs = 1'000'000;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

template <class Profile>
Profile built(const FirmwareConfig& config) {
  auto profile = make_drive_profile(config);
  EXPECT_TRUE(profile.has_value());
  EXPECT_TRUE(std::holds_alternative<Profile>(*profile));
  return std::get<Profile>(std::move(*profile));
}

// Native: the drive sends WheelOdometry every 10 ms (messages.hpp), whatever the loop period.
TEST(DriveProfileFacts, TclfSamplesAtTheWheelOdometryPeriod) {
  FirmwareConfig config = with_profile(DriveProfileType::tclf, 1, 2);
  config.loop.period_ms = 20;
  config.chair.encoder_ticks_per_rev = 1000;
  const auto tclf = built<TclfProfile>(config);
  const auto period_ms = protocol::message_info(protocol::MessageKind::wheel_odometry).period_ms;
  EXPECT_EQ(tclf.position_sample_period_ns(), static_cast<hal::TimeNs>(period_ms) * kMs);
  EXPECT_DOUBLE_EQ(tclf.position_resolution_rad(), kTwoPi / 1000.0);
}

// CiA 402: each SYNC samples 0x6064 (TPDO1 transmission type 1): the SYNC period it produces.
TEST(DriveProfileFacts, Cia402SamplesAtItsSyncPeriod) {
  FirmwareConfig config = with_profile(DriveProfileType::cia402, 1, 2);
  config.drive.encoder_increments_per_rev = 2048;
  config.drive.gear_ratio = 32.0;
  EXPECT_EQ(built<Cia402Profile>(config).position_sample_period_ns(), config.loop.period_ms * kMs)
      << "sync_period_ms = 0: a SYNC every loop period";
  config.drive.sync_period_ms = 50;
  const auto cia402 = built<Cia402Profile>(config);
  EXPECT_EQ(cia402.position_sample_period_ns(), 50 * kMs);
  EXPECT_DOUBLE_EQ(cia402.position_resolution_rad(), kTwoPi / (2048.0 * 32.0));
  // A TPDO is stale after the odometry timeout, never sooner than two SYNC periods.
  EXPECT_EQ(cia402.stream_health().position.timeout_ns, 100 * kMs);
  EXPECT_EQ(cia402.stream_health().status.timeout_ns, config.timeouts.drive_status_ms * kMs);
  EXPECT_FALSE(cia402.stream_health().position.e2e);
  EXPECT_EQ(cia402.stream_health().position.bad_in_row, 0) << "nothing trips without E2E";
  EXPECT_EQ(cia402.rx_counters().frames, 0U);
}

// ODrive: the Get_Encoder_Estimates rate the axes are set up with (tclf-odrive-setup): the loop
// period, but at least three estimates per odometry timeout.
TEST(DriveProfileFacts, OdriveSamplesAtItsEncoderEstimateRate) {
  FirmwareConfig config = with_profile(DriveProfileType::odrive, 1, 2);
  config.drive.gear_ratio = 8.0;
  EXPECT_EQ(built<OdriveProfile>(config).position_sample_period_ns(), config.loop.period_ms * kMs);
  config.loop.period_ms = 20;
  config.timeouts.odometry_ms = 45;
  const auto odrive = built<OdriveProfile>(config);
  EXPECT_EQ(odrive.position_sample_period_ns(), 15 * kMs);
  EXPECT_DOUBLE_EQ(odrive.position_resolution_rad(), kTwoPi * 1e-4 / 8.0);
  EXPECT_EQ(odrive.stream_health().position.timeout_ns, 45 * kMs);
  EXPECT_EQ(odrive.stream_health().status.timeout_ns, config.drive.heartbeat_timeout_ms * kMs);
  EXPECT_EQ(odrive.stream_health().status.bad_in_row, config.safety.e2e_max_bad_in_row);
}

// A profile owns its parameters (drive_profile.hpp): it is made from P::Params alone, never from
// the whole config, and it runs on what params_from took, not on the config's keys.
static_assert(!std::constructible_from<TclfProfile, const FirmwareConfig&>);
static_assert(!std::constructible_from<Cia402Profile, const FirmwareConfig&>);
static_assert(!std::constructible_from<OdriveProfile, const FirmwareConfig&>);

TEST(DriveProfileFacts, EachProfileRunsOnItsOwnParams) {
  TclfProfileParams tclf = TclfProfile::params_from(with_profile(DriveProfileType::tclf, 1, 2));
  tclf.encoder_ticks_per_rev = 500;
  EXPECT_DOUBLE_EQ(TclfProfile(tclf).position_resolution_rad(), kTwoPi / 500.0);

  FirmwareConfig config = with_profile(DriveProfileType::cia402, 1, 2);
  config.drive.sync_period_ms = 50;
  Cia402Params cia402 = Cia402Profile::params_from(config);
  EXPECT_EQ(Cia402Profile(cia402).position_sample_period_ns(), 50 * kMs);
  cia402.odometry_timeout_ms = 400;
  EXPECT_EQ(Cia402Profile(cia402).stream_health().position.timeout_ns, 400 * kMs);
  // T is the monitoring's (one fact): a SYNC of S = 25 ms on writes every T is sampled at the
  // shortest multiple of T it takes, 20 ms at T = 10 ms, 25 ms at T = 5 ms.
  config.loop.period_ms = 10;
  config.drive.sync_period_ms = 25;
  cia402 = Cia402Profile::params_from(config);
  EXPECT_EQ(Cia402Profile(cia402).position_sample_period_ns(), 20 * kMs);
  cia402.values.monitoring.loop_period_ms = 5;
  EXPECT_EQ(Cia402Profile(cia402).position_sample_period_ns(), 25 * kMs);

  // The ODrive bad-frame rule is the profile's parameter, taken from [safety] once.
  OdriveParams odrive = OdriveProfile::params_from(with_profile(DriveProfileType::odrive, 1, 2));
  odrive.streams.status.bad_in_row = 7;
  odrive.encoder_rate_ms = 5;
  const OdriveProfile made(odrive);
  EXPECT_EQ(made.stream_health().status.bad_in_row, 7);
  EXPECT_EQ(made.position_sample_period_ns(), 5 * kMs);
  // Set_Limits sends the velocity limit the enable check reads back (one fact): without one the
  // profile refuses to configure.
  odrive.check_limits.vel_limit_turns_per_s = 0.0F;
  OdriveProfile unlimited(odrive);
  unlimited.on_configure(0);
  EXPECT_EQ(unlimited.state(), LifecycleState::unconfigured);
}

// Native streams: the [safety] E2E rules, with the [timeouts] of each stream.
TEST(DriveProfileFacts, TclfStreamsUseTheSafetyE2ERules) {
  FirmwareConfig config = with_profile(DriveProfileType::tclf, 1, 2);
  config.safety.e2e_max_bad_in_row = 4;
  config.safety.e2e_window_bad = 6;
  config.safety.e2e_window_frames = 30;
  const auto tclf = built<TclfProfile>(config);
  const StreamHealthRules& position = tclf.stream_health().position;
  EXPECT_TRUE(position.e2e);
  EXPECT_EQ(position.timeout_ns, config.timeouts.odometry_ms * kMs);
  EXPECT_EQ(position.bad_in_row, 4);
  EXPECT_EQ(position.window_bad, 6);
  EXPECT_EQ(position.window_frames, 30);
  EXPECT_EQ(tclf.stream_health().status.timeout_ns, config.timeouts.drive_status_ms * kMs);
}

// ---- the lifecycle (drive_profile.hpp) --------------------------------------------------------

// A profile whose state the test sets, recording which transitions drive_lifecycle asks for.
struct ScriptedProfile {
  LifecycleState now = LifecycleState::unconfigured;
  std::string calls;
  bool estop = false;
  [[nodiscard]] LifecycleState state() const { return now; }
  void on_configure(hal::TimeNs /*t*/) {
    calls += "C";
    now = LifecycleState::configuring;
  }
  void on_activate(hal::TimeNs /*t*/) {
    calls += "A";
    now = LifecycleState::activating;
  }
  void on_deactivate(hal::TimeNs /*t*/) {
    calls += "D";
    now = LifecycleState::inactive;
  }
  void on_error(hal::TimeNs /*t*/, bool e) {
    calls += "E";
    estop = e;
    now = LifecycleState::error;
  }
  void on_fault_reset(hal::TimeNs /*t*/) { calls += "R"; }
};

// Enable held from the first cycle: nothing before the configuration (the read stage's
// configure_if_unconfigured, once), activate only once inactive (never from configuring), quick
// stop every cycle it is asked, and a released stop goes through inactive.
TEST(DriveLifecycle, TheSetpointAsksOnlyTransitionsFromTheStateTheyLeave) {
  ScriptedProfile p;
  DriveSetpoint enable;
  enable.enable = true;
  DriveSetpoint any;
  any.quick_stop = true;
  any.fault_reset = true;
  drive_lifecycle(p, any, 0);
  EXPECT_EQ(p.calls, "") << "no transition before the configuration";
  configure_if_unconfigured(p, 0);
  configure_if_unconfigured(p, 0);
  drive_lifecycle(p, enable, 0);
  drive_lifecycle(p, enable, 1);
  EXPECT_EQ(p.calls, "C") << "no activate while configuring";
  p.now = LifecycleState::inactive;  // the configuration finished
  drive_lifecycle(p, enable, 2);
  EXPECT_EQ(p.calls, "CA");
  p.now = LifecycleState::active;
  drive_lifecycle(p, enable, 3);
  EXPECT_EQ(p.calls, "CA") << "active and asked for active: nothing";
  DriveSetpoint stop;
  stop.quick_stop = true;
  stop.estop = true;
  drive_lifecycle(p, stop, 4);
  drive_lifecycle(p, stop, 5);
  EXPECT_EQ(p.calls, "CAEE");
  EXPECT_TRUE(p.estop);
  DriveSetpoint reset;
  reset.fault_reset = true;
  drive_lifecycle(p, reset, 6);
  EXPECT_EQ(p.calls, "CAEERD") << "fault reset, then the stop released: inactive";
  drive_lifecycle(p, {}, 7);
  EXPECT_EQ(p.calls, "CAEERD") << "inactive and asked for inactive: nothing";
  p.now = LifecycleState::error;  // a fault of the profile's own while enable is held
  drive_lifecycle(p, enable, 8);
  EXPECT_EQ(p.calls, "CAEERDDA") << "out of error through inactive, then activate";
}

TEST(DriveLifecycle, EdgesAreThoseOfTheRos2ControlLifecycle) {
  using S = LifecycleState;
  EXPECT_TRUE(lifecycle_edge_allowed(S::unconfigured, S::configuring));
  EXPECT_TRUE(lifecycle_edge_allowed(S::configuring, S::inactive));
  EXPECT_TRUE(lifecycle_edge_allowed(S::inactive, S::activating));
  EXPECT_TRUE(lifecycle_edge_allowed(S::activating, S::active));
  EXPECT_TRUE(lifecycle_edge_allowed(S::active, S::deactivating));
  EXPECT_TRUE(lifecycle_edge_allowed(S::deactivating, S::inactive));
  EXPECT_TRUE(lifecycle_edge_allowed(S::active, S::error));
  EXPECT_TRUE(lifecycle_edge_allowed(S::error, S::configuring));
  EXPECT_FALSE(lifecycle_edge_allowed(S::unconfigured, S::active));
  EXPECT_FALSE(lifecycle_edge_allowed(S::configuring, S::activating)) << "inactive skipped";
  EXPECT_FALSE(lifecycle_edge_allowed(S::inactive, S::deactivating));
  EXPECT_FALSE(lifecycle_edge_allowed(S::error, S::active)) << "a stop released to motion";
  EXPECT_FALSE(lifecycle_edge_allowed(S::unconfigured, S::error));
}

struct FrameLog final : FrameSink {
  std::vector<hal::CanFrame> frames;
  bool send(const hal::CanFrame& frame) override {
    frames.push_back(frame);
    return true;
  }
};

// The native drive: activate and deactivate finish within the write that asks for them; the
// DriveCommand carries enable and the setpoint only while active.
TEST(DriveLifecycle, TclfFollowsOnlyWhileActive) {
  auto p = built<TclfProfile>(with_profile(DriveProfileType::tclf, 1, 2));
  FrameLog log;
  const std::array<double, kWheelCount> radps{1.0, -1.0};
  EXPECT_EQ(p.state(), LifecycleState::unconfigured);
  p.write_cycle(radps, 0, log);
  EXPECT_TRUE(log.frames.empty());
  const auto command = [&log](std::size_t i) {
    const auto decoded = protocol::decode_drive_command(log.frames.at(i));
    EXPECT_TRUE(decoded.has_value());
    return decoded->msg;
  };
  p.on_configure(0);
  EXPECT_EQ(p.state(), LifecycleState::inactive);
  EXPECT_TRUE(p.poll(0).ready) << "activation is immediate";
  p.write_cycle(radps, 0, log);
  EXPECT_FALSE(command(0).enable);
  EXPECT_EQ(command(0).left_wheel_radps, 0.0);
  p.on_activate(0);
  EXPECT_EQ(p.state(), LifecycleState::active);
  p.write_cycle(radps, 0, log);
  EXPECT_TRUE(command(1).enable);
  EXPECT_NEAR(command(1).left_wheel_radps, 1.0, 1e-3);
  p.on_error(0, true);
  EXPECT_FALSE(p.poll(0).ready);
  p.write_cycle(radps, 0, log);
  EXPECT_FALSE(command(2).enable) << "error: neutral";
  EXPECT_EQ(command(2).right_wheel_radps, 0.0);
  p.on_deactivate(0);
  EXPECT_EQ(p.state(), LifecycleState::inactive);
}

}  // namespace
}  // namespace tclf::firmware::drive
