// tclf-supervisor status: golden frames (bytes worked out by hand from messages.hpp, CRC-8 SAE
// J1850 computed independently of the codec) decode to the expected text, with fault and status
// flags named from the fault table.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <string>

#include "tclf/protocol/protocol.hpp"
#include "tclf/supervisor/status_text.hpp"

namespace tclf::supervisor {
namespace {

hal::CanFrame frame(std::uint32_t id, const std::array<std::uint8_t, 8>& data) {
  hal::CanFrame f;
  f.id = id;
  f.dlc = 8;
  f.data = data;
  return f;
}

// FAULT, flags odometry_timeout (bit 16), estop (21), can_bus (25), outside region (28),
// e2e_error_count 7, overrun_count 1, dropped_log_count 2, challenge 0xBEEF, counter 4.
const hal::CanFrame kStatus = frame(0x200, {0xCE, 0x34, 0x21, 0x12, 0x07, 0x21, 0xEF, 0xBE});
// e = (0.25 m, -1.5 m, 0.1234 rad), counter 5.
const hal::CanFrame kError = frame(0x300, {0x88, 0x05, 0xFA, 0x00, 0x24, 0xFA, 0xD2, 0x04});
// mu 0.5, V 19.52, G -32, counter 6; and mu, V not available, counter 7.
const hal::CanFrame kLyapunov = frame(0x380, {0xB6, 0x06, 0x88, 0x13, 0xA0, 0x07, 0x00, 0x83});
const hal::CanFrame kLyapunovNa = frame(0x380, {0x6F, 0x07, 0x00, 0x80, 0xFF, 0xFF, 0x00, 0x83});
// FirmwareVersion 1.2.3, git f517f0e1 dirty, config 0x89abcdef (pages 0, 1, 2; counters 8..10).
const std::array<hal::CanFrame, 3> kVersion = {
    frame(0x480, {0x84, 0x08, 0x01, 0x02, 0x03, 0x00, 0x00, 0x00}),
    frame(0x480, {0x27, 0x19, 0x03, 0x00, 0xE1, 0xF0, 0x17, 0xF5}),
    frame(0x480, {0x6A, 0x2A, 0xEF, 0xCD, 0xAB, 0x89, 0x00, 0x00})};

// ReferenceStatus: runtime reference 0xC0FFEE, 12.34 s in, 700 s left (saturated), request 70000
// refused as replace_too_far (pages 0, 1, 2; counters 1..3; the golden frames of
// test_protocol_codec).
const std::array<hal::CanFrame, 3> kReference = {
    frame(0x280, {0x18, 0x01, 0x05, 0x3D, 0xD2, 0x04, 0xFF, 0xFF}),
    frame(0x280, {0x46, 0x12, 0x05, 0x3D, 0x70, 0x11, 0x01, 0x00}),
    frame(0x280, {0xDE, 0x23, 0x05, 0x3D, 0xEE, 0xFF, 0xC0, 0x00})};

constexpr const char* kStatusText =
    "state=FAULT faults=odometry_timeout/odometry_lost,estop,bus_off "
    "status=outside_certified_region e2e_errors=7 overruns=1 dropped_log=2 challenge=0xBEEF";

TEST(SupervisorStatus, AGoldenControllerStatusNamesItsFlagsFromTheFaultTable) {
  const auto decoded = protocol::decode_controller_status(kStatus);
  ASSERT_TRUE(decoded) << protocol::to_string(decoded.error());
  EXPECT_EQ(format_status(decoded->msg), kStatusText);
}

TEST(SupervisorStatus, EveryFlagOnTheBusHasTheNameOfItsFaultTableRows) {
  for (const protocol::FaultInfo& row : protocol::kFaultTable) {
    if (!protocol::on_bus(row)) continue;
    const std::string names = flag_names(static_cast<unsigned>(row.bus_bit));
    EXPECT_NE(names.find(row.name), std::string::npos) << row.name << " -> " << names;
  }
  EXPECT_EQ(flag_names(protocol::kBusFlagOther), "other");
  EXPECT_EQ(fault_names(0), "none");
  EXPECT_EQ(
      fault_names(protocol::controller_fault::nonfinite | protocol::controller_fault::trajectory),
      "non_finite,trajectory");
  EXPECT_EQ(status_names(protocol::controller_status_flag::outside_certified_region),
            "outside_certified_region");
}

TEST(SupervisorStatus, OneLinePerStatusWithTheLatestTelemetry) {
  StatusMonitor monitor;
  EXPECT_FALSE(monitor.feed(kError));
  EXPECT_FALSE(monitor.feed(kLyapunov));
  const auto line = monitor.feed(kStatus);
  ASSERT_TRUE(line);
  EXPECT_EQ(line->kind, StatusMonitor::Line::status);
  // Appended, not operator+ on a temporary: GCC 12 at -O2 reports a false -Warray-bounds there.
  std::string expected(kStatusText);
  expected.append(" e1=0.250 m e2=-1.500 m e3=0.1234 rad mu=0.5000 V=19.52 G=-32.000");
  EXPECT_EQ(line->text, expected);
  EXPECT_FALSE(monitor.feed(kLyapunovNa));
  const auto again = monitor.feed(kStatus);
  ASSERT_TRUE(again);
  EXPECT_NE(again->text.find("mu=n/a V=n/a G=-32.000"), std::string::npos) << again->text;
}

TEST(SupervisorStatus, TheVersionLineComesOnceTheSetIsCompleteAndAgainOnlyWhenItChanges) {
  StatusMonitor monitor;
  EXPECT_FALSE(monitor.feed(kVersion[1]));
  EXPECT_FALSE(monitor.feed(kVersion[2]));
  EXPECT_FALSE(monitor.has_version());
  const auto line = monitor.feed(kVersion[0]);
  ASSERT_TRUE(line);
  EXPECT_EQ(line->kind, StatusMonitor::Line::version);
  EXPECT_EQ(line->text, "version=1.2.3 git=f517f0e1-dirty config=0x89abcdef");
  EXPECT_TRUE(monitor.has_version());
  for (const hal::CanFrame& f : kVersion) EXPECT_FALSE(monitor.feed(f));  // the same set again
  protocol::FirmwareVersion changed;
  changed.page = protocol::VersionPage::config;
  changed.config_hash = 0x1234;
  const auto updated = monitor.feed(protocol::encode(changed, 11));
  ASSERT_TRUE(updated);
  EXPECT_EQ(updated->text, "version=1.2.3 git=f517f0e1-dirty config=0x00001234");
}

TEST(SupervisorStatus, TheReferenceLineComesOnceTheSetIsCompleteAndAgainOnlyWithNews) {
  StatusMonitor monitor;
  EXPECT_FALSE(monitor.feed(kReference[1]));
  EXPECT_FALSE(monitor.feed(kReference[2]));
  EXPECT_FALSE(monitor.has_reference());
  const auto line = monitor.feed(kReference[0]);
  ASSERT_TRUE(line);
  EXPECT_EQ(line->kind, StatusMonitor::Line::reference);
  EXPECT_EQ(line->text,
            "reference=runtime id=12648430 t=12.34 s remaining>=655.35 s last_sequence=70000 "
            "last_refusal=replace_too_far (this request: Replace: the chair is farther than "
            "[envelope] replace_distance_m from the start)");
  EXPECT_TRUE(monitor.has_reference());
  // Progress alone is no news.
  protocol::ReferenceReport report;
  report.runtime_active = true;
  report.last_refused = true;
  report.last_refusal = ReferenceReason::replace_too_far;
  report.t_s = 13.0;
  report.last_sequence = 70000;
  report.active_id = 0xC0FFEEU;
  EXPECT_FALSE(monitor.feed(
      protocol::encode(protocol::reference_page(report, protocol::ReferencePage::progress), 4)));
  // The next request accepted: the earlier refusal stays, as an earlier request's.
  report.last_refused = false;
  report.last_sequence = 70001;
  const auto updated = monitor.feed(
      protocol::encode(protocol::reference_page(report, protocol::ReferencePage::request), 5));
  ASSERT_TRUE(updated);
  EXPECT_NE(updated->text.find("last_sequence=70001 last_refusal=replace_too_far (an earlier "
                               "request: "),
            std::string::npos)
      << updated->text;
}

// Every refusal code decodes to its name and what to do about it.
TEST(SupervisorStatus, EveryRefusalReasonPrintsItsNameAndAction) {
  for (const ReferenceReasonInfo& info : kReferenceReasons) {
    protocol::ReferenceReport report;
    report.last_refused = true;
    report.last_refusal = info.reason;
    const std::string text = format_reference(report);
    EXPECT_NE(text.find(std::string("last_refusal=") + info.name), std::string::npos) << text;
    if (info.reason != ReferenceReason::ok) {
      EXPECT_NE(text.find(info.action), std::string::npos) << text;
    }
  }
  EXPECT_EQ(format_reference({}),
            "reference=config t=0.00 s remaining=0.00 s last_sequence=0 last_refusal=ok");
}

// The localization page's counters, once there are any, with the refusal's name.
TEST(SupervisorStatus, TheReferenceLineCarriesTheLocalizationCounters) {
  protocol::ReferenceReport report;
  report.loc_accepted = 12;
  report.loc_refused = 2;
  report.loc_refused_in_row = 1;
  report.loc_last_refusal = 6;
  EXPECT_EQ(format_reference(report),
            "reference=config t=0.00 s remaining=0.00 s last_sequence=0 last_refusal=ok "
            "localization: accepted=12 refused=2 in_row=1 last_refusal=jump_too_large");
}

TEST(SupervisorStatus, AnUnknownGitRevisionSaysSo) {
  protocol::FirmwareIdentity identity;
  identity.major = 0;
  identity.minor = 1;
  identity.config_hash = 0xABCDEF01;
  EXPECT_EQ(format_identity(identity), "version=0.1.0 git=unknown config=0xabcdef01");
}

TEST(SupervisorStatus, BadFramesAreCountedNotPrinted) {
  StatusMonitor monitor;
  hal::CanFrame corrupt = kStatus;
  corrupt.data[3] ^= 0x01;
  EXPECT_FALSE(monitor.feed(corrupt));
  EXPECT_EQ(monitor.bad_frames(), 1U);
}

}  // namespace
}  // namespace tclf::supervisor
