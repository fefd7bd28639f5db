#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "tclf/core/trajectories/reference_reason.hpp"
#include "tclf/firmware/telemetry.hpp"

namespace tclf::firmware {
namespace {

TEST(Telemetry, FullQueueDropsAndCountsWithoutWaiting) {
  auto sink = std::make_unique<TelemetrySink>();
  TelemetryRecord record;
  std::size_t accepted = 0;
  for (std::size_t i = 0; i < kTelemetryCapacity + 100; ++i) {
    record.time_ns = static_cast<std::int64_t>(i);
    accepted += sink->try_push(record) ? 1 : 0;
  }
  // A ring of capacity N holds N-1 or N records depending on the implementation.
  EXPECT_GE(accepted, kTelemetryCapacity - 1);
  EXPECT_EQ(sink->dropped(), kTelemetryCapacity + 100 - accepted);
  TelemetryRecord out;
  ASSERT_TRUE(sink->try_pop(out));
  EXPECT_EQ(out.time_ns, 0);  // first in, first out
}

TEST(Telemetry, LoggerWritesEveryRecordAsACsvLine) {
  auto sink = std::make_unique<TelemetrySink>();
  const std::string path = ::testing::TempDir() + "tclf_telemetry_test.csv";
  {
    CsvTelemetryLogger logger;
    ASSERT_TRUE(logger.start(*sink, path.c_str()).has_value());
    for (int i = 0; i < 500; ++i) {
      TelemetryRecord record;
      record.time_ns = i;
      record.u[0] = 0.5;
      while (!sink->try_push(record)) {
      }
    }
    logger.stop();
    EXPECT_EQ(logger.written(), 500u);
  }
  std::ifstream in(path);
  std::string line;
  int lines = 0;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("time_ns,t_s,state", 0), 0u);
  EXPECT_NE(line.find(",drive_fault,drive_fault_code,drive_fault_node"), std::string::npos);
  while (std::getline(in, line)) ++lines;
  EXPECT_EQ(lines, 500);
  std::remove(path.c_str());
}

// The reference fields written and read back by column name; the refusal by its name.
TEST(Telemetry, TheReferenceFieldsRoundTripThroughTheCsv) {
  const std::string path = ::testing::TempDir() + "tclf_telemetry_reference.csv";
  std::FILE* file = std::fopen(path.c_str(), "w");
  ASSERT_NE(file, nullptr);
  TelemetryRecord record;
  record.t_s = 12.5;
  record.ref_runtime = true;
  record.ref_id = 4000000000U;
  record.ref_remaining_s = 3.25;
  record.ref_staged = true;
  record.ref_last_sequence = 77;
  record.ref_last_refusal = static_cast<std::uint8_t>(ReferenceReason::join_heading);
  record.ref_refusal_sequence = 76;
  record.ref_stale_requests = 3;
  write_csv_header(file);
  write_csv_record(file, record);
  std::fclose(file);
  std::ifstream in(path);
  std::string header;
  std::string line;
  std::getline(in, header);
  std::getline(in, line);
  std::remove(path.c_str());
  const auto split = [](const std::string& text) {
    std::vector<std::string> out;
    std::stringstream ss(text);
    for (std::string cell; std::getline(ss, cell, ',');) out.push_back(cell);
    return out;
  };
  const std::vector<std::string> names = split(header);
  const std::vector<std::string> cells = split(line);
  ASSERT_EQ(names.size(), cells.size()) << header << "\n" << line;
  std::map<std::string, std::string> row;
  for (std::size_t i = 0; i < names.size(); ++i) row[names[i]] = cells[i];
  EXPECT_EQ(row.size(), names.size()) << "a column name twice: " << header;
  EXPECT_DOUBLE_EQ(std::stod(row.at("t_s")), 12.5);
  EXPECT_EQ(row.at("ref_runtime"), "1");
  EXPECT_EQ(row.at("ref_id"), "4000000000");
  EXPECT_DOUBLE_EQ(std::stod(row.at("ref_remaining_s")), 3.25);
  EXPECT_EQ(row.at("ref_staged"), "1");
  EXPECT_EQ(row.at("ref_last_sequence"), "77");
  EXPECT_EQ(row.at("ref_last_refusal"), "join_heading");
  EXPECT_EQ(row.at("ref_refusal_sequence"), "76");
  EXPECT_EQ(row.at("ref_stale_requests"), "3");
}

TEST(Telemetry, LoggerReportsAnUnwritablePath) {
  TelemetrySink sink;
  CsvTelemetryLogger logger;
  auto started = logger.start(sink, "/nonexistent-dir/t.csv");
  ASSERT_FALSE(started.has_value());
  EXPECT_NE(started.error().message().find("/nonexistent-dir/t.csv"), std::string::npos);
}

}  // namespace
}  // namespace tclf::firmware
