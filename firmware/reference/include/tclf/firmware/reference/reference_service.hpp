#pragma once
// Run-time references checked OFF the real-time thread. submit() runs core's builders (finite
// values, times, capacity, u_r and u̇1r in E at every sample: runtime_trajectory.hpp), then
// G(x_d, u_r) ≤ −margin at every sample (Assumption 2 with the certificate's margin, core
// check_in_envelope), then the start-mode checks against the loop's last snapshot:
//   replace  unless IDLE: the chair within [envelope] replace_distance_m of p_d(0), its heading
//            within replace_heading_rad of x3d(0), and with a certified E, V(e) < alpha_max(E)
//            (the chair starts inside W, Definition 4)
//   append   TRACKING; the new reference starts where the current one ends (core check_join,
//            [envelope] join_*), at least handover_lead_ms before that end
//   cancel   TRACKING on a run-time reference: the same path from handover_lead_ms after the
//            loop's last time on, slowing to v_min at the envelope's deceleration (core
//            decelerate_to_stop); the loop's controlled stop takes it to rest at the end
// An accepted reference is written into the channel's back slot and published; the loop takes
// it at a cycle boundary (ReferenceSwitch). Each refusal has a reason (reference_reason.hpp) and
// a message a person can act on; the last answer's sequence and the newest refusal go to the
// status (ReferenceStatus). A request not newer than the last one (stale_sequence: a replay or a
// duplicate) is refused to its sender and counted in the status (stale_requests), but is not an
// answer: it leaves the last answer and refusal as they were. One thread calls submit() (the
// transport's), with about 64 KB of stack for core's builders; nothing here allocates after
// create().
#include <cstdint>
#include <expected>

#include "tclf/core/error.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/reference/reference_channel.hpp"
#include "tclf/firmware/reference/reference_request.hpp"

namespace tclf::firmware {

using ReferenceAnswer = std::expected<void, ReferenceRefusal>;

class ReferenceService {
 public:
  // Start-up (may allocate): E, U, the config's trajectory (what an append joins before any
  // run-time reference) and the tolerances.
  static std::expected<ReferenceService, tclf::Error> create(const FirmwareConfig& config,
                                                             ReferenceChannel& channel);

  // One service per channel (it is the channel's only writer and snapshot reader).
  ReferenceService(const ReferenceService&) = delete;
  ReferenceService& operator=(const ReferenceService&) = delete;
  ReferenceService(ReferenceService&&) noexcept = default;
  ReferenceService& operator=(ReferenceService&&) noexcept = default;

  // Checks the request and, if accepted, hands it to the loop. Not real-time safe (tens of ms
  // for 512 points); never blocks on the loop.
  ReferenceAnswer submit(const ReferenceRequest& request);

 private:
  ReferenceService(const FirmwareConfig& config, ReferenceChannel& channel,
                   TrajectoryVariant trajectory, ConstraintVariant constraint);

  ReferenceAnswer check_request(const ReferenceRequest& request) const;
  ReferenceAnswer check_handover(const ReferenceRequest& request, const LoopSnapshot& s) const;
  ReferenceAnswer build(const ReferenceRequest& request, const LoopSnapshot& s,
                        RuntimeTrajectory& out);
  ReferenceAnswer build_cancel(const LoopSnapshot& s, RuntimeTrajectory& out) const;
  ReferenceAnswer check_replace(const LoopSnapshot& s, const RuntimeTrajectory& next) const;
  ReferenceAnswer check_append(const LoopSnapshot& s, const RuntimeTrajectory& next) const;
  [[nodiscard]] Reference<3, 2> current_reference(const LoopSnapshot& s, double t_s) const;
  void record(std::uint32_t sequence, const ReferenceAnswer& answer);
  void count_stale(std::uint32_t sequence);

  ReferenceChannel* channel_;
  EnvelopeConfig config_;
  ReferenceEnvelope envelope_;
  TrajectoryVariant trajectory_;  // the config's [trajectory]
  ConstraintVariant constraint_;
  double lead_s_;
  SlotExchange<LoopSnapshot, 1>::Index snapshot_slot_ =
      SlotExchange<LoopSnapshot, 1>::reader_slot(0);
  std::uint64_t published_ = 0;  // publications the loop has to take before the next check
  bool has_sequence_ = false;
  std::uint32_t last_sequence_ = 0;
  std::array<PathPoint, kMaxReferencePoints> path_{};  // a path request's points, for build_path
};

}  // namespace tclf::firmware
