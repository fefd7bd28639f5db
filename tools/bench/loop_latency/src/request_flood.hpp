#pragma once
// The request flood of tclf-loop-latency (--requests-per-s N): a thread at normal priority that
// submits N run-time references per second through the firmware's seam (ReferenceService::submit
// on the loop's ReferenceChannel, the call the SIL and the DDS front end make), and pose
// corrections through CorrectionService on the loop's CorrectionChannel, while the loop runs.
// The mix, in turns of 8 (the refused half outside the envelope E or malformed):
//   0, 4  a path of 100 points (5 m, gently curved) from the chair's pose, cruise 0.5 m/s: valid
//   2, 6  timed waypoints, 50 points over 5 m at 0.5 m/s from the chair's pose: valid
//   1     a path at cruise 1.5 m/s (above v_max of E)
//   3     timed waypoints at 2 m/s (above v_max)
//   5     a path turning tighter than v_min / yaw_rate_max
//   7     timed waypoints with a NaN
// A valid one is still refused (busy) while the previous one is being handed over, so the loop
// swaps to one accepted reference per cycle at most. Every 10th turn a correction: the chair's
// pose at its cycle's time (accepted), or one 5 s old (refused by the loop, too_old), or one
// with a negative variance (refused off-thread, bad_covariance), in turns.
// The chair's pose comes from the loop thread's LoopView, published after each cycle as the
// telemetry a planner reads would be.
#include <pthread.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/firmware/reference/reference_channel.hpp"
#include "tclf/firmware/reference/reference_service.hpp"
#include "tclf/firmware/reference/slot_exchange.hpp"

namespace tclf::bench {

// What the flood's client knows of the loop: its last cycle's report, in part.
struct LoopView {
  std::int64_t now_ns = 0;
  std::array<double, 3> pose{};  // the pose the loop controls with (map frame with localization)
  bool valid = false;
};
using LoopViewExchange = firmware::SlotExchange<LoopView, 1>;

struct FloodCounters {
  std::uint64_t submitted = 0;
  std::uint64_t accepted = 0;  // by ReferenceService (the loop may still drop it: superseded)
  std::uint64_t accepted_path = 0;
  std::uint64_t accepted_timed = 0;
  std::uint64_t refused = 0;
  std::array<std::uint64_t, 256> refused_by_reason{};  // index: ReferenceReason's value
  std::uint64_t late_turns = 0;  // turns submitted after the next one was due (client behind)
  std::uint64_t corrections_submitted = 0;
  std::uint64_t corrections_refused_off_thread = 0;  // CorrectionService's precheck
  double elapsed_s = 0.0;                            // from start() to stop()
};

class RequestFlood {
 public:
  // The service is created here (start-up: it may allocate). corrections may be null.
  RequestFlood(const firmware::FirmwareConfig& config, firmware::ReferenceChannel& references,
               firmware::CorrectionChannel* corrections, LoopViewExchange& view,
               double requests_per_s);
  ~RequestFlood();
  RequestFlood(const RequestFlood&) = delete;
  RequestFlood& operator=(const RequestFlood&) = delete;

  [[nodiscard]] bool ok() const { return service_ != nullptr; }
  // A thread of its own at SCHED_OTHER (the real-time thread's policy is not inherited); it
  // keeps the creating thread's CPU affinity, so with [loop] cpu or --cpu it shares the loop's.
  bool start();
  void stop();
  [[nodiscard]] const FloodCounters& counters() const { return counters_; }

 private:
  static void* thread_main(void* self);
  void run();
  void turn(std::uint64_t k, const LoopView& view);
  void correction(std::uint64_t k, const LoopView& view);

  std::unique_ptr<firmware::ReferenceService> service_;
  std::unique_ptr<firmware::CorrectionService> corrections_;
  std::unique_ptr<firmware::ReferenceRequest> request_;
  LoopViewExchange* view_;
  LoopViewExchange::Index view_slot_ = LoopViewExchange::reader_slot(0);
  std::int64_t period_ns_;
  std::uint32_t sequence_ = 0;
  std::uint32_t correction_sequence_ = 0;
  std::atomic<bool> stop_{false};
  pthread_t thread_{};
  bool running_ = false;
  FloodCounters counters_;
};

}  // namespace tclf::bench
