#pragma once
// Telemetry from the control loop to a logger thread. The loop pushes one record per cycle into
// a wait-free single-producer/single-consumer ring of compile-time capacity; when it is full the
// record is dropped and counted: the loop never waits. A logger thread drains it to CSV files
// (telemetry_files.hpp: a new file per start and per size cap, the newest few kept); the file
// work, rotation included, is the logger thread's alone.
#include <array>
#include <atomic>
#include <boost/lockfree/spsc_queue.hpp>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <expected>
#include <memory>
#include <thread>

#include "tclf/core/error.hpp"
#include "tclf/firmware/localization/pose_corrector.hpp"
#include "tclf/firmware/telemetry_files.hpp"

namespace tclf::firmware {

struct TelemetryRecord {
  std::int64_t time_ns = 0;     // loop clock at the start of the cycle
  double t_s = 0.0;             // trajectory time (0 when not tracking)
  std::uint8_t state = 0;       // ControllerState
  std::uint32_t reasons = 0;    // fault_bit
  std::uint32_t status = 0;     // status_bit
  double x[3]{};                // odometry pose (x, y, θ) in the trajectory frame
  double x_d[3]{};              // desired pose
  double e[3]{};                // e = x − x_d, e3 wrapped
  double u_r[2]{};              // reference input (v, ω)
  double u_raw[2]{};            // controller output before the rate limiter
  double u[2]{};                // command sent (after limiter and quantisation check)
  double wheel_radps[2]{};      // decoded per-wheel setpoints (left, right)
  double lyapunov_v = 0.0;      // V(t, e) (87)
  double constraint_g = 0.0;    // G(x, u) of the command sent (≤ 0 inside U)
  std::int64_t latency_ns = 0;  // actual − planned wake-up
  std::int64_t compute_ns = 0;
  // What the drive profile reports this cycle (drive_profile.hpp): DriveFault, the EMCY error
  // code / SDO abort code / ODrive axis error, and the node ID of the first fault.
  std::uint8_t drive_fault = 0;
  std::uint32_t drive_fault_code = 0;
  std::uint8_t drive_fault_node = 0;
  // The active reference and the last request's answer (reference_channel.hpp ReferenceStatus,
  // the fields of the ReferenceStatus message); t_s above is the progress on it.
  bool ref_runtime = false;                // false: the config's [trajectory]
  std::uint32_t ref_id = 0;                // trajectory_id of the active run-time reference
  double ref_remaining_s = 0.0;            // duration − t
  bool ref_staged = false;                 // an append or cancel waits for its start time
  std::uint32_t ref_last_sequence = 0;     // of the last request answered
  std::uint8_t ref_last_refusal = 0;       // ReferenceReason of the newest refusal (0 = none)
  std::uint32_t ref_refusal_sequence = 0;  // ... and its request's sequence
  std::uint32_t ref_stale_requests = 0;    // replayed or duplicated requests (stale_sequence)
  // [localization] (correction_channel.hpp LocalizationStatus); all 0 when off.
  std::uint64_t loc_accepted = 0;
  // Refused, by CorrectionRefusal 1 .. 6: non_finite, bad_covariance, covariance_too_large,
  // too_old, from_future, jump_too_large.
  std::array<std::uint64_t, kCorrectionRefusalCount - 1> loc_refused{};
  std::uint32_t loc_refused_in_row = 0;
  std::uint8_t loc_last_refusal = 0;  // CorrectionRefusal of the newest refusal (0 = none)
  std::uint64_t loc_superseded = 0;   // replaced in the channel before the loop took them
  double loc_map_to_odom[3]{};        // map→odom (x, y, θ) of the latest accepted correction
};

inline constexpr std::size_t kTelemetryCapacity = 4096;

class TelemetrySink {
 public:
  // Loop side: never blocks, never allocates. Returns false (and counts) when full.
  bool try_push(const TelemetryRecord& record) {
    if (queue_.push(record)) {
      return true;
    }
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  // Consumer side.
  bool try_pop(TelemetryRecord& record) { return queue_.pop(record); }
  [[nodiscard]] std::uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  boost::lockfree::spsc_queue<TelemetryRecord, boost::lockfree::capacity<kTelemetryCapacity>>
      queue_;
  std::atomic<std::uint64_t> dropped_{0};
};

// Writes the CSV header line and one line per record; each returns the bytes written.
// ref_last_refusal and loc_last_refusal are written as the reason's name (reference_reason.hpp,
// pose_corrector.hpp), so a log says what to do about it.
std::size_t write_csv_header(std::FILE* file);
std::size_t write_csv_record(std::FILE* file, const TelemetryRecord& record);

// Logger thread: drains a sink into the CSV files of a directory until stop(). Not real-time;
// runs at normal priority, polling every few milliseconds, flushing at least once a second (a
// crash loses at most that). A file that reaches max_file_bytes is closed and the next begun
// (every file starts with the header); if the next cannot be made, the current one grows on,
// options.warn says why, and it is tried again a second later.
class CsvTelemetryLogger {
 public:
  CsvTelemetryLogger() = default;
  CsvTelemetryLogger(const CsvTelemetryLogger&) = delete;
  CsvTelemetryLogger& operator=(const CsvTelemetryLogger&) = delete;
  ~CsvTelemetryLogger() { stop(); }

  // Opens the first file (the error names the directory and what to do) and starts the thread.
  std::expected<void, tclf::Error> start(TelemetrySink& sink, TelemetryFileOptions options);
  void stop();  // drains what is left, closes the file
  [[nodiscard]] std::uint64_t written() const { return written_.load(std::memory_order_relaxed); }
  // Files begun after the first because the current one was full.
  [[nodiscard]] std::uint64_t rotations() const {
    return rotations_.load(std::memory_order_relaxed);
  }

 private:
  void drain();
  void rotate();
  TelemetrySink* sink_ = nullptr;
  std::unique_ptr<TelemetryFileSet> files_;
  std::uint64_t file_bytes_ = 0;
  std::chrono::steady_clock::time_point retry_at_{};
  std::chrono::steady_clock::time_point flushed_at_{};
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> written_{0};
  std::atomic<std::uint64_t> rotations_{0};
};

}  // namespace tclf::firmware
