// The EMCY consumer (emcy_consumer.hpp) alone. CiA 301 v4.2 §7.2.7.3.1: 0x080 + node ID, bytes
// 0-1 the error code LE, byte 2 the error register 0x1001, bytes 3-7 manufacturer specific;
// error code 0000 = error reset or no error.
#include <gtest/gtest.h>

#include <array>

#include "cia402_fake_node.hpp"
#include "tclf/firmware/drive/emcy_consumer.hpp"

namespace tclf::firmware::drive::canopen {
namespace {

using test::kMs;
using test::parse;
using EmcyEvent = EmcyConsumer::Event;

TEST(Cia402EmcyConsumer, ErrorThenErrorReset) {
  EmcyConsumer c;
  c.setup(2);
  EXPECT_EQ(c.cob_id(), 0x082u);
  EXPECT_EQ(c.state(), EmcyConsumer::State::no_error);
  // 0x8130 "life guard error or heartbeat error" (monitoring, communication), register 0x11
  // (generic | communication), manufacturer bytes 01 02 03 04 05.
  EXPECT_EQ(c.on_frame(parse("082#3081110102030405"), 5 * kMs), EmcyEvent::error);
  EXPECT_EQ(c.state(), EmcyConsumer::State::error);
  EXPECT_EQ(c.last().error_code, 0x8130);
  EXPECT_EQ(c.last().error_register, 0x11);
  EXPECT_EQ(c.last().manufacturer, (std::array<std::uint8_t, 5>{1, 2, 3, 4, 5}));
  EXPECT_EQ(c.last().stamp_ns, 5 * kMs);
  EXPECT_STREQ(emcy_to_string(c.last().error_code), "communication");
  EXPECT_EQ(c.on_frame(parse("082#0000000000000000"), 6 * kMs), EmcyEvent::error_reset);
  EXPECT_EQ(c.state(), EmcyConsumer::State::no_error);
  EXPECT_EQ(c.received(), 2u);
}

TEST(Cia402EmcyConsumer, ShortFramesAreBadOrPartial) {
  EmcyConsumer c;
  c.setup(1);
  EXPECT_EQ(c.on_frame(parse("081#10"), 0), EmcyEvent::bad_frame);
  EXPECT_EQ(c.received(), 0u);
  // Two bytes: the code; the register and manufacturer bytes read 0.
  EXPECT_EQ(c.on_frame(parse("081#1023"), 0), EmcyEvent::error);
  EXPECT_EQ(c.last().error_code, 0x2310);
  EXPECT_EQ(c.last().error_register, 0);
}

}  // namespace
}  // namespace tclf::firmware::drive::canopen
