// The firmware's ODrive CANSimple profile against golden frames computed by hand from ODrive's
// CANSimple documentation / DBC (odrive-cansimple 0.5.6 and 0.6.x), written in cansend notation
// (ID#DATA, hex). Derivations:
//   11-bit ID = node_id << 5 | cmd_id. Node 1: 1 << 5 = 0x020; node 2: 2 << 5 = 0x040.
//     Heartbeat 0x01 -> 0x021 / 0x041; Estop 0x02 -> 0x022; Set_Axis_State 0x07 -> 0x027 / 0x047;
//     Get_Encoder_Estimates 0x09 -> 0x029 / 0x049; Set_Controller_Mode 0x0B -> 0x02B / 0x04B;
//     Set_Input_Vel 0x0D -> 0x02D / 0x04D; Clear_Errors 0x18 -> 0x038 / 0x058.
//   Little-endian payloads; IEEE-754 binary32 floats:
//     2.0f = sign 0, exponent 128 (0x80), mantissa 0 -> 0x40000000 -> bytes 00 00 00 40;
//     1.5f = 0x3FC00000 -> 00 00 C0 3F; -0.25f = 0xBE800000 -> 00 00 80 BE;
//     -2.0f = 0xC0000000 -> 00 00 00 C0; NaN 0x7FC00000 -> 00 00 C0 7F.
//   Set_Axis_State CLOSED_LOOP_CONTROL (8): u32 8 -> 08 00 00 00; IDLE (1) -> 01 00 00 00.
//   Set_Controller_Mode VELOCITY_CONTROL (2), PASSTHROUGH (1): 02 00 00 00 01 00 00 00;
//     VEL_RAMP (2): 02 00 00 00 02 00 00 00.
//   Clear_Errors: 0.5 no payload; 0.6 one byte Identify = 0.
//   Heartbeat 0.6: Axis_Error u32 (bits 0..31), Axis_State u8 (32..39), Procedure_Result u8
//     (40..47), Trajectory_Done_Flag (bit 48). Heartbeat 0.5: Axis_Error u32, Axis_State u8,
//     Motor_Error_Flag (byte 5), Encoder_Error_Flag (byte 6), Controller_Error_Flag (bit 56),
//     Trajectory_Done_Flag (bit 63).
//   Watchdog expiry: 0.5 Axis.Error WATCHDOG_TIMER_EXPIRED = bit 11 = 0x800 -> 00 08 00 00;
//     0.6 ODriveError WATCHDOG_TIMER_EXPIRED = bit 24 = 0x01000000 -> 00 00 00 01.
//   Set_Limits 0x0F -> 0x02F / 0x04F: f32 vel_limit [turn/s], f32 current limit [A]. Default
//     config: wheel_speed_radps 12.6 at gear 1 = 12.6 / 2 pi = 2.00535... turn/s -> float32
//     0x400057B1 -> B1 57 00 40 (python3: struct.pack('<f', 12.6 / (2 * math.pi))); gear 10:
//     20.0535... -> 0x41A06D9D -> 9D 6D A0 41; 10 A = 0x41200000 -> 00 00 20 41; 25 A -> 00 00
//     C8 41.
//   0.6 only. Get_Version 0x00 -> 0x020 / 0x040, requested as an RTR frame ("020#R"); reply
//     Protocol_Version, Hw major/minor/variant, Fw major/minor/revision, unreleased, one byte
//     each: hardware 6.2.0, firmware 0.6.10 (the defaults' flat_endpoints.json) ->
//     02 06 02 00 00 06 0A 00 (protocol byte not checked); 0.6.11 -> ... 00 06 0B 00.
//   RxSdo 0x04 -> 0x024 / 0x044: Opcode u8 (0 = read), Endpoint_ID u16, Reserved u8, Value (0).
//     Default endpoints (flat_endpoints.json, fw 0.6.10): axis0.config.enable_watchdog 201 =
//     0x00C9 -> 00 C9 00 00; axis0.config.watchdog_timeout 200 = 0x00C8; axis0.controller.config.
//     enable_vel_limit 377 = 0x0179 -> 00 79 01 00; axis0.controller.config.vel_limit 388 =
//     0x0184 -> 00 84 01 00.
//   TxSdo 0x05 -> 0x025 / 0x045: Reserved0 u8, Endpoint_ID u16, Reserved1 u8, Value: bool True
//     -> 01 00 00 00; watchdog_timeout 0.07 s = 0x3D8F5C29 -> 29 5C 8F 3D, 0.2 s -> CD CC 4C 3E,
//     0.02 s -> 0A D7 A3 3C, 0.019 s -> E3 A5 9B 3C; vel_limit 2.0 -> 00 00 00 40.
//     The watchdog bounds at loop.period_ms = 10: 5 * 10 + J = 70 ms (J = 20 ms, the derived
//     jitter margin) and 2 * 10 = 20 ms.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "tclf/firmware/drive/odrive_profile.hpp"

namespace tclf::firmware::drive {
namespace {

using hal::CanFrame;
using hal::TimeNs;

constexpr TimeNs kMs = 1'000'000;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::string cansend(const CanFrame& f) {
  char buf[40];
  int n = std::snprintf(buf, sizeof buf, "%03X#", static_cast<unsigned>(f.id));
  if (f.rtr) return std::string(buf) + "R";
  for (std::size_t i = 0; i < f.dlc; ++i) {
    n += std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), "%02X",
                       static_cast<unsigned>(f.data[i]));
  }
  return buf;
}

// "021#0000000108000100" -> the frame (what cansend would put on the bus).
CanFrame frame(const std::string& text) {
  CanFrame f;
  const std::size_t hash = text.find('#');
  f.id = static_cast<std::uint32_t>(std::stoul(text.substr(0, hash), nullptr, 16));
  const std::string data = text.substr(hash + 1);
  f.dlc = static_cast<std::uint8_t>(data.size() / 2);
  for (std::size_t i = 0; i < f.dlc; ++i) {
    f.data[i] = static_cast<std::uint8_t>(std::stoul(data.substr(2 * i, 2), nullptr, 16));
  }
  return f;
}

std::string hex_u32(std::uint32_t v) {
  char buf[9];
  std::snprintf(buf, sizeof buf, "%02X%02X%02X%02X", v & 0xFFU, (v >> 8) & 0xFFU, (v >> 16) & 0xFFU,
                v >> 24);
  return buf;
}

// Heartbeat as an axis on either firmware sends it with no flags (bytes 5..7 zero).
CanFrame heartbeat(std::uint32_t node, std::uint32_t axis_error, std::uint8_t state) {
  char id[8];
  std::snprintf(id, sizeof id, "%03X#", (node << 5) | 0x01U);
  char st[3];
  std::snprintf(st, sizeof st, "%02X", static_cast<unsigned>(state));
  return frame(std::string(id) + hex_u32(axis_error) + st + "000000");
}

CanFrame estimates(std::uint32_t node, float pos_turns, float vel_turns_per_s) {
  char id[8];
  std::snprintf(id, sizeof id, "%03X#", (node << 5) | 0x09U);
  return frame(std::string(id) + hex_u32(std::bit_cast<std::uint32_t>(pos_turns)) +
               hex_u32(std::bit_cast<std::uint32_t>(vel_turns_per_s)));
}

float input_vel(const CanFrame& f) {
  return std::bit_cast<float>(static_cast<std::uint32_t>(f.data[0]) | f.data[1] << 8 |
                              f.data[2] << 16 | static_cast<std::uint32_t>(f.data[3]) << 24);
}

struct Recorder final : FrameSink {
  std::vector<CanFrame> frames;
  bool send(const CanFrame& f) override {
    frames.push_back(f);
    return true;
  }
  std::vector<std::string> take() {
    std::vector<std::string> s;
    for (const CanFrame& f : frames) s.push_back(cansend(f));
    frames.clear();
    return s;
  }
};

FirmwareConfig odrive_config(OdriveFirmware firmware) {
  FirmwareConfig c;
  c.drive.profile = DriveProfileType::odrive;
  c.drive.left_node_id = 1;
  c.drive.right_node_id = 2;
  c.drive.left_sign = 1;
  c.drive.right_sign = -1;
  c.drive.gear_ratio = 1.0;
  c.drive.odrive_firmware = firmware;
  c.drive.odrive_input_mode = OdriveInputMode::passthrough;
  c.drive.heartbeat_timeout_ms = 300;
  c.drive.enable_operation_timeout_ms = 2000;
  c.drive.boot_timeout_ms = 10000;
  c.timeouts.odometry_ms = 30;
  return c;
}

DriveSetpoint enabled(double left_radps = 0.0, double right_radps = 0.0) {
  DriveSetpoint s;
  s.enable = true;
  s.wheel_radps = {left_radps, right_radps};
  return s;
}

// The TxSdo replies of an axis whose configuration passes the enable check (0.6), by endpoint.
struct AxisAnswers {
  std::string enable_watchdog = "00C9000001000000";
  std::string watchdog_timeout = "00C80000295C8F3D";  // 0.07 s
  std::string enable_vel_limit = "0079010001000000";
  std::string vel_limit = "00840100B1570040";  // what Set_Limits sent
  std::string version = "0206020000060A00";    // hardware 6.2.0, firmware 0.6.10
};

std::string id_of(std::uint32_t node, std::uint32_t cmd) {
  char id[16];
  std::snprintf(id, sizeof id, "%03X#", (node << 5) | cmd);
  return id;
}

bool is_v06(OdriveFirmware f) { return f == OdriveFirmware::v0_6; }

class OdriveProfileTest : public ::testing::TestWithParam<OdriveFirmware> {
 protected:
  OdriveProfileTest() : config(odrive_config(GetParam())) {}

  // Constructed and configured (the loop's read stage configures it in its first cycle).
  OdriveProfile& make() {
    OdriveProfile& p = profile.emplace(OdriveProfile::params_from(config));
    p.on_configure(now);
    return p;
  }
  void feed(const CanFrame& f) { EXPECT_TRUE(profile->on_frame(f, now)); }
  // One write stage of the loop: the lifecycle transitions the setpoint asks, then its frames.
  void write(const DriveSetpoint& s) {
    drive_lifecycle(*profile, s, now);
    profile->write_cycle(s.wheel_radps, now, out);
  }
  void beat(std::uint8_t state, std::uint32_t error = 0) {
    feed(heartbeat(1, error, state));
    feed(heartbeat(2, error, state));
  }
  DriveInputs advance(TimeNs ms) {
    now += ms * kMs;
    return profile->poll(now);
  }
  std::string clear(std::uint32_t node) const {
    return id_of(node, 0x18) + (is_v06(GetParam()) ? "00" : "");
  }
  void answer(std::uint32_t node, const AxisAnswers& a = {}) {
    feed(frame(id_of(node, 0x00) + a.version));
    for (const std::string* r :
         {&a.enable_watchdog, &a.watchdog_timeout, &a.enable_vel_limit, &a.vel_limit}) {
      feed(frame(id_of(node, 0x05) + *r));
    }
  }
  // From the enable edge (axes in IDLE) to Set_Axis_State CLOSED_LOOP_CONTROL sent to both: on
  // 0.6 the read-back cycle and the answers in between.
  void enable_through_checks(const AxisAnswers& left = {}, const AxisAnswers& right = {}) {
    write(enabled());
    if (is_v06(GetParam())) {
      advance(10);
      write(enabled());  // the RxSdo reads
      answer(1, left);
      answer(2, right);
      advance(10);
      write(enabled());  // Set_Axis_State 8
    }
  }
  // Boot, enable, both axes report CLOSED_LOOP_CONTROL: ready.
  void bring_up() {
    make();
    beat(1);
    ASSERT_FALSE(advance(10).ready);
    enable_through_checks();
    out.frames.clear();
    beat(8);
    ASSERT_TRUE(advance(10).ready);
  }

  FirmwareConfig config;
  std::optional<OdriveProfile> profile;
  TimeNs now = 5'000 * kMs;
  Recorder out;
};

INSTANTIATE_TEST_SUITE_P(Firmware, OdriveProfileTest,
                         ::testing::Values(OdriveFirmware::v0_5, OdriveFirmware::v0_6),
                         [](const ::testing::TestParamInfo<OdriveFirmware>& p) {
                           return p.param == OdriveFirmware::v0_5 ? "fw0_5" : "fw0_6";
                         });

// The profile only on firmware 0.6 (endpoint access).
class OdriveProfile06Test : public OdriveProfileTest {};
INSTANTIATE_TEST_SUITE_P(Firmware, OdriveProfile06Test, ::testing::Values(OdriveFirmware::v0_6),
                         [](const ::testing::TestParamInfo<OdriveFirmware>&) { return "fw0_6"; });

// --- Golden frames -------------------------------------------------------------------------

TEST(OdriveGolden, CommandFrames) {
  using namespace odrive;
  EXPECT_EQ(cansend(encode_set_input_vel(1, 2.0F)), "02D#0000004000000000");
  EXPECT_EQ(cansend(encode_set_input_vel(2, -2.0F)), "04D#000000C000000000");
  EXPECT_EQ(cansend(encode_set_axis_state(1, kAxisStateClosedLoopControl)), "027#08000000");
  EXPECT_EQ(cansend(encode_set_axis_state(1, kAxisStateIdle)), "027#01000000");
  EXPECT_EQ(cansend(encode_set_controller_mode(1, kControlModeVelocity, kInputModePassthrough)),
            "02B#0200000001000000");
  EXPECT_EQ(cansend(encode_set_controller_mode(2, kControlModeVelocity, kInputModeVelRamp)),
            "04B#0200000002000000");
  EXPECT_EQ(cansend(encode_clear_errors(1, OdriveFirmware::v0_5)), "038#");
  EXPECT_EQ(cansend(encode_clear_errors(1, OdriveFirmware::v0_6)), "038#00");
  EXPECT_EQ(cansend(encode_estop(1)), "022#");
  EXPECT_FALSE(encode_estop(1).extended);
  EXPECT_FALSE(encode_estop(1).rtr);
  EXPECT_EQ(cansend(encode_set_limits(1, 2.0F, 10.0F)), "02F#0000004000002041");
  EXPECT_EQ(cansend(encode_rx_sdo_read(1, 201)), "024#00C9000000000000");
  EXPECT_EQ(cansend(encode_rx_sdo_read(2, 388)), "044#0084010000000000");
  const CanFrame version = encode_get_version_request(2);
  EXPECT_EQ(cansend(version), "040#R");
  EXPECT_TRUE(version.rtr);
  EXPECT_EQ(version.dlc, 0);
}

TEST(OdriveGolden, SetLimitsFromTheConfig) {
  FirmwareConfig c = odrive_config(OdriveFirmware::v0_6);
  EXPECT_EQ(cansend(odrive::encode_set_limits(1, odrive::vel_limit_turns_per_s(c),
                                              odrive::current_limit_a(c))),
            "02F#B157004000002041");
  c.drive.gear_ratio = 10.0;
  c.drive.odrive_current_limit_a = 25.0;
  EXPECT_EQ(cansend(odrive::encode_set_limits(2, odrive::vel_limit_turns_per_s(c),
                                              odrive::current_limit_a(c))),
            "04F#9D6DA0410000C841");
}

TEST(OdriveGolden, VersionAndTxSdoReplies) {
  const auto v = odrive::decode_version(frame("020#0206020000060A00"));
  ASSERT_TRUE(v);
  EXPECT_EQ(v->hw, (std::array<std::uint8_t, 3>{6, 2, 0}));
  EXPECT_EQ(v->fw, (std::array<std::uint8_t, 3>{0, 6, 10}));
  EXPECT_EQ(v->fw_unreleased, 0);
  EXPECT_FALSE(odrive::decode_version(frame("020#02060200")));  // short
  CanFrame rtr = frame("020#");
  rtr.rtr = true;
  EXPECT_FALSE(odrive::decode_version(rtr));

  const auto r = odrive::decode_tx_sdo(frame("025#00C80000CDCCCC3D"));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->endpoint_id, 200);
  EXPECT_EQ(std::bit_cast<float>(r->value_bits), 0.1F);
  EXPECT_EQ(r->value_bytes, 4);
  const auto b =
      odrive::decode_tx_sdo(frame("025#00790100"
                                  "01"));  // a bool, 1 value byte
  ASSERT_TRUE(b);
  EXPECT_EQ(b->endpoint_id, 377);
  EXPECT_EQ(b->value_bits, 1U);
  EXPECT_EQ(b->value_bytes, 1);
  EXPECT_FALSE(odrive::decode_tx_sdo(frame("025#00790100")));  // no value
}

TEST(OdriveGolden, HeartbeatLayouts) {
  using namespace odrive;
  // 0.6: watchdog bit 24, CLOSED_LOOP_CONTROL, procedure result 0, trajectory done (bit 48).
  const CanFrame v06 = frame("021#0000000108000100");
  const auto hb6 = decode_heartbeat(v06, OdriveFirmware::v0_6);
  ASSERT_TRUE(hb6);
  EXPECT_EQ(hb6->axis_error, 0x01000000U);
  EXPECT_EQ(hb6->axis_state, 8);
  EXPECT_EQ(hb6->procedure_result, 0);
  EXPECT_TRUE(hb6->trajectory_done);
  // 0.6 procedure result DISARMED (3) in byte 5.
  EXPECT_EQ(decode_heartbeat(frame("021#0000000001030000"), OdriveFirmware::v0_6)->procedure_result,
            3);

  // 0.5: watchdog bit 11, CLOSED_LOOP_CONTROL, controller error flag + trajectory done (0x81).
  const CanFrame v05 = frame("021#0008000008000081");
  const auto hb5 = decode_heartbeat(v05, OdriveFirmware::v0_5);
  ASSERT_TRUE(hb5);
  EXPECT_EQ(hb5->axis_error, 0x800U);
  EXPECT_EQ(hb5->axis_state, 8);
  EXPECT_TRUE(hb5->controller_error);
  EXPECT_TRUE(hb5->trajectory_done);
  EXPECT_FALSE(hb5->motor_error);
  EXPECT_FALSE(hb5->encoder_error);
  EXPECT_TRUE(decode_heartbeat(frame("021#0000000001010100"), OdriveFirmware::v0_5)->motor_error);
  // The same bytes read with the other layout give other flags: the version profile matters.
  EXPECT_FALSE(decode_heartbeat(v05, OdriveFirmware::v0_6)->trajectory_done);
  EXPECT_FALSE(decode_heartbeat(v06, OdriveFirmware::v0_5)->trajectory_done);

  // Shorter than axis error + state, RTR or extended: not a heartbeat.
  EXPECT_FALSE(decode_heartbeat(frame("021#00000000"), OdriveFirmware::v0_6));
  CanFrame rtr = v06;
  rtr.rtr = true;
  EXPECT_FALSE(decode_heartbeat(rtr, OdriveFirmware::v0_6));
  CanFrame ext = v06;
  ext.extended = true;
  EXPECT_FALSE(decode_heartbeat(ext, OdriveFirmware::v0_6));
}

TEST(OdriveGolden, EncoderEstimates) {
  const auto e = odrive::decode_encoder_estimates(frame("029#0000C03F000080BE"));
  ASSERT_TRUE(e);
  EXPECT_EQ(e->pos_turns, 1.5F);
  EXPECT_EQ(e->vel_turns_per_s, -0.25F);
  EXPECT_FALSE(odrive::decode_encoder_estimates(frame("029#0000C07F000080BE")));  // NaN pos
  EXPECT_FALSE(odrive::decode_encoder_estimates(frame("029#0000C03F0000807F")));  // +inf vel
  EXPECT_FALSE(odrive::decode_encoder_estimates(frame("029#0000C03F")));          // short
}

TEST(OdriveGolden, VersionProfileBits) {
  EXPECT_EQ(odrive::version_profile(OdriveFirmware::v0_5).watchdog_error, 0x800U);
  EXPECT_EQ(odrive::version_profile(OdriveFirmware::v0_6).watchdog_error, 0x01000000U);
  EXPECT_EQ(odrive::version_profile(OdriveFirmware::v0_5).estop_error, 0x4000U);
  EXPECT_EQ(odrive::version_profile(OdriveFirmware::v0_6).estop_error, 0x02000000U);
  EXPECT_FALSE(odrive::version_profile(OdriveFirmware::v0_5).endpoint_access);
  EXPECT_TRUE(odrive::version_profile(OdriveFirmware::v0_6).endpoint_access);
}

// --- Numbers derived from the config ---------------------------------------------------------

TEST(OdriveDerived, WatchdogTimeoutAndRatesFromTheLoopPeriod) {
  EXPECT_EQ(odrive::watchdog_timeout_ms(10), 70);
  EXPECT_EQ(odrive::watchdog_timeout_ms(1), 25);
  EXPECT_EQ(odrive::watchdog_timeout_ms(10, 500), 550);
  EXPECT_EQ(odrive::min_watchdog_timeout_ms(10), 20);
  EXPECT_EQ(odrive::heartbeat_rate_ms(300), 100);
  EXPECT_EQ(odrive::encoder_rate_ms(10, 30), 10);
  EXPECT_EQ(odrive::encoder_rate_ms(10, 24), 8);
}

TEST(OdriveDerived, WatchdogTimeoutCheckIsOnTheAxisFloat32) {
  const odrive::CheckLimits limits = odrive::check_limits(odrive_config(OdriveFirmware::v0_6));
  auto timeout = [&](const char* hex) {
    return odrive::check_failure(odrive::Check::watchdog_timeout,
                                 *odrive::decode_tx_sdo(frame(std::string("025#00C80000") + hex)),
                                 limits);
  };
  // 0.07 s as float32 is 0.07000000030 s, above 0.07 in double: the bound is the float too.
  EXPECT_EQ(timeout("295C8F3D"), nullptr);  // 0.07 s = 5 * 10 ms + J (20 ms)
  EXPECT_EQ(timeout("0AD7A33C"), nullptr);  // 0.02 s = 2 periods
  EXPECT_NE(timeout("2A5C8F3D"), nullptr);  // the next float above 0.07 s
  EXPECT_NE(timeout("CDCCCC3D"), nullptr);  // 0.1 s
  EXPECT_NE(timeout("CDCC4C3E"), nullptr);  // 0.2 s: a dead controller leaves the chair moving
  EXPECT_NE(timeout("E3A59B3C"), nullptr);  // 0.019 s: expires between two Set_Input_Vel
  EXPECT_NE(timeout("00000000"), nullptr);  // 0
  EXPECT_NE(odrive::check_failure(odrive::Check::watchdog_timeout,
                                  *odrive::decode_tx_sdo(frame("025#00C8000001")), limits),
            nullptr);  // a one-byte value is not the float endpoint
}

// --- The profile's [drive] rules (OdriveProfile::validate) -----------------------------------

std::string refusal(const FirmwareConfig& config) {
  const auto valid = OdriveProfile::validate(config);
  return valid ? std::string("accepted") : std::string(valid.error().message());
}

TEST(OdriveValidate, TheTestConfigsAreValid) {
  EXPECT_EQ(refusal(odrive_config(OdriveFirmware::v0_5)), "accepted");
  EXPECT_EQ(refusal(odrive_config(OdriveFirmware::v0_6)), "accepted");
}

// Two checks reading one endpoint would pass one value for another.
TEST(OdriveValidate, TheFourEndpointsReadBackAreDifferent) {
  FirmwareConfig config = odrive_config(OdriveFirmware::v0_6);
  config.drive.odrive_endpoint_vel_limit = 201;  // = odrive_endpoint_enable_watchdog
  EXPECT_EQ(refusal(config),
            "drive.odrive_endpoint_* name endpoint 201 twice: take the four IDs from the "
            "firmware's flat_endpoints.json");
}

// Get_Version reports three bytes: a version that is not a.b.c could never match it.
TEST(OdriveValidate, TheEndpointsVersionsAreThreeNumbers) {
  FirmwareConfig config = odrive_config(OdriveFirmware::v0_6);
  config.drive.odrive_endpoints_fw_version = {'0', '.', '6'};
  EXPECT_EQ(refusal(config),
            "drive.odrive_endpoints_fw_version = \"0.6\" is not a.b.c (the fw_version of "
            "flat_endpoints.json)");
  config = odrive_config(OdriveFirmware::v0_6);
  config.drive.odrive_endpoints_hw_version = {'6', '.', '2', '.', 'x'};
  EXPECT_EQ(refusal(config),
            "drive.odrive_endpoints_hw_version = \"6.2.x\" is not a.b.c (the hw_version of "
            "flat_endpoints.json)");
}

// CANSimple's node ID is the top 6 bits of the 11-bit ID.
TEST(OdriveValidate, NodeIdsAreSixBitsAndDifferent) {
  FirmwareConfig config = odrive_config(OdriveFirmware::v0_6);
  config.drive.right_node_id = 64;
  EXPECT_EQ(refusal(config), "drive node ID 64 is outside 0..63 for drive.profile = \"odrive\"");
  config.drive.right_node_id = 1;
  EXPECT_EQ(refusal(config),
            "drive.left_node_id = drive.right_node_id = 1: the two drives need different node IDs");
}

// --- Seam behaviour --------------------------------------------------------------------------

TEST_P(OdriveProfileTest, ReceiveIdsAreTheAxesMessagesOfBothNodes) {
  make();
  std::array<std::uint32_t, 8> ids{};
  if (is_v06(GetParam())) {
    // Heartbeat, encoder estimates, Get_Version, TxSdo.
    ASSERT_EQ(profile->receive_ids(ids), 8U);
    EXPECT_EQ(ids, (std::array<std::uint32_t, 8>{0x021, 0x029, 0x020, 0x025, 0x041, 0x049, 0x040,
                                                 0x045}));
  } else {
    ASSERT_EQ(profile->receive_ids(ids), 4U);
    EXPECT_EQ(ids[0], 0x021U);
    EXPECT_EQ(ids[1], 0x029U);
    EXPECT_EQ(ids[2], 0x041U);
    EXPECT_EQ(ids[3], 0x049U);
  }
  std::array<std::uint32_t, 3> few{};
  EXPECT_EQ(profile->receive_ids(few), 3U);
}

TEST_P(OdriveProfileTest, IgnoresFramesThatAreNotItsOwn) {
  make();
  EXPECT_FALSE(profile->on_frame(frame("02D#0000004000000000"), now));  // a command, not ours
  EXPECT_FALSE(profile->on_frame(frame("061#0000000008000000"), now));  // node 3
  EXPECT_FALSE(profile->on_frame(frame("123#00"), now));
  CanFrame ext = heartbeat(1, 0, 8);
  ext.extended = true;
  EXPECT_FALSE(profile->on_frame(ext, now));
  // Get_Version and TxSdo are the axis's only on 0.6 (on 0.5: CANopen NMT, Get_Sensorless_Error).
  EXPECT_EQ(profile->on_frame(frame("020#0206020000060A00"), now), is_v06(GetParam()));
  EXPECT_EQ(profile->on_frame(frame("025#00C9000001000000"), now), is_v06(GetParam()));
}

TEST_P(OdriveProfileTest, EnableSequenceInOrderThenReadyOnClosedLoop) {
  make();
  beat(1);
  EXPECT_FALSE(advance(10).ready);
  write(enabled(1.0, 1.0));
  if (is_v06(GetParam())) {
    // Limits first; the read-back follows in the next cycle, after the axis applied them.
    EXPECT_EQ(out.take(), (std::vector<std::string>{
                              clear(1), "02B#0200000001000000", "02F#B157004000002041",  // node 1
                              clear(2), "04B#0200000001000000", "04F#B157004000002041",  // node 2
                              "02D#0000000000000000", "04D#0000000000000000",  // not ready: 0
                              "020#R", "040#R",  // Get_Version, once at start-up
                          }));
    advance(10);
    write(enabled(1.0, 1.0));
    EXPECT_EQ(out.take(),
              (std::vector<std::string>{"024#00C9000000000000", "024#00C8000000000000",
                                        "024#0079010000000000", "024#0084010000000000",
                                        "044#00C9000000000000", "044#00C8000000000000",
                                        "044#0079010000000000", "044#0084010000000000",
                                        "02D#0000000000000000", "04D#0000000000000000"}));
    answer(1);
    answer(2);
    advance(10);
    write(enabled(1.0, 1.0));
    EXPECT_EQ(out.take(),
              (std::vector<std::string>{"027#08000000", "047#08000000", "02D#0000000000000000",
                                        "04D#0000000000000000"}));
  } else {
    EXPECT_EQ(out.take(),
              (std::vector<std::string>{
                  clear(1), "02B#0200000001000000", "02F#B157004000002041", "027#08000000",
                  clear(2), "04B#0200000001000000", "04F#B157004000002041", "047#08000000",
                  "02D#0000000000000000", "04D#0000000000000000",  // not ready: 0
              }));
  }
  EXPECT_EQ(profile->phase(), OdriveProfile::Phase::enabling);
  // Only one axis in closed loop: not ready, still zero.
  feed(heartbeat(1, 0, 8));
  feed(heartbeat(2, 0, 1));
  EXPECT_FALSE(advance(10).ready);
  write(enabled(1.0, 1.0));
  EXPECT_EQ(out.take(), (std::vector<std::string>{"02D#0000000000000000", "04D#0000000000000000"}));
  feed(heartbeat(2, 0, 8));
  const DriveInputs in = advance(10);
  EXPECT_TRUE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::none);
  // 2.0 turn/s at gear 1 = 4 pi rad/s; the right drive is mirrored (sign -1).
  write(enabled(2.0 * kTwoPi, -2.0 * kTwoPi));
  EXPECT_EQ(out.take(), (std::vector<std::string>{"02D#0000004000000000", "04D#0000004000000000"}));
  // Disable: IDLE to both, zero.
  write(DriveSetpoint{});
  EXPECT_EQ(out.take(), (std::vector<std::string>{"027#01000000", "047#01000000",
                                                  "02D#0000000000000000", "04D#0000000000000000"}));
  EXPECT_FALSE(advance(10).ready);
}

// The lifecycle called directly, one transition at a time, and the CANSimple frames each one
// produces with the following write_cycle (ODrive: Set_Axis_State 1 = IDLE, 8 =
// CLOSED_LOOP_CONTROL; Estop 0x02; Clear_Errors 0x18).
TEST_P(OdriveProfileTest, LifecycleTransitionsAndTheirFrames) {
  using S = LifecycleState;
  OdriveProfile& p = profile.emplace(OdriveProfile::params_from(config));
  const std::array<double, kWheelCount> zero{};
  EXPECT_EQ(p.state(), S::unconfigured);
  p.write_cycle(zero, now, out);
  EXPECT_TRUE(out.take().empty()) << "unconfigured: nothing on the bus";
  p.on_configure(now);
  EXPECT_EQ(p.state(), S::configuring);  // no heartbeat yet
  beat(1);
  EXPECT_EQ(p.state(), S::inactive);
  EXPECT_FALSE(advance(10).ready);
  p.write_cycle(zero, now, out);
  const std::vector<std::string> zeros{"02D#0000000000000000", "04D#0000000000000000"};
  std::vector<std::string> idle = zeros;
  if (is_v06(GetParam())) idle.insert(idle.end(), {"020#R", "040#R"});  // Get_Version
  EXPECT_EQ(out.take(), idle) << "inactive: zero setpoints only, no enable sequence";

  p.on_activate(now);
  EXPECT_EQ(p.state(), S::activating);
  p.write_cycle(zero, now, out);
  EXPECT_EQ(out.take().front(), clear(1)) << "activate starts with Clear_Errors";
  if (is_v06(GetParam())) {
    advance(10);
    p.write_cycle(zero, now, out);  // the RxSdo reads
    answer(1);
    answer(2);
    advance(10);
    p.write_cycle(zero, now, out);  // Set_Axis_State 8
  }
  out.frames.clear();
  beat(8);
  EXPECT_TRUE(advance(10).ready);
  EXPECT_EQ(p.state(), S::active);

  p.on_deactivate(now);
  EXPECT_EQ(p.state(), S::deactivating) << "until IDLE is sent";
  p.write_cycle(zero, now, out);
  EXPECT_EQ(out.take(),
            (std::vector<std::string>{"027#01000000", "047#01000000", zeros[0], zeros[1]}));
  EXPECT_EQ(p.state(), S::inactive);

  p.on_error(now, /*estop=*/true);
  EXPECT_EQ(p.state(), S::error);
  p.write_cycle(zero, now, out);
  EXPECT_EQ(out.take(), (std::vector<std::string>{"022#", "042#", "027#01000000", "047#01000000",
                                                  zeros[0], zeros[1]}));
  p.on_error(now, true);  // held: the Estop went out once
  p.write_cycle(zero, now, out);
  EXPECT_EQ(out.take(), zeros);

  p.on_fault_reset(now);
  p.on_deactivate(now);
  EXPECT_EQ(p.state(), S::inactive);
  p.write_cycle(zero, now, out);
  EXPECT_EQ(out.take(), (std::vector<std::string>{clear(1), clear(2), zeros[0], zeros[1]}));
}

TEST_P(OdriveProfileTest, VelRampInputMode) {
  config.drive.odrive_input_mode = OdriveInputMode::vel_ramp;
  make();
  beat(1);
  advance(10);
  write(enabled());
  const auto sent = out.take();
  ASSERT_GE(sent.size(), 2U);
  EXPECT_EQ(sent[1], "02B#0200000002000000");
}

TEST_P(OdriveProfileTest, SignsAndGearRatio) {
  config.drive.gear_ratio = 10.0;
  config.drive.left_sign = 1;
  config.drive.right_sign = -1;
  make();
  beat(1);
  advance(10);
  AxisAnswers geared;
  geared.vel_limit = "008401009D6DA041";  // 12.6 rad/s * 10 / 2 pi, as Set_Limits sent it
  enable_through_checks(geared, geared);
  beat(8);
  ASSERT_TRUE(advance(10).ready);
  out.frames.clear();
  write(enabled(1.0, 1.0));
  ASSERT_EQ(out.frames.size(), 2U);
  const float expected = static_cast<float>(10.0 / kTwoPi);  // 1 rad/s * 10 / 2 pi
  EXPECT_EQ(out.frames[0].id, 0x02DU);
  EXPECT_EQ(input_vel(out.frames[0]), expected);
  EXPECT_EQ(out.frames[1].id, 0x04DU);
  EXPECT_EQ(input_vel(out.frames[1]), -expected);
  // as_applied: the float32 round trip back to the wheel.
  const auto applied = profile->as_applied({1.0, 1.0});
  EXPECT_EQ(applied[0], static_cast<double>(expected) * kTwoPi / 10.0);
  EXPECT_EQ(applied[1], applied[0]);
  EXPECT_NEAR(applied[0], 1.0, 1e-6);
  EXPECT_NE(applied[0], 1.0);  // float32 rounding is visible, not hidden
  // Odometry: the motor turns 10 forward on the left, 10 backward on the right = one wheel turn
  // forward on each side.
  feed(estimates(1, 10.0F, 0.0F));
  feed(estimates(2, -10.0F, 0.0F));
  const DriveInputs in = advance(10);
  ASSERT_EQ(in.sample_count, 1U);
  EXPECT_DOUBLE_EQ(in.samples[0].position_rad[kLeft], kTwoPi);
  EXPECT_DOUBLE_EQ(in.samples[0].position_rad[kRight], kTwoPi);
}

// Every setpoint inside U is at most the vel_limit Set_Limits gave the axis: the axis's own
// clamp never cuts a command the controller meant.
TEST_P(OdriveProfileTest, TheLargestSetpointIsTheVelLimit) {
  bring_up();
  const double top = config.limits.wheel_speed_radps;
  EXPECT_EQ(profile->motor_turns_per_s(kLeft, top), odrive::vel_limit_turns_per_s(config));
  EXPECT_EQ(-profile->motor_turns_per_s(kRight, top), odrive::vel_limit_turns_per_s(config));
  EXPECT_LE(profile->motor_turns_per_s(kLeft, std::nextafter(top, 0.0)),
            odrive::vel_limit_turns_per_s(config));
}

TEST_P(OdriveProfileTest, NonFiniteSetpointSendsZero) {
  bring_up();
  write(enabled(std::nan(""), 1e300));
  EXPECT_EQ(out.take(), (std::vector<std::string>{"02D#0000000000000000", "04D#0000000000000000"}));
  const auto applied = profile->as_applied({std::nan(""), 1e300});
  EXPECT_EQ(applied[0], 0.0);
  EXPECT_EQ(applied[1], 0.0);
}

TEST_P(OdriveProfileTest, OdometryPairsOneSamplePerBothAxes) {
  make();
  beat(1);
  CanFrame l = estimates(1, 1.0F, 0.0F);
  l.rx_time_ns = now + 1 * kMs;
  CanFrame l2 = estimates(1, 1.5F, 0.0F);  // replaces the first
  l2.rx_time_ns = now + 2 * kMs;
  CanFrame r = estimates(2, -0.25F, 0.0F);
  r.rx_time_ns = now + 3 * kMs;
  feed(l);
  feed(l2);
  EXPECT_EQ(advance(0).sample_count, 0U);  // only one axis so far
  feed(r);
  const DriveInputs in = advance(5);
  ASSERT_EQ(in.sample_count, 1U);
  EXPECT_DOUBLE_EQ(in.samples[0].position_rad[kLeft], 1.5 * kTwoPi);
  EXPECT_DOUBLE_EQ(in.samples[0].position_rad[kRight], 0.25 * kTwoPi);  // mirrored
  EXPECT_EQ(in.samples[0].stamp_ns, r.rx_time_ns);
  EXPECT_TRUE(in.position.fresh);
  EXPECT_TRUE(in.position.healthy);
  EXPECT_EQ(advance(0).sample_count, 0U);  // poll took it
  // Stale after timeouts.odometry_ms.
  EXPECT_FALSE(advance(40).position.fresh);
  // A bad estimate (NaN) is the profile's frame but not a sample: unhealthy.
  feed(frame("029#0000C07F00000000"));
  const DriveInputs bad = advance(0);
  EXPECT_EQ(bad.sample_count, 0U);
  EXPECT_FALSE(bad.position.healthy);
  EXPECT_FALSE(bad.position.tripped);
  feed(estimates(2, 0.0F, 0.0F));
  EXPECT_TRUE(advance(0).position.healthy);
  // safety.e2e_max_bad_in_row bad frames in a row trip the stream until fault_reset.
  for (int i = 0; i < config.safety.e2e_max_bad_in_row; ++i) feed(frame("029#0000C07F00000000"));
  EXPECT_TRUE(advance(0).position.tripped);
  feed(estimates(1, 0.0F, 0.0F));
  feed(estimates(2, 0.0F, 0.0F));
  EXPECT_TRUE(advance(0).position.tripped);
  DriveSetpoint reset;
  reset.fault_reset = true;
  write(reset);
  EXPECT_FALSE(advance(0).position.tripped);
}

TEST_P(OdriveProfileTest, MovingFromCommandOrVelocityEstimate) {
  bring_up();
  feed(estimates(1, 0.0F, 0.0F));
  feed(estimates(2, 0.0F, 0.001F));  // estimate noise of a standing axis
  EXPECT_FALSE(advance(0).moving);
  feed(estimates(2, 0.0F, -0.5F));  // 0.5 turn/s = pi rad/s at the wheel
  EXPECT_TRUE(advance(0).moving);
  feed(estimates(2, 0.0F, 0.0F));
  write(enabled(0.5, 0.0));  // commanded
  EXPECT_TRUE(advance(0).moving);
  write(enabled(0.0, 0.0));
  EXPECT_FALSE(advance(0).moving);
}

TEST_P(OdriveProfileTest, BadHeartbeatIsUnhealthyNotAState) {
  bring_up();
  feed(frame("021#00000000"));  // 4 bytes: no axis state
  const DriveInputs in = advance(0);
  EXPECT_FALSE(in.status.healthy);
  EXPECT_TRUE(in.ready);  // the last good heartbeat (closed loop) still stands
  EXPECT_EQ(in.fault, DriveFault::none);
  feed(heartbeat(1, 0, 8));
  EXPECT_TRUE(advance(0).status.healthy);
}

TEST_P(OdriveProfileTest, HeartbeatStopsIsHeartbeatTimeout) {
  bring_up();
  feed(heartbeat(1, 0, 8));
  EXPECT_TRUE(advance(290).ready);  // right still within 300 ms of its last heartbeat
  feed(heartbeat(1, 0, 8));
  const DriveInputs in = advance(20);  // right: 310 ms
  EXPECT_FALSE(in.ready);
  EXPECT_FALSE(in.status.fresh);
  EXPECT_EQ(in.fault, DriveFault::heartbeat_timeout);
  EXPECT_EQ(in.fault_node, 2);
  // The write stage stops both axes and sends zero.
  write(enabled(1.0, 1.0));
  EXPECT_EQ(out.take(), (std::vector<std::string>{"027#01000000", "047#01000000",
                                                  "02D#0000000000000000", "04D#0000000000000000"}));
  // Latched: a heartbeat back does not clear it; the reset does, once the heartbeats are back.
  beat(1);
  EXPECT_EQ(advance(10).fault, DriveFault::heartbeat_timeout);
  DriveSetpoint reset;
  reset.fault_reset = true;
  write(reset);
  beat(1);
  EXPECT_EQ(advance(10).fault, DriveFault::none);
}

TEST_P(OdriveProfileTest, AxisErrorIsDriveReported) {
  bring_up();
  // DC bus under voltage: 0.5 bit 1 (0x2), 0.6 bit 9 (0x200); the axis disarms to IDLE.
  const std::uint32_t error = GetParam() == OdriveFirmware::v0_5 ? 0x2U : 0x200U;
  feed(heartbeat(2, error, 1));
  const DriveInputs in = advance(10);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::drive_reported);  // not left_operation: the error comes first
  EXPECT_EQ(in.fault_code, error);
  EXPECT_EQ(in.fault_node, 2);
}

TEST_P(OdriveProfileTest, WatchdogBitIsWatchdog) {
  bring_up();
  const std::uint32_t watchdog = GetParam() == OdriveFirmware::v0_5 ? 0x800U : 0x01000000U;
  feed(heartbeat(1, watchdog, 1));
  const DriveInputs in = advance(10);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::watchdog);
  EXPECT_EQ(in.fault_code, watchdog);
  EXPECT_EQ(in.fault_node, 1);
}

TEST_P(OdriveProfileTest, OtherVersionsWatchdogBitIsAnotherError) {
  bring_up();
  // 0x800 is the watchdog on 0.5 but DC_BUS_OVER_REGEN_CURRENT on 0.6; 0x01000000 is the
  // watchdog on 0.6 and no watchdog on 0.5.
  const std::uint32_t other = GetParam() == OdriveFirmware::v0_5 ? 0x01000000U : 0x800U;
  feed(heartbeat(1, other, 1));
  EXPECT_EQ(advance(10).fault, DriveFault::drive_reported);
}

TEST_P(OdriveProfileTest, LeavingClosedLoopIsLeftOperation) {
  bring_up();
  feed(heartbeat(1, 0, 1));  // IDLE without an error
  const DriveInputs in = advance(10);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::left_operation);
  EXPECT_EQ(in.fault_code, 1U);
  EXPECT_EQ(in.fault_node, 1);
}

TEST_P(OdriveProfileTest, FaultResetRestartsTheEnableSequence) {
  bring_up();
  feed(heartbeat(1, 0, 1));
  ASSERT_EQ(advance(10).fault, DriveFault::left_operation);
  // Reset accepted while enable is still asked for: no setpoint until both report closed loop.
  DriveSetpoint s = enabled(1.0, 1.0);
  s.fault_reset = true;
  write(s);
  std::vector<std::string> expected{clear(1), clear(2), "027#01000000", "047#01000000"};  // reset
  for (const std::uint32_t node : {1U, 2U}) {  // enable; on 0.5 closed loop at once
    expected.push_back(clear(node));
    expected.push_back(id_of(node, 0x0B) + "0200000001000000");
    expected.push_back(id_of(node, 0x0F) + "B157004000002041");
    if (!is_v06(GetParam())) expected.push_back(id_of(node, 0x07) + "08000000");
  }
  expected.emplace_back("02D#0000000000000000");
  expected.emplace_back("04D#0000000000000000");
  EXPECT_EQ(out.take(), expected);
  EXPECT_EQ(profile->phase(), OdriveProfile::Phase::enabling);
}

TEST_P(OdriveProfileTest, NoHeartbeatAtAllIsBootTimeout) {
  make();
  EXPECT_EQ(advance(0).fault, DriveFault::none);
  for (int i = 0; i < 100; ++i) {  // node 1 beats every 100 ms, node 2 never
    feed(heartbeat(1, 0, 1));
    EXPECT_EQ(advance(100).fault, DriveFault::none);  // up to boot_timeout_ms = 10 s
  }
  feed(heartbeat(1, 0, 1));
  const DriveInputs in = advance(1);
  EXPECT_EQ(in.fault, DriveFault::boot_timeout);
  EXPECT_EQ(in.fault_node, 2);
  EXPECT_FALSE(in.ready);
}

TEST_P(OdriveProfileTest, ClosedLoopNeverReportedIsStateTimeout) {
  make();
  beat(1);
  advance(10);
  enable_through_checks();  // 0.6: 20 ms of it
  const int cycles = is_v06(GetParam()) ? 19 : 20;
  for (int i = 0; i < cycles; ++i) {
    beat(1);  // the axis refuses (e.g. not calibrated) but reports no error
    EXPECT_EQ(advance(100).fault, DriveFault::none);
  }
  beat(1);
  const DriveInputs in = advance(is_v06(GetParam()) ? 90 : 10);  // 2010 ms after the enable
  EXPECT_EQ(in.fault, DriveFault::state_timeout);
  EXPECT_EQ(in.fault_code, 1U);  // last reported state: IDLE
  EXPECT_EQ(in.fault_node, 1);
}

TEST_P(OdriveProfileTest, ErrorReportedBeforeClearErrorsTookEffectDoesNotFault) {
  const std::uint32_t watchdog = GetParam() == OdriveFirmware::v0_5 ? 0x800U : 0x01000000U;
  make();
  beat(1);
  advance(10);
  write(enabled());
  // A heartbeat sent before the axis handled Clear_Errors still carries the old error.
  beat(1, watchdog);
  EXPECT_EQ(advance(10).fault, DriveFault::none);
  if (is_v06(GetParam())) {
    write(enabled());
    answer(1);
    answer(2);
    advance(10);
    write(enabled());
  }
  beat(8);
  EXPECT_TRUE(advance(10).ready);
  // Once a clean heartbeat confirmed the clear, an error counts at once.
  feed(heartbeat(2, watchdog, 1));
  EXPECT_EQ(advance(10).fault, DriveFault::watchdog);
}

TEST_P(OdriveProfileTest, ErrorThatSurvivesClearErrorsFaults) {
  make();
  beat(1);
  advance(10);
  write(enabled());
  for (int i = 0; i < 3; ++i) {
    beat(1, 0x40U);
    EXPECT_EQ(advance(100).fault, DriveFault::none);
  }
  beat(1, 0x40U);
  const DriveInputs in = advance(10);  // 310 ms > one heartbeat timeout after Clear_Errors
  EXPECT_EQ(in.fault, DriveFault::drive_reported);
  EXPECT_EQ(in.fault_code, 0x40U);
}

TEST_P(OdriveProfileTest, EstopSendsEstopAndIdleThenResetClears) {
  const std::uint32_t estop = GetParam() == OdriveFirmware::v0_5 ? 0x4000U : 0x02000000U;
  bring_up();
  DriveSetpoint stop = enabled(1.0, 1.0);
  stop.quick_stop = true;
  stop.estop = true;
  write(stop);
  EXPECT_EQ(out.take(), (std::vector<std::string>{"022#", "042#", "027#01000000", "047#01000000",
                                                  "02D#0000000000000000", "04D#0000000000000000"}));
  // Held: sent once, then only the zero setpoints.
  write(stop);
  EXPECT_EQ(out.take(), (std::vector<std::string>{"02D#0000000000000000", "04D#0000000000000000"}));
  // The axes report our own ESTOP_REQUESTED: expected, not a drive fault.
  beat(1, estop);
  const DriveInputs in = advance(10);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::none);
  // fault_reset: Clear_Errors to both.
  DriveSetpoint reset;
  reset.fault_reset = true;
  write(reset);
  EXPECT_EQ(out.take(), (std::vector<std::string>{clear(1), clear(2), "02D#0000000000000000",
                                                  "04D#0000000000000000"}));
  beat(1);
  EXPECT_EQ(advance(10).fault, DriveFault::none);
  // An Estop we did not send (someone else on the bus) is a drive fault.
  beat(1, estop);
  EXPECT_EQ(advance(10).fault, DriveFault::drive_reported);
}

// A FAULT that is not an e-stop disarms the axes (IDLE) without Estop: Estop is for e-stops,
// and it leaves ESTOP_REQUESTED set on the axis.
TEST_P(OdriveProfileTest, QuickStopWithoutEstopOnlyIdles) {
  bring_up();
  DriveSetpoint stop = enabled(1.0, 1.0);
  stop.quick_stop = true;
  write(stop);
  EXPECT_EQ(out.take(), (std::vector<std::string>{"027#01000000", "047#01000000",
                                                  "02D#0000000000000000", "04D#0000000000000000"}));
}

TEST_P(OdriveProfileTest, NotReadyNeverSendsTheSetpoint) {
  make();
  beat(1);
  advance(10);
  for (int i = 0; i < 5; ++i) {
    write(enabled(3.0, 3.0));
    for (const CanFrame& f : out.frames) {
      if ((f.id & 0x1FU) == 0x0DU) {
        EXPECT_EQ(input_vel(f), 0.0F);
      }
    }
    out.frames.clear();
    beat(1);
    advance(10);
  }
}

// --- Start-up watchdog expiry ----------------------------------------------------------------

class OdriveStartupWatchdogTest : public OdriveProfileTest {
 protected:
  std::uint32_t watchdog() const { return is_v06(GetParam()) ? 0x01000000U : 0x800U; }
  // Frames of a write in IDLE, without the start-up Get_Version requests.
  std::vector<std::string> idle_write() {
    write(DriveSetpoint{});
    std::vector<std::string> sent;
    for (const std::string& f : out.take()) {
      if (f.back() != 'R') sent.push_back(f);
    }
    return sent;
  }
};
INSTANTIATE_TEST_SUITE_P(Firmware, OdriveStartupWatchdogTest,
                         ::testing::Values(OdriveFirmware::v0_5, OdriveFirmware::v0_6),
                         [](const ::testing::TestParamInfo<OdriveFirmware>& p) {
                           return p.param == OdriveFirmware::v0_5 ? "fw0_5" : "fw0_6";
                         });

// The axis was powered before the controller (or the controller restarted): its watchdog expired
// in IDLE with nobody feeding it. Cleared, counted, not a fault; the enable then works.
TEST_P(OdriveStartupWatchdogTest, ExpiryInIdleBeforeTheFirstEnableIsClearedNotLatched) {
  make();
  feed(heartbeat(1, watchdog(), 1));
  feed(heartbeat(2, 0, 1));
  const DriveInputs in = advance(10);
  EXPECT_EQ(in.fault, DriveFault::none);
  EXPECT_EQ(profile->notes().startup_watchdog_clears, 1U);
  EXPECT_EQ(profile->notes().startup_watchdog_node, 1);
  EXPECT_NE(profile->notes().startup_watchdog_reason, nullptr);
  // Clear_Errors after this cycle's Set_Input_Vel (which feeds the watchdog), to node 1 only.
  EXPECT_EQ(idle_write(),
            (std::vector<std::string>{"02D#0000000000000000", "04D#0000000000000000", clear(1)}));
  // A heartbeat already on its way still shows it; then the axis reports clean.
  feed(heartbeat(1, watchdog(), 1));
  EXPECT_EQ(advance(10).fault, DriveFault::none);
  EXPECT_EQ(idle_write().size(), 2U);  // sent once
  beat(1);
  EXPECT_EQ(advance(100).fault, DriveFault::none);
  EXPECT_EQ(profile->notes().startup_watchdog_clears, 1U);
  enable_through_checks();
  beat(8);
  EXPECT_TRUE(advance(10).ready);
}

// On 0.5 Clear_Errors clears the whole board: not before the other axis was heard.
TEST_P(OdriveStartupWatchdogTest, ClearedOnlyOnceBothAxesWereHeard) {
  make();
  feed(heartbeat(1, watchdog(), 1));
  EXPECT_EQ(advance(10).fault, DriveFault::none);
  EXPECT_EQ(idle_write(),
            (std::vector<std::string>{"02D#0000000000000000", "04D#0000000000000000"}));
  feed(heartbeat(1, watchdog(), 1));
  EXPECT_EQ(advance(90).fault, DriveFault::none);
  feed(heartbeat(2, 0, 1));
  EXPECT_EQ(advance(10).fault, DriveFault::none);
  EXPECT_EQ(idle_write(),
            (std::vector<std::string>{"02D#0000000000000000", "04D#0000000000000000", clear(1)}));
}

TEST_P(OdriveStartupWatchdogTest, WithAnotherErrorItLatches) {
  make();
  feed(heartbeat(1, watchdog() | 0x40U, 1));
  feed(heartbeat(2, 0, 1));
  const DriveInputs in = advance(10);
  EXPECT_EQ(in.fault, DriveFault::watchdog);
  EXPECT_EQ(in.fault_code, watchdog() | 0x40U);
  EXPECT_EQ(profile->notes().startup_watchdog_clears, 0U);
  EXPECT_EQ(idle_write(),
            (std::vector<std::string>{"02D#0000000000000000", "04D#0000000000000000"}));
}

TEST_P(OdriveStartupWatchdogTest, InAnotherStateItLatches) {
  make();
  feed(heartbeat(1, watchdog(), 3));  // FULL_CALIBRATION_SEQUENCE
  feed(heartbeat(2, 0, 1));
  EXPECT_EQ(advance(10).fault, DriveFault::watchdog);
}

// The profile feeds the axis every cycle from the start: a second expiry means the feed does not
// arrive (or the timeout is shorter than the loop period). That is a fault.
TEST_P(OdriveStartupWatchdogTest, ASecondExpiryLatches) {
  make();
  feed(heartbeat(1, watchdog(), 1));
  feed(heartbeat(2, 0, 1));
  advance(10);
  idle_write();
  beat(1);
  EXPECT_EQ(advance(100).fault, DriveFault::none);
  feed(heartbeat(1, watchdog(), 1));
  const DriveInputs in = advance(10);
  EXPECT_EQ(in.fault, DriveFault::watchdog);
  EXPECT_EQ(in.fault_node, 1);
  EXPECT_EQ(profile->notes().startup_watchdog_clears, 1U);
}

TEST_P(OdriveStartupWatchdogTest, AnExpiryThatClearErrorsDoesNotEndLatches) {
  make();
  feed(heartbeat(1, watchdog(), 1));
  feed(heartbeat(2, 0, 1));
  advance(10);
  idle_write();
  for (int i = 0; i < 3; ++i) {
    feed(heartbeat(1, watchdog(), 1));
    feed(heartbeat(2, 0, 1));
    EXPECT_EQ(advance(100).fault, DriveFault::none);
  }
  feed(heartbeat(1, watchdog(), 1));
  EXPECT_EQ(advance(10).fault, DriveFault::watchdog);  // 310 ms > one heartbeat timeout
}

// After this profile drove the axis, an expiry is never a start-up one, also back in IDLE.
TEST_P(OdriveStartupWatchdogTest, AfterTheEnableItLatchesAlsoInIdle) {
  bring_up();
  write(DriveSetpoint{});  // disable: IDLE
  beat(1);
  EXPECT_EQ(advance(10).fault, DriveFault::none);
  feed(heartbeat(2, watchdog(), 1));
  const DriveInputs in = advance(10);
  EXPECT_EQ(in.fault, DriveFault::watchdog);
  EXPECT_EQ(in.fault_node, 2);
  EXPECT_EQ(profile->notes().startup_watchdog_clears, 0U);
}

TEST_P(OdriveStartupWatchdogTest, TheNotesSayItAtExit) {
  make();
  std::FILE* none = std::tmpfile();
  ASSERT_NE(none, nullptr);
  profile->print_notes(none);
  EXPECT_EQ(std::ftell(none), 0L);  // nothing to tell
  std::fclose(none);
  feed(heartbeat(1, watchdog(), 1));
  feed(heartbeat(2, 0, 1));
  advance(10);
  std::FILE* file = std::tmpfile();
  ASSERT_NE(file, nullptr);
  profile->print_notes(file);
  std::rewind(file);
  char line[400] = {};
  ASSERT_NE(std::fgets(line, sizeof line, file), nullptr);
  std::fclose(file);
  EXPECT_NE(std::string(line).find("1 start-up watchdog expiry cleared (last node 1)"),
            std::string::npos)
      << line;
}

// --- The enable check on 0.6 -----------------------------------------------------------------

// Frames of the writes until a fault or closed loop: whether Set_Axis_State 8 was among them.
bool closed_loop_requested(const std::vector<std::string>& frames) {
  for (const std::string& f : frames) {
    if (f == "027#08000000" || f == "047#08000000") return true;
  }
  return false;
}

TEST_P(OdriveProfile06Test, WatchdogOffIsRefused) {
  make();
  beat(1);
  advance(10);
  AxisAnswers off;
  off.enable_watchdog = "00C9000000000000";
  enable_through_checks({}, off);
  const DriveInputs in = profile->poll(now);
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 201U);  // the endpoint that failed
  EXPECT_EQ(in.fault_node, 2);
  EXPECT_FALSE(in.ready);
  EXPECT_NE(profile->notes().refusal, nullptr);
  EXPECT_EQ(profile->notes().refusal_endpoint, 201);
  EXPECT_FALSE(closed_loop_requested(out.take()));
  write(enabled());
  EXPECT_FALSE(closed_loop_requested(out.take()));
}

TEST_P(OdriveProfile06Test, WatchdogTimeoutLongerThanDerivedIsRefused) {
  make();
  beat(1);
  advance(10);
  AxisAnswers slow;
  slow.watchdog_timeout = "00C80000CDCC4C3E";  // 0.2 s > 70 ms at a 10 ms period
  enable_through_checks(slow, {});
  const DriveInputs in = profile->poll(now);
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 200U);
  EXPECT_EQ(in.fault_node, 1);
  EXPECT_EQ(std::bit_cast<float>(profile->notes().refusal_value_bits), 0.2F);
  EXPECT_FALSE(closed_loop_requested(out.take()));
}

TEST_P(OdriveProfile06Test, WatchdogTimeoutBoundFollowsTheLoopPeriod) {
  config.loop.period_ms = 30;  // 5 * 30 + 50 = 200 ms: 0.2 s passes
  config.timeouts.odometry_ms = 90;
  config.timeouts.drive_status_ms = 200;
  make();
  beat(1);
  advance(10);
  AxisAnswers slow;
  slow.watchdog_timeout = "00C80000CDCC4C3E";
  enable_through_checks(slow, slow);
  EXPECT_EQ(profile->poll(now).fault, DriveFault::none);
  EXPECT_TRUE(closed_loop_requested(out.take()));
}

TEST_P(OdriveProfile06Test, VelLimitNotTakenIsRefused) {
  make();
  beat(1);
  advance(10);
  AxisAnswers untouched;
  untouched.vel_limit = "0084010000000040";  // 2.0: ODrive's default, not what Set_Limits sent
  enable_through_checks(untouched, {});
  const DriveInputs in = profile->poll(now);
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 388U);
  EXPECT_FALSE(closed_loop_requested(out.take()));
}

TEST_P(OdriveProfile06Test, VelLimitDisabledIsRefused) {
  make();
  beat(1);
  advance(10);
  AxisAnswers no_limit;
  no_limit.enable_vel_limit = "0079010000000000";
  enable_through_checks({}, no_limit);
  const DriveInputs in = profile->poll(now);
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 377U);
  EXPECT_EQ(in.fault_node, 2);
}

TEST_P(OdriveProfile06Test, EndpointIdsAreConfigKeys) {
  config.drive.odrive_endpoint_enable_watchdog = 1000;  // 0x03E8
  make();
  beat(1);
  advance(10);
  write(enabled());
  advance(10);
  out.frames.clear();
  write(enabled());
  const auto sent = out.take();
  ASSERT_GE(sent.size(), 1U);
  EXPECT_EQ(sent[0], "024#00E8030000000000");
}

TEST_P(OdriveProfile06Test, NoReplyIsSdoTimeoutAndTheReadsAreRepeated) {
  make();
  beat(1);
  advance(10);
  write(enabled());
  advance(10);
  write(enabled());  // the reads
  feed(frame("020#0206020000060A00"));
  feed(frame("040#0206020000060A00"));
  answer(1);
  for (const char* r : {"045#00C9000001000000", "045#00C80000CDCCCC3D", "045#0079010001000000"}) {
    feed(frame(r));  // node 2 never answers vel_limit
  }
  out.frames.clear();
  int repeats = 0;
  for (int i = 0; i < 19; ++i) {
    beat(1);
    EXPECT_EQ(advance(100).fault, DriveFault::none);
    write(enabled());
    for (const std::string& f : out.take()) {
      if (f == "044#0084010000000000") ++repeats;
    }
  }
  EXPECT_GE(repeats, 15);  // every 100 ms
  beat(1);
  const DriveInputs in = advance(100);  // 2 s after the enable
  EXPECT_EQ(in.fault, DriveFault::sdo_timeout);
  EXPECT_EQ(in.fault_code, 388U);
  EXPECT_EQ(in.fault_node, 2);
}

TEST_P(OdriveProfile06Test, GetVersionIsLoggedAndAnotherVersionIsRefused) {
  make();
  beat(1);
  advance(10);
  write(DriveSetpoint{});
  const auto sent = out.take();
  EXPECT_EQ(std::count(sent.begin(), sent.end(), "020#R"), 1);
  EXPECT_EQ(std::count(sent.begin(), sent.end(), "040#R"), 1);
  write(DriveSetpoint{});
  EXPECT_EQ(out.take().size(), 2U);  // requested once
  feed(frame("020#0206020000060A00"));
  feed(frame("040#0206020000060B00"));  // firmware 0.6.11: the IDs may name other values
  const DriveInputs in = advance(10);
  EXPECT_TRUE(profile->notes().version_seen[kLeft]);
  EXPECT_EQ(profile->notes().version[kRight].fw, (std::array<std::uint8_t, 3>{0, 6, 11}));
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 0x00060BU);
  EXPECT_EQ(in.fault_node, 2);
  std::FILE* file = std::tmpfile();
  ASSERT_NE(file, nullptr);
  profile->print_notes(file);
  std::rewind(file);
  std::string text;
  char line[400];
  while (std::fgets(line, sizeof line, file) != nullptr) text += line;
  std::fclose(file);
  EXPECT_NE(text.find("odrive node 1: firmware 0.6.10, hardware 6.2.0"), std::string::npos) << text;
  EXPECT_NE(text.find("odrive node 2: firmware 0.6.11"), std::string::npos) << text;
  EXPECT_NE(text.find("odrive node 2 refused: Get_Version"), std::string::npos) << text;
}

TEST_P(OdriveProfile06Test, AnAxisInClosedLoopByItselfIsNotEnabledWithoutTheCheck) {
  make();
  beat(8);  // e.g. startup_closed_loop_control = True
  advance(10);
  write(enabled());
  advance(10);
  write(enabled());  // reads, no answers
  beat(8);
  EXPECT_FALSE(advance(10).ready);
}

// --- No heap after construction --------------------------------------------------------------

struct FixedSink final : FrameSink {
  std::array<CanFrame, 32> frames{};
  std::size_t count = 0;
  bool send(const CanFrame& f) override {
    if (count < frames.size()) frames[count++] = f;
    return true;
  }
};

TEST_P(OdriveProfileTest, PollWriteOnFrameAllocateNothing) {
  OdriveProfile& p = make();
  FixedSink sink;
  const std::uint32_t watchdog = is_v06(GetParam()) ? 0x01000000U : 0x800U;
  const CanFrame hb_idle[2] = {heartbeat(1, 0, 1), heartbeat(2, 0, 1)};
  const CanFrame hb_closed[2] = {heartbeat(1, 0, 8), heartbeat(2, 0, 8)};
  const CanFrame hb_error = heartbeat(1, 0x40U, 1);
  const CanFrame hb_startup = heartbeat(2, watchdog, 1);
  const CanFrame est[2] = {estimates(1, 1.0F, 0.5F), estimates(2, -1.0F, -0.5F)};
  std::vector<CanFrame> replies;
  for (std::uint32_t node : {1U, 2U}) {
    const AxisAnswers a;
    for (const std::string* r :
         {&a.enable_watchdog, &a.watchdog_timeout, &a.enable_vel_limit, &a.vel_limit}) {
      replies.push_back(frame(id_of(node, 0x05) + *r));
    }
    replies.push_back(frame(id_of(node, 0x00) + a.version));
  }
  int ready_cycles = 0;
  int fault_cycles = 0;
  tclf::test::AllocationCounter counter;
  for (int i = 0; i < 20'000; ++i) {
    const int phase = i % 2000;
    now += 10 * kMs;
    const bool closed = phase >= 20 && phase < 1500;
    for (const CanFrame& f : closed ? hb_closed : hb_idle) p.on_frame(f, now);
    if (i == 1) p.on_frame(hb_startup, now);
    if (phase == 1200) p.on_frame(hb_error, now);
    if (phase >= 12 && phase < 20) {
      for (const CanFrame& f : replies) p.on_frame(f, now);
    }
    for (const CanFrame& f : est) p.on_frame(f, now);
    const DriveInputs in = p.poll(now);
    ready_cycles += in.ready ? 1 : 0;
    fault_cycles += in.fault != DriveFault::none ? 1 : 0;
    DriveSetpoint s = enabled(1.0, -1.0);
    s.enable = phase >= 10 && phase < 1800 && in.fault == DriveFault::none;
    s.quick_stop = in.fault != DriveFault::none && phase < 1900;
    s.estop = s.quick_stop;
    s.fault_reset = phase == 1900;
    sink.count = 0;
    configure_if_unconfigured(p, now);  // as the loop's read and write stages
    drive_lifecycle(p, s, now);
    p.write_cycle(s.wheel_radps, now, sink);
    (void)p.as_applied(s.wheel_radps);
  }
  EXPECT_EQ(counter.count(), 0U) << "OdriveProfile allocated on the heap";
  EXPECT_GT(ready_cycles, 10'000);
  EXPECT_GT(fault_cycles, 0);
  EXPECT_EQ(p.notes().startup_watchdog_clears, 1U);
}

}  // namespace
}  // namespace tclf::firmware::drive
