// The SDO configuration sequencer (cia402_config_sequencer.hpp) alone, on hand-made plans and a
// scripted fake node 4 (requests 0x604, answers 0x584). Golden frames by hand from CiA 301
// v4.2 §7.2.4.3 (see test_cia402_sdo_client.cpp for the command bytes).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cia402_fake_node.hpp"
#include "tclf/firmware/drive/cia402_config_sequencer.hpp"

namespace tclf::firmware::drive::cia402 {
namespace {

using test::FakeNode;
using test::kMs;
using test::Recorder;
using SequencerEvent = ConfigSequencer::Event;
using Kind = SequencerFailure::Kind;

constexpr ConfigRow kAccel{.index = 0x6083, .name = "profile acceleration"};
constexpr ConfigRow kQuickStopDecel{.index = 0x6085,
                                    .transfer = Transfer::write_verify,
                                    .check = Check::equal,
                                    .name = "quick stop deceleration"};
constexpr ConfigRow kQuickStopOption{.index = 0x605A, .size = 2, .name = "quick stop option"};
constexpr ConfigRow kMaxSpeed{.index = 0x6080,
                              .transfer = Transfer::write_verify,
                              .check = Check::at_most,
                              .name = "max motor speed"};
constexpr ConfigRow kModeDisplay{.index = 0x6061,
                                 .size = 1,
                                 .transfer = Transfer::read_expect,
                                 .check = Check::equal,
                                 .name = "modes of operation display"};
constexpr ConfigRow kConsumer{.index = 0x1016,
                              .sub_index = 0x01,
                              .transfer = Transfer::write_verify,
                              .refusal = Refusal::monitoring,
                              .check = Check::equal,
                              .name = "consumer heartbeat time"};
constexpr ConfigRow kDeadline{.index = 0x1400,
                              .sub_index = 0x05,
                              .size = 2,
                              .transfer = Transfer::write_verify,
                              .refusal = Refusal::deadline,
                              .check = Check::equal,
                              .name = "RPDO1 event timer"};
constexpr ConfigRow pdo_off(std::uint16_t index) { return pdo_off_row(index, "PDO COB-ID"); }
constexpr ConfigRow kRpdo2Off = pdo_off(0x1401);
constexpr ConfigRow kRpdo3Off = pdo_off(0x1402);
constexpr ConfigRow kTpdo2Off = pdo_off(0x1801);

// The sequencer against the fake node, lock-step every 10 ms: process (frames out), the node
// answers, on_response. Collects the requests and the events.
struct Walk {
  explicit Walk(std::vector<PlannedStep> plan, bool allow_unmonitored = false) {
    node.id = 4;
    seq.setup(4, plan, 100 * kMs, 2, allow_unmonitored);
    seq.start();
  }
  // Runs until the walk ends (or max_cycles); returns the last event.
  SequencerEvent run(int max_cycles = 100) {
    SequencerEvent last = SequencerEvent::none;
    for (int i = 0; i < max_cycles && seq.state() == ConfigSequencer::State::running; ++i) {
      Recorder out;
      const SequencerEvent e = seq.process(now, out);
      if (e != SequencerEvent::none) last = e;
      for (std::size_t k = 0; k < out.count; ++k) {
        requests.push_back(test::text(out.frames[k]));
        hal::CanFrame resp;
        if (!answers || !node.answer(out.frames[k], resp)) continue;
        const SequencerEvent r = seq.on_response(resp, now);
        if (r != SequencerEvent::none) last = r;
      }
      now += 10 * kMs;
    }
    return last;
  }
  ConfigSequencer seq;
  FakeNode node;
  bool answers = true;
  hal::TimeNs now = 0;
  std::vector<std::string> requests;
};

TEST(Cia402ConfigSequencer, WritesAndReadsBackOneRequestAtATime) {
  Walk w({{&kAccel, 126}, {&kQuickStopDecel, 126}, {&kQuickStopOption, 2}});
  EXPECT_EQ(w.run(), SequencerEvent::finished);
  EXPECT_EQ(w.requests, (std::vector<std::string>{
                            "604#238360007E000000",  // 0x6083 = 126, UNSIGNED32
                            "604#238560007E000000",  // 0x6085 = 126
                            "604#4085600000000000",  // read 0x6085 back
                            "604#2B5A600002000000",  // 0x605A = 2, INTEGER16
                        }));
  EXPECT_EQ(w.seq.state(), ConfigSequencer::State::done);
  EXPECT_EQ(w.seq.outcome(0), StepOutcome::written);
  EXPECT_EQ(w.seq.outcome(1), StepOutcome::verified);
  EXPECT_EQ(w.seq.outcome(2), StepOutcome::written);
  EXPECT_EQ(w.seq.outcome_of(0x6085, 0), StepOutcome::verified);
}

TEST(Cia402ConfigSequencer, AReadBackThatDiffersFails) {
  Walk w({{&kQuickStopDecel, 126}, {&kQuickStopOption, 2}});
  w.node.read_back(0x6085, 0, 100);  // the drive clamped it
  EXPECT_EQ(w.run(), SequencerEvent::failed);
  const SequencerFailure& f = w.seq.failure();
  EXPECT_EQ(f.kind, Kind::mismatch);
  EXPECT_EQ(f.step, 0u);
  EXPECT_TRUE(f.upload);
  EXPECT_EQ(f.value, 126u);
  EXPECT_EQ(f.read, 100u);
  EXPECT_EQ(w.requests.size(), 2u);  // nothing after the failed step
}

// A speed limit the drive holds lower than written is still a limit: at_most.
TEST(Cia402ConfigSequencer, ASpeedLimitMayReadBackLowerNeverHigher) {
  Walk lower({{&kMaxSpeed, 2887}});
  lower.node.read_back(0x6080, 0, 2000);
  EXPECT_EQ(lower.run(), SequencerEvent::finished);
  EXPECT_EQ(lower.seq.outcome(0), StepOutcome::verified);
  Walk higher({{&kMaxSpeed, 2887}});
  higher.node.read_back(0x6080, 0, 2888);
  EXPECT_EQ(higher.run(), SequencerEvent::failed);
  EXPECT_EQ(higher.seq.failure().read, 2888u);
}

// 0x6061 may show the new mode a little later: read again after one SDO timeout, up to the
// retries, then fail.
TEST(Cia402ConfigSequencer, ReadExpectRereadsThenFails) {
  Walk w({{&kModeDisplay, 3}});
  w.node.mode_display = 0;
  w.run(5);  // read at 0 ms: 0; re-read due at 100 ms
  EXPECT_EQ(w.requests, std::vector<std::string>{"604#4061600000000000"});
  w.node.mode_display = 3;
  EXPECT_EQ(w.run(), SequencerEvent::finished);
  EXPECT_EQ(w.requests.size(), 2u);
  Walk never({{&kModeDisplay, 3}});
  never.node.mode_display = 1;
  EXPECT_EQ(never.run(), SequencerEvent::failed);
  EXPECT_EQ(never.requests.size(), 3u);  // 1 + sdo_retries re-reads
  EXPECT_EQ(never.seq.failure().kind, Kind::mismatch);
  EXPECT_EQ(never.seq.failure().read, 1u);
}

// An unused PDO is switched off by setting bit 31 of the COB-ID it has (read first), absent or
// off already: nothing to write.
TEST(Cia402ConfigSequencer, UnusedPdosAreSwitchedOffByBit31) {
  Walk w({{&kRpdo2Off, canopen::kPdoCobIdInvalid},
          {&kRpdo3Off, canopen::kPdoCobIdInvalid},
          {&kTpdo2Off, canopen::kPdoCobIdInvalid}});
  w.node.preset(0x1401, 0x01, 4, 0x00000304);  // RPDO2 of node 4, valid
  w.node.preset(0x1801, 0x01, 4, 0xC0000284);  // TPDO2 off already (and no RTR)
  EXPECT_EQ(w.run(), SequencerEvent::finished);
  EXPECT_EQ(w.requests, (std::vector<std::string>{
                            "604#4001140100000000",  // read 0x1401:01: 0x00000304
                            "604#2301140104030080",  // write 0x80000304 LE: 04 03 00 80
                            "604#4002140100000000",  // read 0x1402:01: abort 0x06020000
                            "604#4001180100000000",  // read 0x1801:01: 0xC0000284
                        }));
  EXPECT_EQ(w.node.value(0x1401, 0x01), 0x80000304u);
  EXPECT_EQ(w.seq.outcome(0), StepOutcome::written);
  EXPECT_EQ(w.seq.outcome(1), StepOutcome::absent);
  EXPECT_EQ(w.seq.outcome(2), StepOutcome::already_off);
}

TEST(Cia402ConfigSequencer, APdoThatCannotBeSwitchedOffForAnotherReasonFails) {
  Walk w({{&kRpdo2Off, canopen::kPdoCobIdInvalid}});
  w.node.preset(0x1401, 0x01, 4, 0x00000304);
  w.node.script({.index = 0x1401, .sub = 0x01, .abort_code = 0x08000022});  // device state
  EXPECT_EQ(w.run(), SequencerEvent::failed);
  EXPECT_EQ(w.seq.failure().kind, Kind::abort);
  EXPECT_EQ(w.seq.failure().abort_code, 0x08000022u);
}

// The RPDO deadline is optional: "object / sub-index does not exist" is "not supported".
TEST(Cia402ConfigSequencer, AnAbsentRpdoDeadlineIsNotSupportedOtherAbortsFail) {
  for (const std::uint32_t absent : {0x06020000U, 0x06090011U}) {
    Walk w({{&kDeadline, 50}, {&kAccel, 1}});
    w.node.abort(0x1400, 0x05, absent);
    EXPECT_EQ(w.run(), SequencerEvent::finished);
    EXPECT_EQ(w.seq.outcome(0), StepOutcome::absent);
  }
  Walk w({{&kDeadline, 50}});
  w.node.abort(0x1400, 0x05, 0x06090030);
  EXPECT_EQ(w.run(), SequencerEvent::failed);
  Walk allowed({{&kDeadline, 50}}, true);
  allowed.node.abort(0x1400, 0x05, 0x06090030);
  EXPECT_EQ(allowed.run(), SequencerEvent::finished);
  EXPECT_EQ(allowed.seq.outcome(0), StepOutcome::refused);
}

// A monitoring row the drive refuses fails the walk, unless allow_unmonitored says the drive may
// run unmonitored; a missing 0x1016 is no "not supported" for it.
TEST(Cia402ConfigSequencer, ARefusedMonitoringRowFailsUnlessAllowed) {
  Walk required({{&kConsumer, 0x007F0078}, {&kAccel, 1}});
  required.node.abort(0x1016, 0x01, 0x06020000);
  EXPECT_EQ(required.run(), SequencerEvent::failed);
  EXPECT_EQ(required.seq.failure().kind, Kind::abort);
  EXPECT_EQ(required.seq.failure().abort_code, 0x06020000u);
  EXPECT_FALSE(required.seq.failure().upload);
  Walk allowed({{&kConsumer, 0x007F0078}, {&kAccel, 1}}, true);
  allowed.node.read_back(0x1016, 0x01, 0);
  EXPECT_EQ(allowed.run(), SequencerEvent::finished);
  EXPECT_EQ(allowed.seq.outcome(0), StepOutcome::refused);
  EXPECT_EQ(allowed.seq.outcome(1), StepOutcome::written);
  // allow_unmonitored is about monitoring only: a refused limit still fails.
  Walk limit({{&kQuickStopDecel, 126}}, true);
  limit.node.read_back(0x6085, 0, 1);
  EXPECT_EQ(limit.run(), SequencerEvent::failed);
}

// No answer: abort 0x05040000 (00 00 04 05) before each retry, then the walk fails.
TEST(Cia402ConfigSequencer, NoAnswerIsAbortedRetriedThenAFailure) {
  Walk w({{&kAccel, 126}});
  w.answers = false;
  EXPECT_EQ(w.run(), SequencerEvent::failed);
  EXPECT_EQ(w.requests, (std::vector<std::string>{"604#238360007E000000", "604#8083600000000405",
                                                  "604#238360007E000000", "604#8083600000000405",
                                                  "604#238360007E000000", "604#8083600000000405"}));
  EXPECT_EQ(w.seq.failure().kind, Kind::timeout);
  EXPECT_EQ(w.seq.failure().tries, 3);
}

TEST(Cia402ConfigSequencer, StartAgainForgetsTheLastWalk) {
  Walk w({{&kAccel, 126}});
  w.node.abort(0x6083, 0, 0x06090030);
  EXPECT_EQ(w.run(), SequencerEvent::failed);
  w.node.script_count = 0;
  w.seq.start();
  EXPECT_EQ(w.seq.failure().kind, Kind::none);
  EXPECT_EQ(w.run(), SequencerEvent::finished);
}

}  // namespace
}  // namespace tclf::firmware::drive::cia402
