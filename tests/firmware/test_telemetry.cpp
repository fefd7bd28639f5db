#include <gtest/gtest.h>
#include <stdlib.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "tclf/core/trajectories/reference_reason.hpp"
#include "tclf/firmware/telemetry.hpp"

namespace tclf::firmware {
namespace {

// A fresh directory for one test's telemetry files, removed with everything in it.
class TelemetryDir {
 public:
  TelemetryDir() {
    path_ = ::testing::TempDir() + "tclf-telemetry.XXXXXX";
    EXPECT_NE(::mkdtemp(path_.data()), nullptr);
  }
  ~TelemetryDir() { std::filesystem::remove_all(path_); }
  TelemetryDir(const TelemetryDir&) = delete;
  TelemetryDir& operator=(const TelemetryDir&) = delete;

  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] TelemetryFileOptions options() const {
    TelemetryFileOptions options;
    options.directory = path_;
    return options;
  }
  // The telemetry files, oldest first.
  [[nodiscard]] std::vector<std::string> files() const {
    const auto listed = list_telemetry_files(path_);
    EXPECT_TRUE(listed.has_value());
    std::vector<std::string> names;
    if (listed) {
      for (const TelemetryFile& file : *listed) names.push_back(file.name);
    }
    return names;
  }
  [[nodiscard]] std::string link_target() const {
    return std::filesystem::read_symlink(path_ + "/telemetry.csv").string();
  }
  void write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ + "/" + name) << text;
  }

 private:
  std::string path_;
};

void push_records(TelemetrySink& sink, std::int64_t first_time_ns, int count) {
  for (int i = 0; i < count; ++i) {
    TelemetryRecord record;
    record.time_ns = first_time_ns + i;
    record.u[0] = 0.5;
    while (!sink.try_push(record)) {
    }
  }
}

std::vector<std::string> read_lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// time_ns of a file's first and last record.
std::vector<std::int64_t> first_times(const std::string& path) {
  const std::vector<std::string> lines = read_lines(path);
  if (lines.size() < 2) return {};
  return {std::stoll(lines[1]), std::stoll(lines.back())};
}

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
  const TelemetryDir dir;
  {
    CsvTelemetryLogger logger;
    ASSERT_TRUE(logger.start(*sink, dir.options()).has_value());
    push_records(*sink, 0, 500);
    logger.stop();
    EXPECT_EQ(logger.written(), 500u);
  }
  const std::vector<std::string> lines = read_lines(dir.path() + "/telemetry.csv");
  ASSERT_EQ(lines.size(), 501u);
  EXPECT_EQ(lines[0].rfind("time_ns,t_s,state", 0), 0u);
  EXPECT_NE(lines[0].find(",drive_fault,drive_fault_code,drive_fault_node"), std::string::npos);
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

// Restart=on-failure starts the controller again in the same directory: the run that failed stays,
// the new one gets the next file, and telemetry.csv follows it.
TEST(TelemetryFiles, ARestartKeepsThePreviousFile) {
  auto sink = std::make_unique<TelemetrySink>();
  const TelemetryDir dir;
  for (std::int64_t run = 0; run < 2; ++run) {
    CsvTelemetryLogger logger;
    ASSERT_TRUE(logger.start(*sink, dir.options()).has_value());
    push_records(*sink, run * 1000, 10);
    logger.stop();
  }
  const std::vector<std::string> files = dir.files();
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(telemetry_file_sequence(files[0]), 1u);
  EXPECT_EQ(telemetry_file_sequence(files[1]), 2u);
  EXPECT_EQ(first_times(dir.path() + "/" + files[0]), (std::vector<std::int64_t>{0, 9}));
  EXPECT_EQ(first_times(dir.path() + "/" + files[1]), (std::vector<std::int64_t>{1000, 1009}));
  EXPECT_EQ(dir.link_target(), files[1]);
}

// A file that reaches the cap is closed and the next begun, each with the header; no record is
// lost or split across two files.
TEST(TelemetryFiles, TheSizeCapRotates) {
  auto sink = std::make_unique<TelemetrySink>();
  const TelemetryDir dir;
  TelemetryFileOptions options = dir.options();
  options.max_file_bytes = 4096;
  CsvTelemetryLogger logger;
  ASSERT_TRUE(logger.start(*sink, options).has_value());
  push_records(*sink, 0, 200);  // about 60 kB
  logger.stop();
  const std::vector<std::string> files = dir.files();
  ASSERT_GE(files.size(), 5u);
  EXPECT_EQ(logger.rotations(), files.size() - 1);
  std::int64_t next = 0;
  for (const std::string& name : files) {
    const std::string path = dir.path() + "/" + name;
    const std::vector<std::string> lines = read_lines(path);
    ASSERT_GE(lines.size(), 2u) << name;
    EXPECT_EQ(lines[0].rfind("time_ns,", 0), 0u) << name;
    for (std::size_t i = 1; i < lines.size(); ++i) EXPECT_EQ(std::stoll(lines[i]), next++) << name;
    // At most one record past the cap (the one that reached it).
    EXPECT_LT(std::filesystem::file_size(path), options.max_file_bytes + lines.back().size() + 2);
  }
  EXPECT_EQ(next, 200);
  EXPECT_EQ(dir.link_target(), files.back());
}

// keep_files: the oldest files go, the current one and the newest before it stay.
TEST(TelemetryFiles, RetentionDeletesTheOldest) {
  auto sink = std::make_unique<TelemetrySink>();
  const TelemetryDir dir;
  dir.write("notes.txt", "not telemetry\n");
  TelemetryFileOptions options = dir.options();
  options.max_file_bytes = 4096;
  options.keep_files = 3;
  CsvTelemetryLogger logger;
  ASSERT_TRUE(logger.start(*sink, options).has_value());
  push_records(*sink, 0, 200);
  logger.stop();
  ASSERT_GE(logger.rotations(), 4u);
  const std::vector<std::string> files = dir.files();
  ASSERT_EQ(files.size(), 3u);
  // The three of the highest sequence numbers, the last holding the last record.
  EXPECT_EQ(telemetry_file_sequence(files[2]), logger.rotations() + 1);
  EXPECT_EQ(telemetry_file_sequence(files[0]), logger.rotations() - 1);
  EXPECT_EQ(first_times(dir.path() + "/" + files[2]).back(), 199);
  EXPECT_TRUE(std::filesystem::exists(dir.path() + "/notes.txt"));  // other files are not touched
}

// A single-file telemetry.csv from before is kept, as the oldest file of the sequence.
TEST(TelemetryFiles, ARegularTelemetryCsvIsKeptNotReplaced) {
  auto sink = std::make_unique<TelemetrySink>();
  const TelemetryDir dir;
  dir.write("telemetry.csv", "time_ns\n42\n");
  CsvTelemetryLogger logger;
  ASSERT_TRUE(logger.start(*sink, dir.options()).has_value());
  logger.stop();
  const std::vector<std::string> files = dir.files();
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0], "telemetry-000001-earlier.csv");
  EXPECT_EQ(read_lines(dir.path() + "/" + files[0]), (std::vector<std::string>{"time_ns", "42"}));
  EXPECT_EQ(dir.link_target(), files[1]);
}

TEST(TelemetryFiles, ABadDirectoryIsAnErrorThatSaysWhatToDo) {
  TelemetrySink sink;
  CsvTelemetryLogger logger;
  TelemetryFileOptions options;
  options.directory = "/nonexistent-dir/tclf";
  auto started = logger.start(sink, options);
  ASSERT_FALSE(started.has_value());
  EXPECT_NE(started.error().message().find("/nonexistent-dir/tclf"), std::string::npos);
  EXPECT_NE(started.error().message().find("No such file or directory"), std::string::npos);
  EXPECT_NE(started.error().message().find("--log DIR needs an existing directory"),
            std::string::npos);
  const TelemetryDir dir;
  dir.write("file", "");
  options.directory = dir.path() + "/file";
  started = logger.start(sink, options);
  ASSERT_FALSE(started.has_value());
  EXPECT_NE(started.error().message().find("not a directory"), std::string::npos);
}

TEST(TelemetryFiles, OnlyTelemetryNamesHaveASequence) {
  EXPECT_EQ(telemetry_file_sequence("telemetry-000042-20261224T101530Z.csv"), 42u);
  EXPECT_EQ(telemetry_file_sequence("telemetry-7.csv"), 7u);
  EXPECT_EQ(telemetry_file_sequence("telemetry.csv"), std::nullopt);
  EXPECT_EQ(telemetry_file_sequence("telemetry-x.csv"), std::nullopt);
  EXPECT_EQ(telemetry_file_sequence("telemetry-12x.csv"), std::nullopt);
  EXPECT_EQ(telemetry_file_sequence("telemetry-000042-20261224T101530Z.csv.gz"), std::nullopt);
}

}  // namespace
}  // namespace tclf::firmware
