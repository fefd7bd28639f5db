// The CiA 402 power state machine as the master sees it (cia402_power_state_machine.hpp) alone.
// Statusword codings (IEC 61800-7-201 Table "State coding", x = any; bits 4 voltage enabled and
// 9 remote set as a real drive reports them): 0x0250 switch on disabled, 0x0231 ready to switch
// on, 0x0233 switched on, 0x0237 operation enabled, 0x0217 quick stop active, 0x021F fault
// reaction active, 0x0218 fault. Controlwords (Table "Command coding"): 0x06 shutdown, 0x07
// switch on, 0x0F enable operation, 0x02 quick stop, 0x80 fault reset.
#include <gtest/gtest.h>

#include <ios>
#include <utility>

#include "cia402_fake_node.hpp"
#include "tclf/firmware/drive/cia402_power_state_machine.hpp"

namespace tclf::firmware::drive::cia402 {
namespace {

using test::kMs;
using PowerEvent = PowerStateMachine::Event;
using Request = PowerStateMachine::Request;

PowerStateMachine machine() {
  PowerStateMachine m;
  m.setup(
      {.shutdown_ns = 1000 * kMs, .switch_on_ns = 500 * kMs, .enable_operation_ns = 2000 * kMs});
  m.restart(0);
  return m;
}

TEST(Cia402PowerStateMachine, StatuswordDecodingFollowsTheStandardMasks) {
  EXPECT_EQ(decode_statusword(0x0000), PowerState::not_ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0250), PowerState::switch_on_disabled);
  EXPECT_EQ(decode_statusword(0x0231), PowerState::ready_to_switch_on);
  EXPECT_EQ(decode_statusword(0x0233), PowerState::switched_on);
  EXPECT_EQ(decode_statusword(0x0237), PowerState::operation_enabled);
  EXPECT_EQ(decode_statusword(0x0217), PowerState::quick_stop_active);
  EXPECT_EQ(decode_statusword(0x021F), PowerState::fault_reaction_active);
  EXPECT_EQ(decode_statusword(0x0218), PowerState::fault);
  // Bit 5 (quick stop) decides between operation enabled and quick stop active; bits 4, 7..15
  // do not matter.
  EXPECT_EQ(decode_statusword(0xFE37), PowerState::operation_enabled);
  EXPECT_EQ(decode_statusword(0x0061), PowerState::unknown);  // bit 6 with bit 0: undefined
}

TEST(Cia402PowerStateMachine, WalkGivesTheControlwordOfEachState) {
  PowerStateMachine m = machine();
  EXPECT_EQ(m.controlword(Request::enable, true, 0), kCwShutdown);  // unknown: shutdown
  for (const auto& [sw, cw] : {std::pair<std::uint16_t, std::uint16_t>{0x0250, kCwShutdown},
                               {0x0231, kCwSwitchOn},
                               {0x0233, kCwEnableOperation},
                               {0x0237, kCwEnableOperation},
                               {0x0217, kCwShutdown}}) {
    m.on_statusword(sw, 0, false);
    EXPECT_EQ(m.controlword(Request::enable, false, 0), cw) << std::hex << sw;
  }
  EXPECT_EQ(m.controlword(Request::disable, false, 0), kCwShutdown);
  EXPECT_EQ(m.controlword(Request::quick_stop, false, 0), kCwQuickStop);
  EXPECT_EQ(enable_transition(PowerState::ready_to_switch_on).timeout,
            TransitionTimeout::switch_on);
  EXPECT_STREQ(config_key(TransitionTimeout::enable_operation),
               "drive.enable_operation_timeout_ms");
}

TEST(Cia402PowerStateMachine, EachTransitionHasItsOwnTimeout) {
  PowerStateMachine m = machine();
  m.on_statusword(0x0231, 0, true);                 // ready to switch on: switch_on 500 ms
  m.controlword(Request::enable, true, 100 * kMs);  // the walk starts at 100 ms
  EXPECT_EQ(m.process(600 * kMs, true), PowerEvent::none);
  EXPECT_EQ(m.process(601 * kMs, true), PowerEvent::transition_timeout);
  EXPECT_EQ(m.pending_timeout(), TransitionTimeout::switch_on);
  EXPECT_EQ(m.process(601 * kMs, false), PowerEvent::none);  // not walking: no timeout
  m.on_statusword(0x0233, 700 * kMs, true);                  // switched on: enable_operation 2 s
  EXPECT_EQ(m.process(2700 * kMs, true), PowerEvent::none);
  EXPECT_EQ(m.process(2701 * kMs, true), PowerEvent::transition_timeout);
  m.on_statusword(0x0237, 2800 * kMs, true);
  EXPECT_EQ(m.process(100'000 * kMs, true), PowerEvent::none);  // operation enabled: no timeout
  EXPECT_TRUE(m.operation_enabled());
}

TEST(Cia402PowerStateMachine, LeavingOperationEnabledWhileWalkingIsReported) {
  PowerStateMachine m = machine();
  m.on_statusword(0x0237, 0, true);
  EXPECT_EQ(m.on_statusword(0x0250, 10 * kMs, true), PowerEvent::left_operation);  // e.g. STO
  m.on_statusword(0x0237, 20 * kMs, true);
  EXPECT_EQ(m.on_statusword(0x0250, 30 * kMs, false), PowerEvent::none);  // asked for: quick stop
}

TEST(Cia402PowerStateMachine, FaultThenResetEdgeHeldUntilTheFaultBitClears) {
  PowerStateMachine m = machine();
  m.on_statusword(0x0237, 0, true);
  EXPECT_EQ(m.on_statusword(0x0218, 10 * kMs, true), PowerEvent::fault);
  EXPECT_EQ(m.controlword(Request::quick_stop, false, 10 * kMs), kCwQuickStop);
  m.fault_reset(20 * kMs);
  EXPECT_TRUE(m.reset_pending());
  // Bit 7 rises from 0x0002 to 0x0080 and is held, whatever is asked.
  EXPECT_EQ(m.controlword(Request::enable, false, 20 * kMs), kCwFaultReset);
  EXPECT_EQ(m.on_statusword(0x0218, 30 * kMs, true),
            PowerEvent::none);  // still fault: no new event
  EXPECT_EQ(m.on_statusword(0x0250, 40 * kMs, true), PowerEvent::none);
  EXPECT_FALSE(m.reset_pending());
  EXPECT_EQ(m.controlword(Request::enable, false, 40 * kMs), kCwShutdown);
}

TEST(Cia402PowerStateMachine, AFaultThatPersistsAfterTheResetIsReported) {
  PowerStateMachine m = machine();
  m.on_statusword(0x0218, 0, false);
  m.fault_reset(100 * kMs);
  EXPECT_EQ(m.process(1100 * kMs, false), PowerEvent::none);
  EXPECT_EQ(m.process(1101 * kMs, false), PowerEvent::reset_failed);  // shutdown timeout 1 s
  EXPECT_FALSE(m.reset_pending());
  // A reset of a drive without the fault bit sends nothing special.
  PowerStateMachine ok = machine();
  ok.on_statusword(0x0250, 0, false);
  ok.fault_reset(0);
  EXPECT_FALSE(ok.reset_pending());
}

}  // namespace
}  // namespace tclf::firmware::drive::cia402
