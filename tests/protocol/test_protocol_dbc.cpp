// The committed DBC must equal the one generated from kMessages, and decoding our frames with
// the DBC's own signal definitions (a minimal DBC reader below, independent of the codec's
// bit packing) must give what the codec decodes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "tclf/protocol/protocol.hpp"
#include "tclf/protocol/protocol_doc.hpp"

namespace tclf::protocol {
namespace {

std::string read_file(const char* path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct DbcSignal {
  std::string name;
  int start = 0;
  int length = 0;
  bool little_endian = true;
  bool is_signed = false;
  double scale = 1.0;
  double offset = 0.0;
  double minimum = 0.0;
  double maximum = 0.0;
  std::string unit;
  std::string receivers;
  std::string multiplex;  // "", "M" (the page signal) or "m<page>"
};

struct DbcMessage {
  std::uint32_t id = 0;
  std::string name;
  int dlc = 0;
  std::string sender;
  std::vector<DbcSignal> signals;
  long data_id = -1;
  long cycle_ms = -1;
  std::map<std::string, std::map<long, std::string>> values;
};

std::map<std::uint32_t, DbcMessage> parse_dbc(const std::string& text) {
  std::map<std::uint32_t, DbcMessage> messages;
  const std::regex bo(R"(^BO_ (\d+) (\w+): (\d+) (\w+)\s*$)");
  const std::regex sg(
      R"re(^ SG_ (\w+)(?: (M|m\d+))? : (\d+)\|(\d+)@([01])([+-]) \(([^,]+),([^)]+)\) \[([^|]+)\|([^\]]+)\] "([^"]*)" (.+)$)re");
  const std::regex ba(R"re(^BA_ "(\w+)" BO_ (\d+) (-?\d+);$)re");
  const std::regex val(R"(^VAL_ (\d+) (\w+) (.*) ;$)");
  const std::regex val_item(R"re((-?\d+) "([^"]*)")re");
  std::istringstream lines(text);
  std::string line;
  DbcMessage* current = nullptr;
  std::smatch m;
  while (std::getline(lines, line)) {
    if (std::regex_match(line, m, bo)) {
      const auto id = static_cast<std::uint32_t>(std::stoul(m[1]));
      DbcMessage& msg = messages[id];
      msg.id = id;
      msg.name = m[2];
      msg.dlc = std::stoi(m[3]);
      msg.sender = m[4];
      current = &msg;
    } else if (std::regex_match(line, m, sg)) {
      EXPECT_NE(current, nullptr) << line;
      if (current == nullptr) {
        continue;
      }
      DbcSignal s;
      s.name = m[1];
      s.multiplex = m[2];
      s.start = std::stoi(m[3]);
      s.length = std::stoi(m[4]);
      s.little_endian = m[5] == "1";
      s.is_signed = m[6] == "-";
      s.scale = std::stod(m[7]);
      s.offset = std::stod(m[8]);
      s.minimum = std::stod(m[9]);
      s.maximum = std::stod(m[10]);
      s.unit = m[11];
      s.receivers = m[12];
      current->signals.push_back(s);
    } else if (std::regex_match(line, m, ba)) {
      const auto id = static_cast<std::uint32_t>(std::stoul(m[2]));
      if (m[1] == "E2EDataID") {
        messages[id].data_id = std::stol(m[3]);
      } else if (m[1] == "GenMsgCycleTime") {
        messages[id].cycle_ms = std::stol(m[3]);
      }
    } else if (std::regex_match(line, m, val)) {
      const auto id = static_cast<std::uint32_t>(std::stoul(m[1]));
      const std::string items = m[3];
      auto& table = messages[id].values[m[2]];
      for (std::sregex_iterator it(items.begin(), items.end(), val_item), end; it != end; ++it) {
        table[std::stol((*it)[1])] = (*it)[2];
      }
    } else if (line.empty()) {
      current = nullptr;
    }
  }
  return messages;
}

// Intel (little-endian) signal extraction exactly as a DBC tool does it.
double dbc_decode(const DbcSignal& s, const hal::CanFrame& frame, long* raw_out = nullptr) {
  std::uint64_t bits = 0;
  for (int i = 0; i < 8; ++i) {
    bits |= std::uint64_t{frame.data[i]} << (8 * i);
  }
  const std::uint64_t mask = s.length == 64 ? ~0ULL : ((1ULL << s.length) - 1);
  std::uint64_t raw = (bits >> s.start) & mask;
  long value = static_cast<long>(raw);
  if (s.is_signed && ((raw >> (s.length - 1)) & 1U) != 0) {
    value = static_cast<long>(raw | ~mask);
  }
  if (raw_out != nullptr) {
    *raw_out = value;
  }
  return static_cast<double>(value) * s.scale + s.offset;
}

const DbcMessage& committed(std::uint32_t id) {
  static const std::map<std::uint32_t, DbcMessage> messages =
      parse_dbc(read_file(TCLF_PROTOCOL_DBC));
  return messages.at(id);
}

// The signals of a frame as a DBC tool reads them: a multiplexed message's "m<page>" signals
// only in frames whose "M" signal is that page.
std::map<std::string, double> dbc_values(const hal::CanFrame& frame) {
  std::map<std::string, double> out;
  std::string page;
  for (const DbcSignal& s : committed(frame.id).signals) {
    if (s.multiplex == "M") page = "m" + std::to_string(static_cast<long>(dbc_decode(s, frame)));
  }
  for (const DbcSignal& s : committed(frame.id).signals) {
    if (!s.multiplex.empty() && s.multiplex != "M" && s.multiplex != page) continue;
    long raw = 0;
    const double phys = dbc_decode(s, frame, &raw);
    const auto& table = committed(frame.id).values;
    const auto vt = table.find(s.name);
    const bool not_available =
        vt != table.end() && vt->second.contains(raw) && vt->second.at(raw) == "not_available";
    out[s.name] = not_available ? std::nan("") : phys;
  }
  return out;
}

TEST(Dbc, CommittedFileEqualsTheGeneratedOne) {
  const std::string committed_text = read_file(TCLF_PROTOCOL_DBC);
  ASSERT_FALSE(committed_text.empty()) << "cannot read " << TCLF_PROTOCOL_DBC;
  EXPECT_EQ(committed_text, generate_dbc())
      << "firmware/protocol/tclf.dbc is stale: regenerate it with\n"
         "  build/<dir>/firmware/protocol/tclf-protocol-doc --dbc > firmware/protocol/tclf.dbc";
}

TEST(Dbc, EveryMessageAndSignalMatchesTheTable) {
  const auto messages = parse_dbc(read_file(TCLF_PROTOCOL_DBC));
  ASSERT_EQ(messages.size(), kMessages.size());
  for (const MessageInfo& info : kMessages) {
    ASSERT_TRUE(messages.contains(info.can_id)) << info.name;
    const DbcMessage& m = messages.at(info.can_id);
    EXPECT_EQ(m.name, info.name);
    EXPECT_EQ(m.dlc, 8);
    EXPECT_EQ(m.sender, info.sender);
    EXPECT_EQ(m.data_id, info.data_id);
    EXPECT_EQ(m.cycle_ms, static_cast<long>(info.period_ms));
    ASSERT_EQ(m.signals.size(), info.signals.size()) << info.name;
    for (std::size_t i = 0; i < info.signals.size(); ++i) {
      const SignalInfo& t = info.signals[i];
      const DbcSignal& s = m.signals[i];
      EXPECT_EQ(s.name, t.name);
      EXPECT_EQ(s.start, t.start_bit) << t.name;
      EXPECT_EQ(s.length, t.length) << t.name;
      EXPECT_TRUE(s.little_endian);
      EXPECT_EQ(s.is_signed, t.is_signed) << t.name;
      EXPECT_DOUBLE_EQ(s.scale, t.scale) << t.name;
      EXPECT_DOUBLE_EQ(s.offset, t.offset) << t.name;
      EXPECT_DOUBLE_EQ(s.minimum, t.minimum) << t.name;
      EXPECT_DOUBLE_EQ(s.maximum, t.maximum) << t.name;
      EXPECT_EQ(s.unit, t.unit) << t.name;
      EXPECT_EQ(s.receivers, info.receivers);
      EXPECT_EQ(s.multiplex, t.multiplex == kMultiplexor ? std::string("M")
                             : t.multiplex >= 0          ? "m" + std::to_string(t.multiplex)
                                                         : std::string())
          << t.name;
      if (!t.values.empty()) {
        ASSERT_TRUE(m.values.contains(t.name)) << t.name;
        EXPECT_EQ(m.values.at(t.name).size(), t.values.size());
        for (const ValueName& v : t.values) {
          EXPECT_EQ(m.values.at(t.name).at(v.raw), v.name);
        }
      }
    }
  }
}

TEST(Dbc, CrcAndCounterSignalsAreWhereTheCodecPutsThem) {
  AliveCounter counter;
  for (int i = 0; i < 20; ++i) {
    const std::uint8_t c = counter.next();
    const hal::CanFrame f = encode(DriveCommand{0.1 * i, -0.2 * i, true}, c);
    auto v = dbc_values(f);
    EXPECT_EQ(v["alive_counter"], c);
    EXPECT_EQ(v["crc"], e2e_crc(0xA100, f.data));
  }
}

TEST(Dbc, FramesDecodedWithTheDbcMatchTheCodec) {
  {
    const hal::CanFrame f = encode(WheelOdometry{0xFFFFF0, 1234567}, 3);
    const auto d = decode_wheel_odometry(f);
    ASSERT_TRUE(d);
    auto v = dbc_values(f);
    EXPECT_EQ(v["left_ticks"], d->msg.left_ticks);
    EXPECT_EQ(v["right_ticks"], d->msg.right_ticks);
  }
  {
    const hal::CanFrame f = encode(
        DriveStatus{DriveState::enabled, drive_fault::encoder | drive_fault::estop_input, true}, 4);
    auto v = dbc_values(f);
    EXPECT_EQ(v["drive_state"], 1);
    EXPECT_EQ(v["fault_encoder"], 1);
    EXPECT_EQ(v["fault_estop_input"], 1);
    EXPECT_EQ(v["fault_overcurrent"], 0);
    EXPECT_EQ(v["moving"], 1);
  }
  for (const double speed : {-40.0, -32.767, -12.6, -0.0004, 0.0, 0.0006, 1.2345, 12.6, 99.0}) {
    const hal::CanFrame f = encode(DriveCommand{speed, -speed / 2.0, true}, 5);
    const auto d = decode_drive_command(f);
    ASSERT_TRUE(d);
    auto v = dbc_values(f);
    EXPECT_DOUBLE_EQ(v["left_wheel_speed"], d->msg.left_wheel_radps);
    EXPECT_DOUBLE_EQ(v["right_wheel_speed"], d->msg.right_wheel_radps);
    EXPECT_EQ(v["enable"], 1);
  }
  {
    const hal::CanFrame f =
        encode(SupervisorCommand{SupervisorAction::select_trajectory, 42, 0xA5C3}, 6);
    auto v = dbc_values(f);
    EXPECT_EQ(v["action"], 5);
    EXPECT_EQ(v["trajectory_index"], 42);
    EXPECT_EQ(v["challenge"], 0xA5C3);
  }
  {
    ControllerStatus s;
    s.state = ControllerState::fault;
    s.fault_bits = controller_fault::estop | controller_fault::can_bus;
    s.e2e_error_count = 17;
    s.overrun_count = 2;
    s.dropped_log_count = 40;
    s.challenge = 0xF00D;
    const hal::CanFrame f = encode(s, 7);
    const auto d = decode_controller_status(f);
    ASSERT_TRUE(d);
    auto v = dbc_values(f);
    EXPECT_EQ(v["controller_state"], 3);
    EXPECT_EQ(v["fault_estop"], 1);
    EXPECT_EQ(v["fault_can_bus"], 1);
    EXPECT_EQ(v["fault_nonfinite"], 0);
    EXPECT_EQ(v["e2e_error_count"], d->msg.e2e_error_count);
    EXPECT_EQ(v["overrun_count"], d->msg.overrun_count);
    EXPECT_EQ(v["dropped_log_count"], d->msg.dropped_log_count);
    EXPECT_EQ(v["challenge"], 0xF00D);
    EXPECT_EQ(d->msg.challenge, 0xF00D);
  }
  for (const double e : {-50.0, -1.2345, 0.0, 0.0004, 3.0, 50.0}) {
    const hal::CanFrame f = encode(TelemetryError{e, -e, e / 20.0}, 8);
    const auto d = decode_telemetry_error(f);
    ASSERT_TRUE(d);
    auto v = dbc_values(f);
    EXPECT_DOUBLE_EQ(v["e1"], d->msg.e1_m);
    EXPECT_DOUBLE_EQ(v["e2"], d->msg.e2_m);
    EXPECT_DOUBLE_EQ(v["e3"], d->msg.e3_rad);
  }
  {
    const hal::CanFrame f = encode(TelemetryLyapunov{0.731, 19.52, -35.9}, 9);
    const auto d = decode_telemetry_lyapunov(f);
    ASSERT_TRUE(d);
    auto v = dbc_values(f);
    EXPECT_DOUBLE_EQ(v["mu"], d->msg.mu);
    EXPECT_DOUBLE_EQ(v["V"], d->msg.V);
    EXPECT_DOUBLE_EQ(v["G"], d->msg.G);
    const hal::CanFrame na = encode(TelemetryLyapunov{std::nan(""), 1.0, 1.0}, 9);
    EXPECT_TRUE(std::isnan(dbc_values(na)["mu"]));
  }
  {
    const hal::CanFrame f = encode(SimGroundTruth{3.0, -0.25, -3.0}, 10);
    const auto d = decode_sim_ground_truth(f);
    ASSERT_TRUE(d);
    auto v = dbc_values(f);
    EXPECT_DOUBLE_EQ(v["x"], d->msg.x_m);
    EXPECT_DOUBLE_EQ(v["y"], d->msg.y_m);
    EXPECT_DOUBLE_EQ(v["theta"], d->msg.theta_rad);
  }
}

// The multiplexed FirmwareVersion: each page read with the DBC's M/mN signals gives the fields
// the codec put in, and no signal of another page.
TEST(Dbc, FirmwareVersionPagesDecodedWithTheDbcMatchTheCodec) {
  const FirmwareIdentity identity{1, 2, 3, true, true, 0xF517F0E1U, 0x89ABCDEFU};
  const auto pages = version_frames(identity);
  std::uint8_t counter = 0;
  std::vector<std::map<std::string, double>> decoded;
  for (const FirmwareVersion& page : pages) {
    decoded.push_back(dbc_values(encode(page, counter++)));
  }
  ASSERT_EQ(decoded.size(), 3U);
  EXPECT_EQ(decoded[0].at("page"), 0);
  EXPECT_EQ(decoded[0].at("version_major"), 1);
  EXPECT_EQ(decoded[0].at("version_minor"), 2);
  EXPECT_EQ(decoded[0].at("version_patch"), 3);
  EXPECT_FALSE(decoded[0].contains("git_hash"));
  EXPECT_EQ(decoded[1].at("page"), 1);
  EXPECT_EQ(decoded[1].at("git_known"), 1);
  EXPECT_EQ(decoded[1].at("git_dirty"), 1);
  EXPECT_EQ(decoded[1].at("git_hash"), 0xF517F0E1U);
  EXPECT_FALSE(decoded[1].contains("version_major"));
  EXPECT_EQ(decoded[2].at("page"), 2);
  EXPECT_EQ(decoded[2].at("config_hash"), 0x89ABCDEFU);
  EXPECT_FALSE(decoded[2].contains("git_hash"));
  EXPECT_EQ(decoded[2].at("alive_counter"), 2);
}

// The multiplexed ReferenceStatus: each page read with the DBC gives what the codec decodes, and
// every refusal code has its name in the DBC's value table.
TEST(Dbc, ReferenceStatusPagesDecodedWithTheDbcMatchTheCodec) {
  ReferenceReport report;
  report.runtime_active = true;
  report.staged = true;
  report.last_refusal = ReferenceReason::stale_sequence;
  report.t_s = 3.21;
  report.remaining_s = 1000.0;
  report.last_sequence = 0xFFFFFFF0U;
  report.active_id = 42;
  report.loc_accepted = 65535;
  report.loc_refused = 200;
  report.loc_refused_in_row = 31;
  report.loc_last_refusal = 6;
  std::uint8_t counter = 0;
  std::vector<std::map<std::string, double>> decoded;
  for (const ReferenceStatus& page : reference_frames(report)) {
    const hal::CanFrame f = encode(page, counter++);
    ASSERT_TRUE(decode_reference_status(f));
    decoded.push_back(dbc_values(f));
  }
  ASSERT_EQ(decoded.size(), 4U);
  for (std::size_t i = 0; i < decoded.size(); ++i) {
    EXPECT_EQ(decoded[i].at("page"), static_cast<double>(i));
    EXPECT_EQ(decoded[i].at("runtime_active"), 1);
    EXPECT_EQ(decoded[i].at("staged"), 1);
    EXPECT_EQ(decoded[i].at("last_refused"), 0);
    EXPECT_EQ(decoded[i].at("last_refusal"), 69);
  }
  EXPECT_DOUBLE_EQ(decoded[0].at("progress"), 3.21);
  EXPECT_DOUBLE_EQ(decoded[0].at("remaining"), 655.35);
  EXPECT_FALSE(decoded[0].contains("last_sequence"));
  EXPECT_EQ(decoded[1].at("last_sequence"), 0xFFFFFFF0U);
  EXPECT_FALSE(decoded[1].contains("active_id"));
  EXPECT_EQ(decoded[2].at("active_id"), 42);
  EXPECT_FALSE(decoded[2].contains("progress"));
  EXPECT_EQ(decoded[3].at("loc_accepted"), 65535);
  EXPECT_EQ(decoded[3].at("loc_refused"), 200);
  EXPECT_EQ(decoded[3].at("loc_refused_in_row"), 31);
  EXPECT_EQ(decoded[3].at("loc_last_refusal"), 6);
  EXPECT_FALSE(decoded[3].contains("active_id"));
  const auto& loc_names = committed(0x280).values.at("loc_last_refusal");
  ASSERT_EQ(loc_names.size(), kCorrectionRefusalValues.size());
  for (const ValueName& v : kCorrectionRefusalValues) EXPECT_EQ(loc_names.at(v.raw), v.name);
  const auto& names = committed(0x280).values.at("last_refusal");
  ASSERT_EQ(names.size(), kReferenceReasons.size());
  for (const ReferenceReasonInfo& info : kReferenceReasons) {
    EXPECT_EQ(names.at(static_cast<long>(info.reason)), info.name);
  }
}

TEST(Markdown, TheRefusalTableHasARowPerReason) {
  const std::string md = generate_reason_markdown();
  for (const ReferenceReasonInfo& info : kReferenceReasons) {
    EXPECT_NE(md.find("| " + std::to_string(static_cast<int>(info.reason)) + " | `" + info.name +
                      "` | " + info.action + " |"),
              std::string::npos)
        << info.name;
  }
}

TEST(Markdown, HasARowPerMessageAndATablePerMessage) {
  const std::string md = generate_markdown();
  for (const MessageInfo& info : kMessages) {
    EXPECT_NE(md.find(std::string("| ") + info.name + " |"), std::string::npos) << info.name;
    EXPECT_NE(md.find(std::string("#### ") + info.name), std::string::npos) << info.name;
    for (const SignalInfo& s : info.signals) {
      EXPECT_NE(md.find(std::string("| ") + s.name + " |"), std::string::npos) << s.name;
    }
  }
}

}  // namespace
}  // namespace tclf::protocol
