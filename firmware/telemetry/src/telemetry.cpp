#include "tclf/firmware/telemetry.hpp"

#include <cerrno>
#include <chrono>
#include <cinttypes>
#include <cstring>

#include "tclf/core/trajectories/reference_reason.hpp"

namespace tclf::firmware {

std::size_t write_csv_header(std::FILE* file) {
  static constexpr const char* kHeader =
      "time_ns,t_s,state,reasons,status,x,y,theta,xd,yd,thetad,e1,e2,e3,u1r,u2r,u1_raw,u2_raw,"
      "u1,u2,left_radps,right_radps,V,G,latency_ns,compute_ns,drive_fault,drive_fault_code,"
      "drive_fault_node,ref_runtime,ref_id,ref_remaining_s,ref_staged,ref_last_sequence,"
      "ref_last_refusal,ref_refusal_sequence,ref_stale_requests,loc_accepted,loc_refused_non_"
      "finite,"
      "loc_refused_bad_covariance,loc_refused_covariance_too_large,loc_refused_too_old,"
      "loc_refused_from_future,loc_refused_jump_too_large,loc_refused_in_row,loc_last_refusal,"
      "loc_superseded,loc_map_to_odom_x,loc_map_to_odom_y,loc_map_to_odom_theta\n";
  return std::fputs(kHeader, file) >= 0 ? std::strlen(kHeader) : 0;
}

namespace {

// fprintf's count, 0 for an error.
std::size_t bytes(int n) { return n > 0 ? static_cast<std::size_t>(n) : 0; }

std::size_t write_localization(std::FILE* file, const TelemetryRecord& r) {
  std::size_t n = bytes(std::fprintf(file, ",%" PRIu64, r.loc_accepted));
  for (std::uint64_t refused : r.loc_refused) n += bytes(std::fprintf(file, ",%" PRIu64, refused));
  n += bytes(
      std::fprintf(file, ",%" PRIu32 ",%s,%" PRIu64 ",%.6f,%.6f,%.6f\n", r.loc_refused_in_row,
                   to_string(static_cast<CorrectionRefusal>(r.loc_last_refusal)), r.loc_superseded,
                   r.loc_map_to_odom[0], r.loc_map_to_odom[1], r.loc_map_to_odom[2]));
  return n;
}

}  // namespace

std::size_t write_csv_record(std::FILE* file, const TelemetryRecord& r) {
  const int n = std::fprintf(
      file,
      "%" PRId64 ",%.4f,%u,%" PRIu32 ",%" PRIu32
      ",%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,"
      "%.4f,%.4f,%.6g,%.6g,%" PRId64 ",%" PRId64 ",%u,0x%08" PRIX32 ",%u,%u,%" PRIu32
      ",%.4f,%u,%" PRIu32 ",%s,%" PRIu32 ",%" PRIu32,
      r.time_ns, r.t_s, static_cast<unsigned>(r.state), r.reasons, r.status, r.x[0], r.x[1], r.x[2],
      r.x_d[0], r.x_d[1], r.x_d[2], r.e[0], r.e[1], r.e[2], r.u_r[0], r.u_r[1], r.u_raw[0],
      r.u_raw[1], r.u[0], r.u[1], r.wheel_radps[0], r.wheel_radps[1], r.lyapunov_v, r.constraint_g,
      r.latency_ns, r.compute_ns, static_cast<unsigned>(r.drive_fault), r.drive_fault_code,
      static_cast<unsigned>(r.drive_fault_node), r.ref_runtime ? 1U : 0U, r.ref_id,
      r.ref_remaining_s, r.ref_staged ? 1U : 0U, r.ref_last_sequence,
      to_string(static_cast<ReferenceReason>(r.ref_last_refusal)), r.ref_refusal_sequence,
      r.ref_stale_requests);
  return bytes(n) + write_localization(file, r);
}

std::expected<void, tclf::Error> CsvTelemetryLogger::start(TelemetrySink& sink,
                                                           TelemetryFileOptions options) {
  stop();
  files_ = std::make_unique<TelemetryFileSet>(std::move(options));
  if (auto opened = files_->open_first(); !opened) {
    files_.reset();
    return std::unexpected(opened.error());
  }
  file_bytes_ = write_csv_header(files_->file());
  sink_ = &sink;
  flushed_at_ = std::chrono::steady_clock::now();
  stop_.store(false, std::memory_order_relaxed);
  thread_ = std::thread([this] {
    while (!stop_.load(std::memory_order_acquire)) {
      drain();
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    drain();
  });
  return {};
}

void CsvTelemetryLogger::drain() {
  TelemetryRecord record;
  while (sink_->try_pop(record)) {
    file_bytes_ += write_csv_record(files_->file(), record);
    written_.fetch_add(1, std::memory_order_relaxed);
    if (file_bytes_ >= files_->options().max_file_bytes) rotate();
  }
  const auto now = std::chrono::steady_clock::now();
  if (now - flushed_at_ >= std::chrono::seconds(1)) {
    std::fflush(files_->file());
    flushed_at_ = now;
  }
}

// The next file, or (when it cannot be made) the current one again for a second.
void CsvTelemetryLogger::rotate() {
  const auto now = std::chrono::steady_clock::now();
  if (now < retry_at_) return;
  if (auto next = files_->open_next(); !next) {
    if (files_->options().warn != nullptr) files_->options().warn(next.error().text.data());
    retry_at_ = now + std::chrono::seconds(1);
    return;
  }
  file_bytes_ = write_csv_header(files_->file());
  rotations_.fetch_add(1, std::memory_order_relaxed);
}

void CsvTelemetryLogger::stop() {
  if (thread_.joinable()) {
    stop_.store(true, std::memory_order_release);
    thread_.join();
  }
  files_.reset();
}

}  // namespace tclf::firmware
