#pragma once
// Why a run-time reference was refused: the one list of refusal reasons, for core's checks
// (runtime_trajectory.hpp, envelope.hpp) and the firmware's start-mode checks alike. Each reason
// has a stable numeric value (it goes on the CAN bus and over DDS: never renumber, never reuse a
// value; add new ones in the gaps) and a snake_case name. A refusal carries the reason and a
// message a person can act on (which point, which time, which limit), in a fixed buffer.
#include <array>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <string_view>

namespace tclf {

enum class ReferenceReason : std::uint8_t {
  ok = 0,
  // The request's shape (core).
  empty = 1,                      // no points
  too_few_points = 2,             // one point: a reference needs at least 2
  too_many_points = 3,            // more than the capacity (512)
  non_finite = 4,                 // NaN or Inf in a point, a time, a speed or a heading
  time_not_increasing = 5,        // timed: a time equal to or before the previous one
  time_not_starting_at_zero = 6,  // timed: times are relative to the start, the first must be 0
  zero_length = 7,                // two consecutive points coincide, or the path has no length
  reverses = 8,                   // consecutive segments turn by more than 170°: a reversal
  heading_inconsistent = 9,       // a given heading is not the direction of travel (2)
  spline_ill_conditioned = 10,    // the spline solve failed for this spacing of the points
  turn_too_sharp = 11,            // the spline turns by more than 160° between two points
  // The reference against the envelope E and the input set U (core).
  speed_below_envelope = 20,           // u1r < v_min somewhere (the reference would stop)
  speed_above_envelope = 21,           // u1r > v_max somewhere
  yaw_rate_outside_envelope = 22,      // |u2r| > yaw_rate_max somewhere
  accel_outside_envelope = 23,         // u̇1r outside [−decel_max, accel_max] somewhere
  outside_input_set = 24,              // G(x_d, u_r) > −margin somewhere (Assumption 2)
  cruise_speed_outside_envelope = 25,  // untimed: cruise (or start/end) speed not in [v_min, v_max]
  curvature_outside_envelope = 26,     // untimed: a turn tighter than v_min / yaw_rate_max
  path_too_short = 27,                 // untimed: the requested start/end speeds do not fit
  reference_inconsistent = 28,         // ẋ_d ≠ g(x_d) u_r (2): the heading is not the travel
  envelope_invalid = 29,               // E itself: bounds out of order, or E not inside int U
  // Joins and cancel (core).
  join_position = 40,           // the next reference does not start where the current one is
  join_heading = 41,            // ... nor facing the same way
  join_input = 42,              // ... nor with the same u_r = (v, ω)
  time_outside_reference = 43,  // a join or cancel time outside [0, duration]
  cancel_infeasible = 44,       // no deceleration along the path inside E from there
  // Start-mode checks (the firmware's; core never returns these).
  not_idle = 60,                // the start mode needs the controller in IDLE
  replace_too_far = 61,         // replace: the chair is too far from the new reference's start
  replace_heading = 62,         // replace: the chair's heading is too far from the start heading
  replace_outside_region = 63,  // replace: the chair would start outside W (V̄(e) ≥ alpha_max)
  envelope_off = 64,            // [envelope] mode = "off": no run-time references accepted
  busy = 65,                    // no free reference buffer (a request is still being handed over)
  malformed_request = 66,       // kind and start mode disagree, or an unknown kind or mode
  not_tracking = 67,            // append and cancel need the controller in TRACKING
  not_runtime_reference = 68,   // cancel: the active reference is the config's [trajectory]
  stale_sequence = 69,          // the sequence number is not newer than the last one (a replay)
  superseded = 70,              // accepted, then dropped at the hand-off: the loop's state moved on
};

struct ReferenceReasonInfo {
  ReferenceReason reason;
  const char* name;
  const char* action;  // what the sender does about it (the status decoders and docs print it)
};

// Every reason with its name and action, in value order: to_string(), the ReferenceStatus DBC
// value table, the refusal table of docs/protocol.md and the tests read this table.
inline constexpr std::array kReferenceReasons{
    ReferenceReasonInfo{ReferenceReason::ok, "ok", "Not a refusal: no request has been refused"},
    ReferenceReasonInfo{ReferenceReason::empty, "empty",
                        "The request has no points: send at least 2"},
    ReferenceReasonInfo{ReferenceReason::too_few_points, "too_few_points",
                        "One point is not a reference: send at least 2"},
    ReferenceReasonInfo{
        ReferenceReason::too_many_points, "too_many_points",
        "More than 512 points: split the reference into legs and send them with append"},
    ReferenceReasonInfo{ReferenceReason::non_finite, "non_finite",
                        "NaN or Inf in a point, time, speed or heading: fix the sender"},
    ReferenceReasonInfo{ReferenceReason::time_not_increasing, "time_not_increasing",
                        "Timed: each time must be after the previous one; remove duplicates"},
    ReferenceReasonInfo{ReferenceReason::time_not_starting_at_zero, "time_not_starting_at_zero",
                        "Timed: times are relative to the start; make the first one 0"},
    ReferenceReasonInfo{
        ReferenceReason::zero_length, "zero_length",
        "Two consecutive points coincide, or the path has no length: drop the repeated point"},
    ReferenceReasonInfo{
        ReferenceReason::reverses, "reverses",
        "The path turns back on itself (over 170 degrees): send the reversal as its own leg"},
    ReferenceReasonInfo{
        ReferenceReason::heading_inconsistent, "heading_inconsistent",
        "A given heading is not the direction of travel: omit headings or fix them"},
    ReferenceReasonInfo{
        ReferenceReason::spline_ill_conditioned, "spline_ill_conditioned",
        "The spline cannot be fitted to this spacing: space the points more evenly"},
    ReferenceReasonInfo{
        ReferenceReason::turn_too_sharp, "turn_too_sharp",
        "The spline turns over 160 degrees between two points: add points in the turn"},
    ReferenceReasonInfo{ReferenceReason::speed_below_envelope, "speed_below_envelope",
                        "The reference speed drops below [envelope] v_min_mps: bring the times "
                        "closer together"},
    ReferenceReasonInfo{
        ReferenceReason::speed_above_envelope, "speed_above_envelope",
        "The reference speed exceeds [envelope] v_max_mps: space the times further apart"},
    ReferenceReasonInfo{
        ReferenceReason::yaw_rate_outside_envelope, "yaw_rate_outside_envelope",
        "The yaw rate exceeds [envelope] yaw_rate_max_radps: widen the turn or slow down"},
    ReferenceReasonInfo{ReferenceReason::accel_outside_envelope, "accel_outside_envelope",
                        "The acceleration exceeds [envelope] accel_max_mps2 / decel_max_mps2: "
                        "change speed more gently"},
    ReferenceReasonInfo{ReferenceReason::outside_input_set, "outside_input_set",
                        "u_r comes within the certificate's margin of the edge of U: slow down"},
    ReferenceReasonInfo{
        ReferenceReason::cruise_speed_outside_envelope, "cruise_speed_outside_envelope",
        "Path: the cruise or end speed is outside [envelope] v_min_mps .. v_max_mps"},
    ReferenceReasonInfo{ReferenceReason::curvature_outside_envelope, "curvature_outside_envelope",
                        "Path: a turn tighter than v_min_mps / yaw_rate_max_radps: widen it"},
    ReferenceReasonInfo{
        ReferenceReason::path_too_short, "path_too_short",
        "Path: too short to reach and leave the requested speeds: lengthen it or lower the speeds"},
    ReferenceReasonInfo{
        ReferenceReason::reference_inconsistent, "reference_inconsistent",
        "The heading is not the direction of travel (2): fix the headings or omit them"},
    ReferenceReasonInfo{
        ReferenceReason::envelope_invalid, "envelope_invalid",
        "[envelope] itself is invalid (bounds out of order or not inside U): fix the config"},
    ReferenceReasonInfo{
        ReferenceReason::join_position, "join_position",
        "Append: the new leg does not start where the current one ends: start it there"},
    ReferenceReasonInfo{ReferenceReason::join_heading, "join_heading",
                        "Append: the new leg does not start with the current one's end heading"},
    ReferenceReasonInfo{
        ReferenceReason::join_input, "join_input",
        "Append: the new leg's start speed and yaw rate differ from the current one's end"},
    ReferenceReasonInfo{
        ReferenceReason::time_outside_reference, "time_outside_reference",
        "The join or cancel time is outside the active reference: the leg has ended"},
    ReferenceReasonInfo{
        ReferenceReason::cancel_infeasible, "cancel_infeasible",
        "Cancel: no stop inside [envelope] from here along the path: disable stops instead"},
    ReferenceReasonInfo{
        ReferenceReason::not_idle, "not_idle",
        "This start mode needs the controller in IDLE: disable first, or use append"},
    ReferenceReasonInfo{
        ReferenceReason::replace_too_far, "replace_too_far",
        "Replace: the chair is farther than [envelope] replace_distance_m from the start"},
    ReferenceReasonInfo{
        ReferenceReason::replace_heading, "replace_heading",
        "Replace: the chair's heading is beyond [envelope] replace_heading_rad of the start"},
    ReferenceReasonInfo{
        ReferenceReason::replace_outside_region, "replace_outside_region",
        "Replace: the chair would start outside the certified region W: start nearer"},
    ReferenceReasonInfo{
        ReferenceReason::envelope_off, "envelope_off",
        "[envelope] mode is off: set it to certified to accept run-time references"},
    ReferenceReasonInfo{
        ReferenceReason::busy, "busy",
        "The previous request is still being handed over: resend after the next status"},
    ReferenceReasonInfo{ReferenceReason::malformed_request, "malformed_request",
                        "Kind and start mode disagree, or unknown: cancel goes with cancel only"},
    ReferenceReasonInfo{
        ReferenceReason::not_tracking, "not_tracking",
        "Append and cancel need the controller in TRACKING: send enable first, or replace"},
    ReferenceReasonInfo{
        ReferenceReason::not_runtime_reference, "not_runtime_reference",
        "Cancel needs a run-time reference: the config's [trajectory] is active; send disable"},
    ReferenceReasonInfo{
        ReferenceReason::stale_sequence, "stale_sequence",
        "The sequence number is not newer than the last one: increase it for every request"},
    ReferenceReasonInfo{
        ReferenceReason::superseded, "superseded",
        "Accepted, then dropped: the active reference or state changed first; check it and resend"},
};

// The reason's name ("unknown" for a value not in the table, e.g. one read off the bus).
[[nodiscard]] constexpr const char* to_string(ReferenceReason reason) {
  for (const ReferenceReasonInfo& info : kReferenceReasons) {
    if (info.reason == reason) return info.name;
  }
  return "unknown";
}

// What to do about the reason ("" for a value not in the table).
[[nodiscard]] constexpr const char* action_of(ReferenceReason reason) {
  for (const ReferenceReasonInfo& info : kReferenceReasons) {
    if (info.reason == reason) return info.action;
  }
  return "";
}

// A refusal: the reason and what to do about it.
struct ReferenceRefusal {
  ReferenceReason reason = ReferenceReason::ok;
  std::array<char, 256> text{};

  [[nodiscard]] std::string_view message() const { return {text.data()}; }

  [[gnu::format(printf, 2, 3)]] static ReferenceRefusal make(ReferenceReason reason,
                                                             const char* format, ...) {
    ReferenceRefusal refusal;
    refusal.reason = reason;
    va_list args;
    va_start(args, format);
    std::vsnprintf(refusal.text.data(), refusal.text.size(), format, args);
    va_end(args);
    return refusal;
  }
};

}  // namespace tclf
