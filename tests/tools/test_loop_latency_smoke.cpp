// Smoke test of tclf-loop-latency: runs 1 s per rate in two alternating blocks and writes
// loop_latency.json with the keys the report promises. No timing is asserted; cyclictest missing
// or not permitted, and real time refused, must be reported in the JSON, not fail the program.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace {

std::string run_and_read(const std::string& out_dir, const std::string& extra) {
  const std::string command = std::string("rm -rf '") + out_dir + "' && '" + TCLF_LOOP_LATENCY_EXE +
                              "' --seconds 1 --block-seconds 0.5 --out '" + out_dir + "' " + extra +
                              " > '" + out_dir + ".log' 2>&1";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  std::ifstream file(out_dir + "/loop_latency.json");
  std::stringstream text;
  text << file.rdbuf();
  return text.str();
}

void expect_keys(const std::string& json) {
  for (const char* key : {"\"machine\"",
                          "\"sched_fifo\"",
                          "\"mlockall\"",
                          "\"cyclictest\"",
                          "\"rates\"",
                          "\"period_ms\": 1,",
                          "\"period_ms\": 10,",
                          "\"wake_latency_us\"",
                          "\"compute_us\"",
                          "\"p50\"",
                          "\"p99\"",
                          "\"p99_9\"",
                          "\"max\"",
                          "\"ratio_to_cyclictest\"",
                          "\"blocks_per_rate\": 2,",
                          "\"blocks\": [{\"first\": \"ours\"",
                          "\"first\": \"cyclictest\"",
                          "\"pm_qos\"",
                          "\"timer_slack\"",
                          "\"loadavg_before\"",
                          "\"bare_runner_wake_latency_us\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << "missing " << key << " in\n" << json;
  }
}

TEST(LoopLatencySmoke, WritesJsonWithEveryKey) {
  const std::string json = run_and_read(TCLF_SMOKE_OUT_DIR "/loop_latency_smoke", "");
  ASSERT_FALSE(json.empty());
  expect_keys(json);
  // Either cyclictest ran (an object with its percentiles) or the reason is given.
  const bool ran = json.find("\"cyclictest\": {\"command\"") != std::string::npos;
  const bool unavailable = json.find("\"cyclictest\": \"unavailable: ") != std::string::npos;
  EXPECT_TRUE(ran || unavailable) << json;
  if (ran) {
    EXPECT_NE(json.find("\"ratio_per_block\": {\"p50\": {\"min\""), std::string::npos) << json;
    EXPECT_NE(json.find(" -l500 "), std::string::npos) << "cyclictest runs as many wake-ups as a "
                                                          "block of ours at 1 kHz\n"
                                                       << json;
  }
}

TEST(LoopLatencySmoke, MissingCyclictestIsReportedNotFatal) {
  const std::string json = run_and_read(TCLF_SMOKE_OUT_DIR "/loop_latency_no_cyclictest",
                                        "--cyclictest /nonexistent/cyclictest");
  ASSERT_FALSE(json.empty());
  expect_keys(json);
  EXPECT_NE(json.find("\"cyclictest\": \"unavailable: cyclictest not found"), std::string::npos)
      << json;
  EXPECT_NE(json.find("\"ratio_to_cyclictest\": null"), std::string::npos) << json;
}

}  // namespace
