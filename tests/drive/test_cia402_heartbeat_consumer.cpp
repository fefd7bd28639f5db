// The heartbeat consumer (heartbeat_consumer.hpp) alone. CiA 301 v4.2 §7.2.8.3.2: the heartbeat
// of node n is 0x700 + n, one byte, the NMT state: 00 boot-up, 04 stopped, 05 operational,
// 7F pre-operational (bit 7: the node guarding toggle, not part of the state).
#include <gtest/gtest.h>

#include "cia402_fake_node.hpp"
#include "tclf/firmware/drive/heartbeat_consumer.hpp"

namespace tclf::firmware::drive::canopen {
namespace {

using test::kMs;
using test::parse;
using HeartbeatEvent = HeartbeatConsumer::Event;
using State = HeartbeatConsumer::State;

HeartbeatConsumer consumer() {
  HeartbeatConsumer c;
  c.setup(3, 300 * kMs);
  return c;
}

TEST(Cia402HeartbeatConsumer, ReportsBootUpAndNmtStates) {
  HeartbeatConsumer c = consumer();
  EXPECT_EQ(c.cob_id(), 0x703u);
  EXPECT_FALSE(c.received());
  EXPECT_EQ(c.on_frame(parse("703#00"), 0), HeartbeatEvent::boot_up);
  EXPECT_TRUE(c.boot_up_seen());
  EXPECT_EQ(c.on_frame(parse("703#7F"), 10 * kMs), HeartbeatEvent::heartbeat);
  EXPECT_EQ(c.nmt_state(), kNmtPreOperational);
  EXPECT_FALSE(c.operational_seen());
  EXPECT_EQ(c.on_frame(parse("703#85"), 20 * kMs), HeartbeatEvent::heartbeat);  // toggle bit set
  EXPECT_EQ(c.nmt_state(), kNmtOperational);
  EXPECT_TRUE(c.operational_seen());
  EXPECT_EQ(c.last_ns(), 20 * kMs);
  EXPECT_EQ(c.on_frame(parse("703#"), 30 * kMs), HeartbeatEvent::bad_frame);
  EXPECT_EQ(c.last_ns(), 20 * kMs);  // a bad frame is no heartbeat
}

TEST(Cia402HeartbeatConsumer, UnarmedNeverTimesOut) {
  HeartbeatConsumer c = consumer();
  EXPECT_EQ(c.state(), State::unarmed);
  EXPECT_EQ(c.process(10'000 * kMs), HeartbeatEvent::none);
  EXPECT_FALSE(c.fresh(0));
}

TEST(Cia402HeartbeatConsumer, ArmedTimesOutOnceAfterTheTimeout) {
  HeartbeatConsumer c = consumer();
  c.on_frame(parse("703#00"), 0);
  c.arm(100 * kMs);  // the timeout runs from arm(): 0x1017 was just written
  EXPECT_FALSE(c.boot_up_seen());
  EXPECT_TRUE(c.fresh(100 * kMs));
  EXPECT_EQ(c.process(400 * kMs), HeartbeatEvent::none);  // exactly the timeout: still fine
  c.on_frame(parse("703#7F"), 350 * kMs);
  EXPECT_EQ(c.process(650 * kMs), HeartbeatEvent::none);
  EXPECT_EQ(c.process(651 * kMs), HeartbeatEvent::timed_out);
  EXPECT_EQ(c.state(), State::timed_out);
  EXPECT_FALSE(c.fresh(651 * kMs));
  EXPECT_EQ(c.process(700 * kMs), HeartbeatEvent::none);  // reported once
  // A heartbeat after the timeout does not re-arm by itself; arm() does.
  c.on_frame(parse("703#05"), 710 * kMs);
  EXPECT_EQ(c.state(), State::timed_out);
  c.arm(720 * kMs);
  EXPECT_EQ(c.state(), State::active);
  c.disarm();
  EXPECT_EQ(c.process(10'000 * kMs), HeartbeatEvent::none);
}

TEST(Cia402HeartbeatConsumer, ForgetOperationalBeforeANewStart) {
  HeartbeatConsumer c = consumer();
  c.arm(0);
  c.on_frame(parse("703#05"), 10 * kMs);
  EXPECT_TRUE(c.operational_seen());
  c.forget_operational();
  EXPECT_FALSE(c.operational_seen());
  EXPECT_TRUE(c.armed());
}

}  // namespace
}  // namespace tclf::firmware::drive::canopen
