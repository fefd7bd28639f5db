// Smoke test of tclf-loop-latency: runs 1 s per rate in two alternating blocks and writes
// loop_latency.json with the keys the report promises. No timing is asserted; cyclictest missing
// or not permitted, and real time refused, must be reported in the JSON, not fail the program.
// With --requests-per-s, the flooded runs' counters must show requests accepted by
// ReferenceService and taken over by the loop, and requests refused. With --dds-traffic (a build
// with TCLF_WITH_DDS), the traffic runs' counters must show samples both ways between the
// controller's ROS 2 node and the peer process, and the idle runs a node that publishes with no
// peer sending.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace {

std::string run_and_read(const std::string& out_dir, const std::string& extra,
                         const std::string& timing = "--seconds 1 --block-seconds 0.5") {
  const std::string command = std::string("rm -rf '") + out_dir + "' && '" + TCLF_LOOP_LATENCY_EXE +
                              "' " + timing + " --out '" + out_dir + "' " + extra + " > '" +
                              out_dir + ".log' 2>&1";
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

// The integer after `"key": ` at or after `from`; -1 when absent.
std::int64_t integer_after(const std::string& json, const std::string& key, std::size_t from) {
  const std::size_t at = json.find("\"" + key + "\": ", from);
  if (at == std::string::npos) return -1;
  return std::strtoll(json.c_str() + at + key.size() + 4, nullptr, 10);
}

// The flooded runs of each rate: requests went through the seam both ways.
void expect_flood_counters(const std::string& json) {
  EXPECT_NE(json.find("\"requests_per_s\": 1000"), std::string::npos) << json;
  std::size_t from = 0;
  for (const char* period : {"\"period_ms\": 1,", "\"period_ms\": 10,"}) {
    from = json.find(period, from);
    ASSERT_NE(from, std::string::npos) << period;
    const std::size_t counters = json.find("\"requests\": {\"requests_per_s\"", from);
    ASSERT_NE(counters, std::string::npos) << "no flood summary after " << period << "\n" << json;
    const std::int64_t submitted = integer_after(json, "submitted", counters);
    const std::int64_t accepted = integer_after(json, "accepted", counters);
    const std::int64_t refused = integer_after(json, "refused", counters);
    const std::int64_t swaps = integer_after(json, "swaps", counters);
    EXPECT_GT(submitted, 0) << period;
    EXPECT_GT(accepted, 0) << period;
    EXPECT_GT(refused, 0) << period;
    EXPECT_GT(swaps, 0) << period << ": the loop never took an accepted reference over";
    // swaps come from the loop (ReferenceStatus), accepted from the service's answers.
    EXPECT_LE(swaps, accepted) << period << ": the loop took over more than was accepted";
    EXPECT_GT(integer_after(json, "accepted_by_loop", counters), 0) << period << ": corrections";
    EXPECT_NE(json.find("\"p99_ratio_to_none\": ", counters), std::string::npos) << period;
  }
  EXPECT_NE(json.find("\"flood\": {\"first\": \"none\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"flood\": {\"first\": \"flood\""), std::string::npos) << json;
}

TEST(LoopLatencySmoke, WritesJsonWithEveryKey) {
  const std::string json =
      run_and_read(TCLF_SMOKE_OUT_DIR "/loop_latency_smoke", "--requests-per-s 1000");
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
  expect_flood_counters(json);
}

TEST(LoopLatencySmoke, MissingCyclictestIsReportedNotFatal) {
  const std::string json = run_and_read(TCLF_SMOKE_OUT_DIR "/loop_latency_no_cyclictest",
                                        "--cyclictest /nonexistent/cyclictest");
  ASSERT_FALSE(json.empty());
  expect_keys(json);
  EXPECT_NE(json.find("\"cyclictest\": \"unavailable: cyclictest not found"), std::string::npos)
      << json;
  EXPECT_NE(json.find("\"ratio_to_cyclictest\": null"), std::string::npos) << json;
  EXPECT_NE(json.find("\"requests_per_s\": 0,"), std::string::npos) << json;
  EXPECT_EQ(json.find("\"requests\": {"), std::string::npos) << "no flood unless asked\n" << json;
}

#ifdef TCLF_LOOP_LATENCY_DDS
// The integer after `"key": ` inside the object that starts at `"object": {` after from.
std::int64_t in_object(const std::string& json, const std::string& object, const std::string& key,
                       std::size_t from) {
  const std::size_t at = json.find("\"" + object + "\": {", from);
  return at == std::string::npos ? -1 : integer_after(json, key, at);
}

TEST(LoopLatencySmoke, DdsTrafficFlowsBothWays) {
  const std::string json = run_and_read(TCLF_SMOKE_OUT_DIR "/loop_latency_dds",
                                        "--dds-traffic 20 --cyclictest /nonexistent/cyclictest",
                                        "--seconds 0.4 --block-seconds 0.2");
  ASSERT_FALSE(json.empty());
  EXPECT_NE(json.find("\"cyclonedds_uri\": \"file://"), std::string::npos) << json;
  EXPECT_NE(json.find("cyclonedds-loopback.xml"), std::string::npos) << json;
  std::size_t from = 0;
  for (const char* period : {"\"period_ms\": 1,", "\"period_ms\": 10,"}) {
    from = json.find(period, from);
    ASSERT_NE(from, std::string::npos) << period;
    const std::size_t rate = json.find("\"dds_traffic\": {\"paths_per_s_per_topic\"", from);
    ASSERT_NE(rate, std::string::npos) << "no DDS summary after " << period << "\n" << json;
    EXPECT_NE(json.find("\"p99_ratio_to_idle\": ", rate), std::string::npos) << period;
    const std::size_t traffic = json.find("\"traffic\": {", rate);
    ASSERT_NE(traffic, std::string::npos) << period;
    // Into the node: paths of both kinds and tf corrections, handed to the firmware's services.
    EXPECT_GT(in_object(json, "peer_sent", "timed_paths", traffic), 0) << period;
    EXPECT_GT(in_object(json, "peer_sent", "untimed_paths", traffic), 0) << period;
    EXPECT_GT(in_object(json, "peer_sent", "tf", traffic), 0) << period;
    EXPECT_GT(in_object(json, "node_received", "paths", traffic), 0) << period;
    EXPECT_GT(in_object(json, "node_received", "corrections", traffic), 0) << period;
    EXPECT_GT(in_object(json, "accepted", "paths_by_reference_service", traffic), 0) << period;
    EXPECT_GT(in_object(json, "accepted", "corrections_by_correction_service", traffic), 0)
        << period;
    // Out of it: odometry and the answers to the paths reached the peer.
    EXPECT_GT(in_object(json, "peer_received", "odom", traffic), 0) << period;
    EXPECT_GT(in_object(json, "peer_received", "results", traffic), 0) << period;
    // The baseline: the same node running and publishing, nothing sent to it.
    const std::size_t idle = json.find("\"idle_node\": {", rate);
    ASSERT_NE(idle, std::string::npos) << period;
    EXPECT_EQ(in_object(json, "node_received", "paths", idle), 0) << period;
    EXPECT_GT(in_object(json, "node_published", "odom", idle), 0) << period;
  }
  EXPECT_NE(json.find("\"dds_traffic\": {\"first\": \"idle\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"dds_traffic\": {\"first\": \"traffic\""), std::string::npos) << json;
}
#endif

}  // namespace
