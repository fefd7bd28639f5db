#pragma once
// Software-in-the-loop: the firmware's ControlLoop and the simulated wheelchair (RobotSimNode)
// on the in-process virtual bus with the SimulatedClock, lock-step and deterministic. Each
// period: advance the clock one period, poll the drive (it applies the commands of the previous
// cycle from the moment they were sent, then publishes), run loop.cycle(). A supervisor endpoint
// sends enable after a settle time; an observer endpoint decodes what was really on the bus.
#include <cstdint>
#include <expected>
#include <string>
#include <string_view>
#include <vector>

#include "tclf/core/error.hpp"

namespace tclf::sil {

struct SilOptions {
  std::string config_path;
  std::string out_dir;      // empty: write nothing (tests)
  std::string scenario;     // empty: the config file's stem
  double duration_s = 0.0;  // 0: settle + trajectory + 10 s for STOPPING -> IDLE
  double settle_s = 0.5;    // time before the first enable
  bool quiet = false;
  // Non-empty: every frame on the virtual bus as a candump -L line "(t) vcan0 ID#DATA", t the
  // frame's delivery time on the simulated clock (which starts at 1 s). canplayer -I replays it;
  // tclf-hil replay feeds its drive and supervisor frames to a real tclf-controller.
  std::string candump_path;
  // Non-empty: overrides [drive] profile ("tclf", "cia402", "odrive") for the controller and the
  // simulated drives alike (the scenario name gets "_<profile>" when it is the file's stem).
  std::string drive_profile;
  // false (--no-localizer): [sim]'s simulated localizer sends nothing, so [localization] gets no
  // corrections: the same run on odometry alone.
  bool localizer = true;
};

// The answer to one scripted run-time reference request ([[sil.request]], sil_script.hpp).
struct RequestAnswer {
  double at_s = 0.0;  // when the SIL sent it (its clock)
  std::uint32_t sequence = 0;
  std::uint32_t trajectory_id = 0;
  std::string mode;  // replace, append, cancel
  std::string kind;  // timed, path, cancel
  std::size_t points = 0;
  bool accepted = false;
  std::string reason;  // reference_reason.hpp name; "ok" when accepted
  int reason_code = 0;
  std::string message;  // the refusal's message, empty when accepted
  std::string state;    // the controller's state when it was sent
};

struct SilSummary {
  std::string scenario;
  std::uint64_t cycles = 0;
  double max_constraint_value = 0.0;   // max G(x, u) over every DriveCommand on the bus
  std::uint64_t violating_cycles = 0;  // cycles whose command had G > 0
  std::uint64_t command_frames = 0;
  double iae_error_norm = 0.0;         // ∫‖e‖ dt over TRACKING (odometry pose vs reference)
  double final_error_norm = 0.0;       // ‖e‖ at the last TRACKING cycle
  double final_true_error_norm = 0.0;  // ‖x_true − x_d‖ (e3 wrapped) at the same cycle
  double initial_error_norm = 0.0;     // ‖e‖ at the first TRACKING cycle
  // Ground-truth position error ‖p_true − p_d‖ over the second half of the trajectory (the
  // start transient is over): what a lag or a bias leaves behind.
  double late_mean_position_error_m = 0.0;
  double late_max_position_error_m = 0.0;
  // Cycles whose command had G > −0.02, i.e. on (or next to) the boundary of U.
  std::uint64_t near_boundary_cycles = 0;
  double max_wakeup_latency_us = 0.0;  // lock-step: 0 by construction (no real sleeping)
  std::uint64_t overruns = 0;
  std::uint64_t tracking_cycles = 0;
  std::uint64_t drive_over_limit = 0;  // commands the simulated drive had to clamp
  // At the last TRACKING cycle: ‖p_true − p_d‖ and ‖p_est − p_true‖ (the estimate the loop
  // tracks in: odometry, or the map pose with [localization]).
  double final_position_error_m = 0.0;
  double final_estimate_error_m = 0.0;
  // [localization]: corrections the simulated localizer sent, and what the loop did with them.
  std::uint64_t corrections_sent = 0;
  std::uint64_t corrections_accepted = 0;
  std::uint64_t corrections_refused = 0;
  std::string final_state;              // IDLE / TRACKING / STOPPING / FAULT
  std::vector<RequestAnswer> requests;  // scripted requests ([sil]), in the order sent
  std::string csv_path;
  std::string json_path;
};

// Why a scenario did not run: the start-up's message in full (a certificate's names the
// command that re-certifies the file, longer than a tclf::Error holds), or an I/O error.
struct SilError {
  std::string text;
  [[nodiscard]] std::string_view message() const { return text; }
};

// Runs one scenario. The controller starts as tclf-controller does (firmware bootstrap(): the
// chair's config rules, the certificate of W, the bus's acceptance filters). Writes
// out_dir/<scenario>.csv, <scenario>.json (the summary object) and <scenario>_boundary.csv (the
// boundary of U in the (v, ω) plane at the start pose). With candump_path, also the bus log (see
// SilOptions::candump_path).
std::expected<SilSummary, SilError> run_scenario(const SilOptions& options);

// The summary as one JSON object (no trailing newline).
std::string to_json(const SilSummary& summary);

}  // namespace tclf::sil
