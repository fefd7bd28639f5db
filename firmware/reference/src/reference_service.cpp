// ReferenceService (reference_service.hpp): a request → core's builders → U with margin → the
// start-mode checks against the loop's snapshot → the channel's back slot, published.
#include "tclf/firmware/reference/reference_service.hpp"

#include <algorithm>
#include <cmath>
#include <span>

#include "tclf/core/angle.hpp"

namespace tclf::firmware {

namespace {

using R = ReferenceReason;

std::unexpected<ReferenceRefusal> refuse(const ReferenceRefusal& refusal) {
  return std::unexpected(refusal);
}

}  // namespace

const char* to_string(RequestKind kind) {
  switch (kind) {
    case RequestKind::timed:
      return "timed";
    case RequestKind::path:
      return "path";
    case RequestKind::cancel:
      return "cancel";
  }
  return "unknown";
}

const char* to_string(StartMode mode) {
  switch (mode) {
    case StartMode::replace:
      return "replace";
    case StartMode::append:
      return "append";
    case StartMode::cancel:
      return "cancel";
  }
  return "unknown";
}

std::expected<ReferenceService, tclf::Error> ReferenceService::create(const FirmwareConfig& config,
                                                                      ReferenceChannel& channel) {
  auto trajectory = make_trajectory(config.trajectory);
  if (!trajectory) return std::unexpected(trajectory.error());
  auto constraint = make_constraint(config);
  if (!constraint) return std::unexpected(constraint.error());
  return ReferenceService(config, channel, *trajectory, *constraint);
}

ReferenceService::ReferenceService(const FirmwareConfig& config, ReferenceChannel& channel,
                                   TrajectoryVariant trajectory, ConstraintVariant constraint)
    : channel_(&channel),
      config_(config.envelope),
      envelope_(envelope_of(config.envelope)),
      trajectory_(trajectory),
      constraint_(constraint),
      // At least two loop periods: the loop must see the reference before it is due.
      lead_s_(std::max(static_cast<double>(config.envelope.handover_lead_ms),
                       2.0 * static_cast<double>(config.loop.period_ms)) *
              1e-3) {
  // A service started on a running loop (a transport restarted): count from what it has taken.
  if (auto fresh = channel_->snapshots.take(snapshot_slot_)) snapshot_slot_ = *fresh;
  published_ = channel_->snapshots.slot(snapshot_slot_).taken;
}

// What needs no loop state: the sequence, [envelope] mode, kind against mode, capacity.
ReferenceAnswer ReferenceService::check_request(const ReferenceRequest& rq) const {
  if (has_sequence_ && !(rq.sequence > last_sequence_)) {
    return refuse(ReferenceRefusal::make(
        R::stale_sequence,
        "sequence %u is not newer than the last request's %u: a replay or a duplicate; number "
        "each request one higher than the last",
        static_cast<unsigned>(rq.sequence), static_cast<unsigned>(last_sequence_)));
  }
  if (config_.mode == EnvelopeMode::off) {
    return refuse(ReferenceRefusal::make(
        R::envelope_off,
        "[envelope] mode = \"off\": no run-time references are accepted; set mode = "
        "\"certified\" (tools/estimate-region --envelope --certify) or \"uncertified\""));
  }
  const bool kind_ok = rq.kind == RequestKind::timed || rq.kind == RequestKind::path ||
                       rq.kind == RequestKind::cancel;
  const bool mode_ok =
      rq.mode == StartMode::replace || rq.mode == StartMode::append || rq.mode == StartMode::cancel;
  if (!kind_ok || !mode_ok || (rq.kind == RequestKind::cancel) != (rq.mode == StartMode::cancel)) {
    return refuse(ReferenceRefusal::make(
        R::malformed_request,
        "kind %u (%s) with start mode %u (%s): a cancel is kind cancel with mode cancel, a "
        "timed or path reference is replace or append",
        static_cast<unsigned>(rq.kind), to_string(rq.kind), static_cast<unsigned>(rq.mode),
        to_string(rq.mode)));
  }
  if (rq.kind != RequestKind::cancel && rq.count > kMaxReferencePoints) {
    return refuse(ReferenceRefusal::make(R::too_many_points,
                                         "%zu points: at most %zu; split it and append the rest",
                                         rq.count, kMaxReferencePoints));
  }
  return {};
}

// Each publication must have reached the loop before the next is checked against its state.
ReferenceAnswer ReferenceService::check_handover(const ReferenceRequest& rq,
                                                 const LoopSnapshot& s) const {
  if (s.taken < published_ || channel_->references.pending()) {
    return refuse(ReferenceRefusal::make(
        R::busy,
        "the previous reference is still being handed over to the loop: send again after one "
        "loop period"));
  }
  if (rq.mode == StartMode::append && s.staged) {
    return refuse(ReferenceRefusal::make(
        R::busy,
        "request %u (append or cancel) still waits for its start: append after it has "
        "started, or replace or cancel instead",
        static_cast<unsigned>(s.staged_sequence)));
  }
  if (rq.mode != StartMode::replace && s.state != ControllerState::tracking) {
    return refuse(ReferenceRefusal::make(
        R::not_tracking, "%s needs the controller in TRACKING, it is %s: send a replace instead",
        to_string(rq.mode), to_string(s.state)));
  }
  return {};
}

Reference<3, 2> ReferenceService::current_reference(const LoopSnapshot& s, double t_s) const {
  // The loop holds the active slot and never writes it; this thread writes only its back slot.
  if (s.runtime_active) return channel_->references.slot(s.active_slot).trajectory.reference(t_s);
  return reference_at(trajectory_, t_s);
}

ReferenceAnswer ReferenceService::build_cancel(const LoopSnapshot& s,
                                               RuntimeTrajectory& out) const {
  if (!s.runtime_active) {
    return refuse(ReferenceRefusal::make(
        R::not_runtime_reference,
        "the active reference is the config's [trajectory], not a run-time one: stop it with a "
        "supervisor disable (a controlled stop)"));
  }
  out = channel_->references.slot(s.active_slot).trajectory;  // 73 KB, off the loop
  CancelOptions options;
  return decelerate_to_stop(out, s.t_s + lead_s_, envelope_, options);
}

ReferenceAnswer ReferenceService::build(const ReferenceRequest& rq, const LoopSnapshot& s,
                                        RuntimeTrajectory& out) {
  if (rq.kind == RequestKind::cancel) return build_cancel(s, out);
  if (rq.kind == RequestKind::timed) {
    TimedOptions options;
    options.heading_tolerance_rad = config_.timed_heading_tolerance_rad;
    return build_timed(std::span(rq.points_timed.data(), rq.count), envelope_, options, out);
  }
  std::copy_n(rq.points_path.begin(), rq.count, path_.begin());
  PathOptions options;
  options.cruise_mps = rq.cruise_mps;
  options.end_mps = rq.end_mps;
  // Start at the speed of the reference it continues: an append at the current end speed; a
  // replace while moving at the current reference speed (within E); from rest at v_min.
  if (rq.mode == StartMode::append) {
    // A leg streamed at the previous leg's end speed: the time law and the curved geometry give
    // that speed back only to rounding, a hair above the cruise. Within the join tolerance it is
    // the cruise (check_join still compares the two); further above, the path is refused.
    const double end_mps = current_reference(s, s.duration_s).u_r(0);
    const bool at_cruise =
        end_mps > rq.cruise_mps && end_mps - rq.cruise_mps <= config_.join_speed_mps;
    options.start_mps = at_cruise ? rq.cruise_mps : end_mps;
  } else if (s.state == ControllerState::tracking) {
    options.start_mps =
        std::clamp(current_reference(s, s.t_s).u_r(0), envelope_.v_min_mps, envelope_.v_max_mps);
  }
  return build_path(std::span(path_.data(), rq.count), envelope_, options, out);
}

ReferenceAnswer ReferenceService::check_replace(const LoopSnapshot& s,
                                                const RuntimeTrajectory& next) const {
  if (s.state == ControllerState::idle) return {};  // the loop applies it only while IDLE
  const Reference<3, 2> start = next.reference(0.0);
  const Vec<3> x(s.pose[0], s.pose[1], s.pose[2]);
  const double gap_m = (x.head<2>() - start.x_d.head<2>()).norm();
  if (!(gap_m <= config_.replace_distance_m)) {
    return refuse(ReferenceRefusal::make(
        R::replace_too_far,
        "the new reference starts %.3f m from the chair at (%.3f, %.3f) (envelope."
        "replace_distance_m = %.3f m): start it at the chair",
        gap_m, x(0), x(1), config_.replace_distance_m));
  }
  const double e3 = wrap_angle(x(2) - start.x_d(2));
  if (!(std::abs(e3) <= config_.replace_heading_rad)) {
    return refuse(ReferenceRefusal::make(
        R::replace_heading,
        "the new reference starts heading %.3f rad, the chair heads %.3f rad (envelope."
        "replace_heading_rad = %.3f rad): start it along the chair's heading",
        start.x_d(2), x(2), config_.replace_heading_rad));
  }
  const double alpha = config_.alpha_max;
  if (config_.mode == EnvelopeMode::certified && alpha > 0.0) {
    const Vec<3> e(x(0) - start.x_d(0), x(1) - start.x_d(1), e3);
    const double v = UnicycleTclf::V(e, start);  // (87)
    if (!(v < alpha)) {
      return refuse(ReferenceRefusal::make(
          R::replace_outside_region,
          "the chair would start at V(e) = %.4g, outside W (alpha_max(E) = %.4g, Definition "
          "4): start the new reference closer to the chair",
          v, alpha));
    }
  }
  return {};
}

ReferenceAnswer ReferenceService::check_append(const LoopSnapshot& s,
                                               const RuntimeTrajectory& next) const {
  if (!(s.duration_s - s.t_s >= lead_s_)) {
    return refuse(ReferenceRefusal::make(
        R::time_outside_reference,
        "the current reference ends in %.3f s, sooner than the hand-over needs (%.3f s, "
        "envelope.handover_lead_ms): send a replace instead",
        std::max(0.0, s.duration_s - s.t_s), lead_s_));
  }
  JoinTolerances tol;
  tol.position_m = config_.join_position_m;
  tol.heading_rad = config_.join_heading_rad;
  tol.speed_mps = config_.join_speed_mps;
  tol.yaw_rate_radps = config_.join_yaw_rate_radps;
  if (s.runtime_active) {
    return check_join(channel_->references.slot(s.active_slot).trajectory, s.duration_s, next, tol);
  }
  return std::visit(
      [&](const auto& current) { return check_join(current, s.duration_s, next, tol); },
      trajectory_);
}

void ReferenceService::record(std::uint32_t sequence, const ReferenceAnswer& answer) {
  has_sequence_ = true;
  last_sequence_ = std::max(last_sequence_, sequence);
  channel_->last_answer.store(ReferenceChannel::kValid | sequence, std::memory_order_release);
  if (!answer) {
    const std::uint64_t packed = ReferenceChannel::kValid |
                                 (static_cast<std::uint64_t>(sequence) << 8U) |
                                 static_cast<std::uint64_t>(answer.error().reason);
    channel_->last_refusal.store(packed, std::memory_order_release);
  }
}

// A replay or duplicate is counted, not recorded as an answer: recording it would make the
// status say that request N (the replayed number, often the active reference's) was refused.
void ReferenceService::count_stale(std::uint32_t sequence) {
  const std::uint64_t count = (channel_->stale.load(std::memory_order_relaxed) >> 32U) + 1U;
  const std::uint64_t saturated = std::min<std::uint64_t>(count, 0xFFFFFFFFU);
  channel_->stale.store((saturated << 32U) | sequence, std::memory_order_release);
}

ReferenceAnswer ReferenceService::submit(const ReferenceRequest& rq) {
  ReferenceAnswer answer = check_request(rq);
  if (!answer) {
    if (answer.error().reason == R::stale_sequence) {
      count_stale(rq.sequence);
    } else {
      record(rq.sequence, answer);
    }
    return answer;
  }
  if (auto fresh = channel_->snapshots.take(snapshot_slot_)) snapshot_slot_ = *fresh;
  const LoopSnapshot s = channel_->snapshots.slot(snapshot_slot_);
  ReferenceSlot& slot = channel_->references.back();
  answer = check_handover(rq, s);
  if (answer) answer = build(rq, s, slot.trajectory);
  if (answer) {
    answer =
        std::visit([&](const auto& u) { return check_in_envelope(slot.trajectory, envelope_, u); },
                   constraint_);
  }
  if (answer && rq.mode == StartMode::replace) answer = check_replace(s, slot.trajectory);
  if (answer && rq.mode == StartMode::append) answer = check_append(s, slot.trajectory);
  record(rq.sequence, answer);
  if (!answer) return answer;
  slot.ticket.sequence = rq.sequence;
  // A cancel is the active reference slowed down: it keeps that reference's id.
  slot.ticket.trajectory_id = rq.mode == StartMode::cancel ? s.active_id : rq.trajectory_id;
  slot.ticket.mode = rq.mode;
  slot.ticket.base_generation = s.generation;
  slot.ticket.start_at_s = rq.mode == StartMode::append   ? s.duration_s
                           : rq.mode == StartMode::cancel ? s.t_s + lead_s_
                                                          : 0.0;
  slot.ticket.idle_only = rq.mode == StartMode::replace && s.state == ControllerState::idle;
  channel_->references.publish();
  ++published_;
  return answer;
}

}  // namespace tclf::firmware
