// The SIL's scripted client ([sil], sil_script.hpp) and the mission scenario
// (firmware/deploy/mission.toml): three legs appended while moving, a request outside E refused
// with the current leg running on, and a cancel that stops the chair along the path. Judged
// from what the SIL writes: the summary's answers, <name>.csv and <name>_reference.csv.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "tclf/sil/sil_runner.hpp"
#include "tclf/sil/sil_script.hpp"

namespace tclf::sil {
namespace {

std::string deploy(const char* name) {
  return std::string(TCLF_SOURCE_DIR) + "/firmware/deploy/" + name;
}

// A CSV without quoted fields, by column name.
struct Csv {
  std::map<std::string, std::size_t> column;
  std::vector<std::vector<std::string>> rows;

  [[nodiscard]] const std::string& at(std::size_t row, const char* name) const {
    return rows.at(row).at(column.at(name));
  }
  [[nodiscard]] double number(std::size_t row, const char* name) const {
    return std::strtod(at(row, name).c_str(), nullptr);
  }
};

Csv read_csv(const std::string& path) {
  std::ifstream in(path);
  Csv csv;
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::stringstream ss(line);
    std::string field;
    while (std::getline(ss, field, ',')) fields.push_back(field);
    if (header) {
      for (std::size_t i = 0; i < fields.size(); ++i) csv.column[fields[i]] = i;
      header = false;
    } else {
      csv.rows.push_back(fields);
    }
  }
  return csv;
}

class MissionScenario : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char dir[] = "/tmp/tclf-sil-mission.XXXXXX";
    ASSERT_NE(mkdtemp(dir), nullptr);
    dir_ = dir;
    SilOptions options;
    options.config_path = deploy("mission.toml");
    options.out_dir = dir_;
    options.quiet = true;
    auto summary = run_scenario(options);
    ASSERT_TRUE(summary.has_value()) << summary.error().message();
    summary_ = *summary;
    csv_ = read_csv(dir_ + "/mission.csv");
    trace_ = read_csv(dir_ + "/mission_reference.csv");
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }

  // The first trace row at or after t_s.
  static std::size_t row_at(double t_s) {
    for (std::size_t i = 0; i < trace_.rows.size(); ++i) {
      if (trace_.number(i, "t_s") >= t_s - 1e-6) return i;
    }
    return trace_.rows.size();
  }
  static const RequestAnswer& answer(std::uint32_t sequence) {
    for (const RequestAnswer& a : summary_.requests) {
      if (a.sequence == sequence) return a;
    }
    static const RequestAnswer none{};
    ADD_FAILURE() << "no answer to request " << sequence;
    return none;
  }

  static inline std::string dir_;
  static inline SilSummary summary_;
  static inline Csv csv_;
  static inline Csv trace_;
};

TEST_F(MissionScenario, TheThreeLegsAndTheCancelAreAcceptedWhileTracking) {
  ASSERT_EQ(summary_.requests.size(), 5u);
  for (const std::uint32_t seq : {1U, 2U, 4U}) {
    const RequestAnswer& a = answer(seq);
    EXPECT_TRUE(a.accepted) << seq << ": " << a.reason << ": " << a.message;
    EXPECT_EQ(a.mode, "append");
    EXPECT_EQ(a.kind, "path");
    EXPECT_EQ(a.state, "TRACKING");  // sent while moving
  }
  const RequestAnswer& cancel = answer(5);
  EXPECT_TRUE(cancel.accepted) << cancel.reason << ": " << cancel.message;
  EXPECT_EQ(cancel.mode, "cancel");
  EXPECT_EQ(cancel.state, "TRACKING");
  // The JSON summary carries them.
  EXPECT_NE(to_json(summary_).find("\"requests\": [{"), std::string::npos);
}

TEST_F(MissionScenario, TheRequestOutsideTheEnvelopeIsRefusedWithItsReason) {
  const RequestAnswer& refused = answer(3);
  EXPECT_FALSE(refused.accepted);
  EXPECT_EQ(refused.trajectory_id, 99u);
  EXPECT_EQ(refused.reason, "cruise_speed_outside_envelope");
  EXPECT_EQ(refused.reason_code, 25);
  EXPECT_NE(refused.message.find("1.5"), std::string::npos) << refused.message;
  // The status the loop reports names it too, from the next cycle on.
  const std::size_t after = row_at(refused.at_s + 0.02);
  ASSERT_LT(after, trace_.rows.size());
  EXPECT_EQ(trace_.at(after, "last_refusal"), "cruise_speed_outside_envelope");
  EXPECT_EQ(trace_.at(after, "last_refusal_sequence"), "3");
  EXPECT_EQ(trace_.at(after, "last_sequence"), "3");
}

// Leg 2 runs on through the refusal: same id, its clock advancing one period a cycle, x_d
// continuous, and the leg it hands over to at its end is leg 3, never the refused one.
TEST_F(MissionScenario, TheCurrentLegRunsOnThroughTheRefusal) {
  const double refused_at_s = answer(3).at_s;
  const std::size_t from = row_at(refused_at_s - 1.0);
  const std::size_t to = row_at(refused_at_s + 1.0);
  ASSERT_LT(to, trace_.rows.size());
  for (std::size_t i = from; i < to; ++i) {
    ASSERT_EQ(trace_.at(i, "active_id"), "2") << "t = " << trace_.at(i, "t_s");
    EXPECT_EQ(trace_.at(i, "state"), "TRACKING");
    if (i == from) continue;
    EXPECT_NEAR(trace_.number(i, "t_ref_s") - trace_.number(i - 1, "t_ref_s"), 0.01, 1e-6);
    const double step_m = std::hypot(trace_.number(i, "x_d") - trace_.number(i - 1, "x_d"),
                                     trace_.number(i, "y_d") - trace_.number(i - 1, "y_d"));
    EXPECT_LT(step_m, 0.0105) << "t = " << trace_.at(i, "t_s");  // ≤ v_max · dt
  }
  std::vector<std::string> ids;
  for (std::size_t i = 0; i < trace_.rows.size(); ++i) {
    const std::string& id = trace_.at(i, "active_id");
    if (ids.empty() || ids.back() != id) ids.push_back(id);
  }
  EXPECT_EQ(ids, (std::vector<std::string>{"0", "1", "2", "3"}));  // 0: the config's line
}

// The legs join without a stop: TRACKING throughout, x_d continuous at every switch, and the
// reference speed never below v_min until the cancel.
TEST_F(MissionScenario, TheLegsJoinWhileMovingWithoutAStop) {
  const double cancel_s = answer(5).at_s;
  std::size_t first_tracking = trace_.rows.size();
  for (std::size_t i = 1; i < trace_.rows.size() && trace_.number(i, "t_s") < cancel_s; ++i) {
    if (trace_.at(i - 1, "state") != "TRACKING") continue;
    first_tracking = std::min(first_tracking, i);
    ASSERT_EQ(trace_.at(i, "state"), "TRACKING") << "t = " << trace_.at(i, "t_s");
    const double step_m = std::hypot(trace_.number(i, "x_d") - trace_.number(i - 1, "x_d"),
                                     trace_.number(i, "y_d") - trace_.number(i - 1, "y_d"));
    EXPECT_LT(step_m, 0.0105) << "t = " << trace_.at(i, "t_s");
    EXPECT_GT(step_m, 0.0019) << "t = " << trace_.at(i, "t_s");  // v_min · dt, less rounding
  }
  EXPECT_LT(first_tracking, row_at(1.0));
}

// After the cancel: TRACKING → STOPPING → IDLE, at rest on leg 3's straight (x = 0), before its
// end (0, 0.5), within the deceleration's distance of where the chair was when it was sent.
TEST_F(MissionScenario, TheCancelStopsTheChairAlongThePath) {
  const double cancel_s = answer(5).at_s;
  const std::size_t at = row_at(cancel_s);
  ASSERT_LT(at, csv_.rows.size());
  const double x0 = csv_.number(at, "x_true");
  const double y0 = csv_.number(at, "y_true");
  EXPECT_NEAR(x0, 0.0, 0.05);
  const std::size_t last = csv_.rows.size() - 1;
  EXPECT_EQ(csv_.at(last, "state"), "IDLE");
  const double x1 = csv_.number(last, "x_true");
  const double y1 = csv_.number(last, "y_true");
  EXPECT_NEAR(x1, 0.0, 0.05);  // on the path
  EXPECT_LT(y1, y0);           // moving down the left wall ...
  EXPECT_GT(y1, 0.5 + 0.2);    // ... and stopped well before leg 3's end
  // 0.6 → 0.2 m/s at 0.475 m/s² is 0.34 m; the acceleration's blend (smoothing_m 0.3), the
  // hand-over lead (0.1 s) and the last 0.2 m/s to rest at 1 m/s² add less than 0.5 m.
  EXPECT_LT(y0 - y1, 0.34 + 0.5);
  for (std::size_t i = at; i <= last; ++i) {
    ASSERT_NEAR(csv_.number(i, "x_true"), 0.0, 0.05) << "t = " << csv_.at(i, "t_s");
  }
  // Leg 3's reference was cut short: it ended well before its own end.
  const std::size_t before = row_at(cancel_s - 0.01);
  EXPECT_GT(trace_.number(before, "remaining_s"), 1.5);
}

TEST_F(MissionScenario, EveryCommandIsInsideUAndNoStateIsUnexpected) {
  EXPECT_EQ(summary_.violating_cycles, 0u);
  EXPECT_LE(summary_.max_constraint_value, 0.0);
  EXPECT_GT(summary_.command_frames, 2000u);
  EXPECT_EQ(summary_.drive_over_limit, 0u);
  EXPECT_EQ(summary_.final_state, "IDLE");
  // IDLE, then TRACKING, then STOPPING, then IDLE: nothing else, nothing twice.
  std::vector<std::string> states;
  for (std::size_t i = 0; i < csv_.rows.size(); ++i) {
    const std::string& state = csv_.at(i, "state");
    if (states.empty() || states.back() != state) states.push_back(state);
  }
  EXPECT_EQ(states, (std::vector<std::string>{"IDLE", "TRACKING", "STOPPING", "IDLE"}));
}

// --- the [sil] table ---------------------------------------------------------------------------

TEST(SilScript, NoSilTableIsAnEmptyScript) {
  auto script = parse_sil_script("[chair]\ntrack_m = 0.5\n", "x.toml");
  ASSERT_TRUE(script.has_value());
  EXPECT_TRUE(script->requests.empty());
  EXPECT_EQ(script->duration_s, 0.0);
}

TEST(SilScript, RequestsAreReadSortedAndNumbered) {
  auto script = parse_sil_script(R"([sil]
duration_s = 12
[[sil.request]]
at_s = 3.0
mode = "replace"
kind = "timed"
points = [[0, 0, 0], [2, 1, 0, 0.1]]
[[sil.request]]
at_s = 1.0
mode = "append"
kind = "path"
id = 7
cruise_mps = 0.4
points = [[0, 0], [1, 0], [2, 0]]
[[sil.request]]
at_s = 5.0
mode = "cancel"
sequence = 2
)",
                                 "x.toml");
  ASSERT_TRUE(script.has_value()) << script.error().message();
  EXPECT_EQ(script->duration_s, 12.0);
  ASSERT_EQ(script->requests.size(), 3u);
  const firmware::ReferenceRequest& path = *script->requests[0].request;
  EXPECT_EQ(script->requests[0].at_s, 1.0);
  EXPECT_EQ(path.kind, firmware::RequestKind::path);
  EXPECT_EQ(path.mode, firmware::StartMode::append);
  EXPECT_EQ(path.sequence, 2u);  // the second in the file
  EXPECT_EQ(path.trajectory_id, 7u);
  EXPECT_EQ(path.cruise_mps, 0.4);
  EXPECT_EQ(path.count, 3u);
  EXPECT_EQ(path.points_path[2].x_m, 2.0);
  const firmware::ReferenceRequest& timed = *script->requests[1].request;
  EXPECT_EQ(timed.sequence, 1u);
  EXPECT_EQ(timed.trajectory_id, 1u);
  EXPECT_EQ(timed.count, 2u);
  EXPECT_FALSE(timed.points_timed[0].has_heading);
  EXPECT_TRUE(timed.points_timed[1].has_heading);
  EXPECT_EQ(timed.points_timed[1].heading_rad, 0.1);
  const firmware::ReferenceRequest& cancel = *script->requests[2].request;
  EXPECT_EQ(cancel.kind, firmware::RequestKind::cancel);
  EXPECT_EQ(cancel.sequence, 2u);  // stated: a replay of the path's number
}

TEST(SilScript, MistakesAreRefusedWithWhereAndWhat) {
  const std::map<std::string, std::string> cases{
      {"[sil]\nspeed = 1\n", "[sil] unknown key speed"},
      {"[[sil.request]]\nmode = \"append\"\nkind = \"path\"\npoints = [[0, 0], [1, 0]]\n",
       "#1: at_s is required"},
      {"[[sil.request]]\nat_s = 1\nmode = \"swap\"\n", "unknown mode \"swap\""},
      {"[[sil.request]]\nat_s = 1\nmode = \"append\"\npoints = [[0, 0], [1, 0]]\n",
       "kind = \"path\" | \"timed\""},
      {"[[sil.request]]\nat_s = 1\nmode = \"cancel\"\npoints = [[0, 0]]\n",
       "a cancel has no points"},
      {"[[sil.request]]\nat_s = 1\nmode = \"append\"\nkind = \"path\"\npoints = [[0, 0, 1]]\n",
       "points[0] must be [x_m, y_m]"},
      {"[[sil.request]]\nat_s = 1\nmode = \"append\"\nkind = \"path\"\npoints = [[0, 0]]\n"
       "color = 1\n",
       "unknown key color"},
  };
  for (const auto& [text, expected] : cases) {
    auto script = parse_sil_script(text, "x.toml");
    ASSERT_FALSE(script.has_value()) << text;
    EXPECT_NE(script.error().text.find(expected), std::string::npos)
        << text << "\n→ " << script.error().text;
  }
}

// Values themselves are the service's to judge: NaN and more points than the capacity reach it.
TEST(SilScript, BadValuesReachTheServiceAsWritten) {
  std::string many = "[[sil.request]]\nat_s = 1\nmode = \"append\"\nkind = \"path\"\npoints = [";
  for (int i = 0; i < 600; ++i) many += "[" + std::to_string(i) + ", 0],";
  many += "[nan, 0]]\n";
  auto script = parse_sil_script(many, "x.toml");
  ASSERT_TRUE(script.has_value()) << script.error().message();
  EXPECT_EQ(script->requests[0].request->count, 601u);
  EXPECT_EQ(script->requests[0].points_given, 601u);
}

// --- bad requests in the mission -----------------------------------------------------------------

// mission.toml with leg 3 and the cancel renumbered (20, 21), and six bad requests sent while
// leg 2 runs, between the refusal (3) and leg 3: each refused with its reason, leg 2 untouched,
// the rest of the mission as before.
class BadRequestsInTheMission : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char dir[] = "/tmp/tclf-sil-bad.XXXXXX";
    ASSERT_NE(mkdtemp(dir), nullptr);
    dir_ = dir;
    std::ifstream in(deploy("mission.toml"));
    std::stringstream text;
    text << in.rdbuf();
    std::string toml = text.str();
    const auto renumber = [&toml](const std::string& at, const std::string& sequence) {
      const std::size_t pos = toml.find(at);
      ASSERT_NE(pos, std::string::npos) << at;
      toml.insert(pos + at.size(), "sequence = " + sequence + "\n");
    };
    renumber("at_s = 14.0\n", "20");
    renumber("at_s = 22.5\n", "21");
    std::string many;
    for (int i = 0; i < 600; ++i) many += "[" + std::to_string(2.0 - 0.003 * i) + ", 4.0], ";
    toml += R"(
[[sil.request]]
at_s = 13.1
sequence = 10
mode = "append"
kind = "path"
points = [[2.0, 4.0], [nan, 4.0], [0.0, 4.0]]
[[sil.request]]
at_s = 13.2
sequence = 11
mode = "append"
kind = "path"
points = [)" +
            many +
            R"(]
[[sil.request]]
at_s = 13.3
sequence = 12
mode = "append"
kind = "path"
cruise_mps = 0.6
points = [[2.0, 4.0], [1.0, 4.0], [2.0, 4.01]]
[[sil.request]]
at_s = 13.4
sequence = 13
mode = "append"
kind = "path"
points = []
[[sil.request]]
at_s = 13.5
sequence = 14
mode = "append"
kind = "timed"
points = [[0.0, 2.0, 4.0], [1.0, 1.5, 4.0], [1.0, 1.0, 4.0]]
[[sil.request]]
at_s = 13.6
sequence = 2
mode = "append"
kind = "path"
cruise_mps = 0.6
points = [[2.0, 4.0], [1.0, 4.0], [0.0, 4.0]]
)";
    const std::string config = dir_ + "/bad_requests.toml";
    std::ofstream(config) << toml;
    SilOptions options;
    options.config_path = config;
    options.out_dir = dir_;
    options.quiet = true;
    auto summary = run_scenario(options);
    ASSERT_TRUE(summary.has_value()) << summary.error().message();
    summary_ = *summary;
    trace_ = read_csv(dir_ + "/bad_requests_reference.csv");
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }

  static inline std::string dir_;
  static inline SilSummary summary_;
  static inline Csv trace_;
};

TEST_F(BadRequestsInTheMission, EachIsRefusedWithItsReasonAndLegTwoRunsOn) {
  const std::map<std::uint32_t, std::string> expected{{10, "non_finite"},
                                                      {11, "too_many_points"},
                                                      {12, "reverses"},
                                                      {13, "empty"},
                                                      {14, "time_not_increasing"},
                                                      {2, "stale_sequence"},
                                                      {3, "cruise_speed_outside_envelope"}};
  std::map<std::uint32_t, std::string> refused;
  std::vector<std::uint32_t> accepted;
  for (const RequestAnswer& a : summary_.requests) {
    if (a.accepted) {
      accepted.push_back(a.sequence);
    } else if (a.at_s > 9.0) {  // not the first request numbered 2 (leg 2 itself)
      refused[a.sequence] = a.reason;
      EXPECT_GT(a.message.size(), 20u) << a.sequence << " " << a.reason;
    }
  }
  EXPECT_EQ(refused, expected);
  EXPECT_EQ(accepted, (std::vector<std::uint32_t>{1, 2, 20, 21}));
  // Leg 2 from before the first bad request until after the last: one reference, its clock
  // running on.
  std::size_t rows = 0;
  for (std::size_t i = 1; i < trace_.rows.size(); ++i) {
    const double t = trace_.number(i, "t_s");
    if (t < 12.5 || t > 14.5) continue;
    ++rows;
    ASSERT_EQ(trace_.at(i, "active_id"), "2") << "t = " << t;
    EXPECT_NEAR(trace_.number(i, "t_ref_s") - trace_.number(i - 1, "t_ref_s"), 0.01, 1e-6);
  }
  EXPECT_GE(rows, 200u);
  EXPECT_EQ(summary_.final_state, "IDLE");
  EXPECT_EQ(summary_.violating_cycles, 0u);
}

// The replay is counted apart; the status keeps the last real answer (14) and refusal.
TEST_F(BadRequestsInTheMission, TheReplayIsCountedAndTheLastAnswerStays) {
  std::size_t after = trace_.rows.size();
  for (std::size_t i = 0; i < trace_.rows.size(); ++i) {
    if (trace_.number(i, "t_s") >= 13.65) {
      after = i;
      break;
    }
  }
  ASSERT_LT(after, trace_.rows.size());
  EXPECT_EQ(trace_.at(after, "stale_requests"), "1");
  EXPECT_EQ(trace_.at(after, "last_sequence"), "14");
  EXPECT_EQ(trace_.at(after, "last_refusal"), "time_not_increasing");
  EXPECT_EQ(trace_.at(after, "last_refusal_sequence"), "14");
  EXPECT_EQ(trace_.at(after - 10, "stale_requests"), "0");
}

}  // namespace
}  // namespace tclf::sil
