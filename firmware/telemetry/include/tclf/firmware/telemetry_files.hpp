#pragma once
// The telemetry files of one directory (tclf-controller --log DIR), for the logger thread only.
//
//   DIR/telemetry-<sequence>-<UTC time>.csv   e.g. telemetry-000042-20261224T101530Z.csv
//   DIR/telemetry.csv                         symbolic link to the file being written
//
// Each start of the controller and each file that reaches max_file_bytes begins the next file,
// so a restart (Restart=on-failure) never overwrites the run that failed. The sequence is one past
// the highest in DIR, so the names sort in the order the files were begun whatever the wall clock
// did (a chair without a battery-backed clock); the time is when the file was begun (UTC,
// CLOCK_REALTIME). After each new file only the newest keep_files files stay (the current one
// among them); older ones are deleted. A regular file DIR/telemetry.csv (a single-file log) is
// kept as the oldest of the sequence before the link replaces it.
#include <cstdint>
#include <cstdio>
#include <expected>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "tclf/core/error.hpp"

namespace tclf::firmware {

inline constexpr const char* kTelemetryLinkName = "telemetry.csv";

struct TelemetryFileOptions {
  std::string directory;                        // must exist and be writable
  std::uint64_t max_file_bytes = 64ULL << 20;   // [telemetry] max_file_mib
  std::uint32_t keep_files = 16;                // [telemetry] keep_files; at least 1
  void (*warn)(const char* message) = nullptr;  // what failed after start (logger thread)
};

// The sequence number in a telemetry file's name; nullopt for any other name.
std::optional<std::uint64_t> telemetry_file_sequence(std::string_view name);

struct TelemetryFile {
  std::uint64_t sequence = 0;
  std::string name;  // in the directory
};
// The telemetry files in directory, oldest (lowest sequence) first.
std::expected<std::vector<TelemetryFile>, Error> list_telemetry_files(const std::string& directory);

class TelemetryFileSet {
 public:
  explicit TelemetryFileSet(TelemetryFileOptions options) : options_(std::move(options)) {}
  ~TelemetryFileSet() { close(); }
  TelemetryFileSet(const TelemetryFileSet&) = delete;
  TelemetryFileSet& operator=(const TelemetryFileSet&) = delete;

  // The first file of this run; an error names the directory and what to do about it.
  std::expected<void, Error> open_first();
  // Closes the current file and begins the next. On an error the current one stays open.
  std::expected<void, Error> open_next();
  void close();

  [[nodiscard]] std::FILE* file() const { return file_; }
  [[nodiscard]] const TelemetryFileOptions& options() const { return options_; }

 private:
  std::expected<void, Error> keep_single_file_log();
  void link_current(const char* name) const;
  void prune() const;
  void warn(const char* what, const char* path, int error) const;

  TelemetryFileOptions options_;
  std::uint64_t next_sequence_ = 1;
  std::FILE* file_ = nullptr;
};

}  // namespace tclf::firmware
