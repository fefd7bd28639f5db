#include "tclf/sil/sil_runner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "sil_localization.hpp"
#include "tclf/core/angle.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"
#include "tclf/protocol/protocol.hpp"
#include "tclf/robot_sim/robot_sim_node.hpp"
#include "tclf/robot_sim/sim_config.hpp"
#include "tclf/sil/sil_script.hpp"

namespace tclf::sil {

namespace {

using firmware::ControllerState;

std::string stem_of(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
  const std::size_t dot = name.find_last_of('.');
  return dot == std::string::npos ? name : name.substr(0, dot);
}

struct FileCloser {
  std::FILE* file = nullptr;
  ~FileCloser() {
    if (file != nullptr) std::fclose(file);
  }
};

void append_number(std::string& out, const char* key, double value, bool last = false) {
  char buffer[96];
  if (std::isfinite(value)) {
    std::snprintf(buffer, sizeof buffer, "\"%s\": %.9g%s", key, value, last ? "" : ", ");
  } else {
    std::snprintf(buffer, sizeof buffer, "\"%s\": null%s", key, last ? "" : ", ");
  }
  out += buffer;
}

void append_count(std::string& out, const char* key, std::uint64_t value) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "\"%s\": %llu, ", key,
                static_cast<unsigned long long>(value));
  out += buffer;
}

// The boundary of U(x) in the (v, ω) plane: along each direction, bisect G(r d) = 0 (U is convex
// and contains 0, so each ray crosses the boundary once).
bool write_boundary(const std::string& path, const firmware::ConstraintVariant& constraint,
                    const Vec<3>& x) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (file == nullptr) return false;
  std::fprintf(file, "v,omega\n");
  constexpr int kDirections = 720;
  constexpr double kFar = 100.0;
  for (int i = 0; i < kDirections; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / kDirections;
    const Vec<2> d(std::cos(angle), std::sin(angle));
    if (firmware::constraint_value(constraint, x, Vec<2>(kFar * d)) <= 0.0) continue;
    double lo = 0.0;
    double hi = kFar;
    for (int k = 0; k < 60; ++k) {
      const double mid = 0.5 * (lo + hi);
      (firmware::constraint_value(constraint, x, Vec<2>(mid * d)) <= 0.0 ? lo : hi) = mid;
    }
    std::fprintf(file, "%.6f,%.6f\n", lo * d(0), lo * d(1));
  }
  std::fclose(file);
  return true;
}

// One candump -L line (can-utils lib.c sprint_canframe): "(s.us) vcan0 ID#HEXDATA", R for RTR.
void write_candump_line(std::FILE* file, const hal::CanFrame& frame, hal::TimeNs t_ns) {
  const auto us = static_cast<unsigned long long>(t_ns / 1000);
  std::fprintf(file, "(%llu.%06llu) vcan0 ", us / 1'000'000ULL, us % 1'000'000ULL);
  std::fprintf(file, frame.extended ? "%08X#" : "%03X#", static_cast<unsigned>(frame.id));
  if (frame.rtr) {
    std::fprintf(file, "R\n");
    return;
  }
  for (std::uint8_t i = 0; i < frame.dlc && i < frame.data.size(); ++i) {
    std::fprintf(file, "%02X", frame.data[i]);
  }
  std::fputc('\n', file);
}

SilError failure(const Error& error) { return SilError{std::string(error.message())}; }

// The reference the loop tracked this cycle (the config's [trajectory] or a run-time one):
// x_d = x − e, e3 wrapped (CycleReport).
Vec<3> tracked_reference(const firmware::CycleReport& report) {
  return {report.pose[0] - report.error[0], report.pose[1] - report.error[1],
          wrap_angle(report.pose[2] - report.error[2])};
}

void append_localization(std::string& out, const SilSummary& s) {
  append_number(out, "final_position_error_m", s.final_position_error_m);
  append_number(out, "final_estimate_error_m", s.final_estimate_error_m);
  append_count(out, "corrections_sent", s.corrections_sent);
  append_count(out, "corrections_accepted", s.corrections_accepted);
  append_count(out, "corrections_refused", s.corrections_refused);
}

void summarize_localization(SilSummary& summary, const SilLocalization& localization,
                            const firmware::ControlLoop& loop) {
  const firmware::LocalizationStatus& status = loop.last_report().localization;
  summary.corrections_sent = localization.submitted();
  summary.corrections_accepted = status.counters.accepted;
  summary.corrections_refused = status.counters.refused_total();
}

}  // namespace

std::string to_json(const SilSummary& s) {
  std::string out = "{";
  append_count(out, "cycles", s.cycles);
  append_number(out, "max_constraint_value", s.max_constraint_value);
  append_count(out, "violating_cycles", s.violating_cycles);
  append_number(out, "iae_error_norm", s.iae_error_norm);
  append_number(out, "final_error_norm", s.final_error_norm);
  append_number(out, "final_true_error_norm", s.final_true_error_norm);
  append_number(out, "initial_error_norm", s.initial_error_norm);
  append_number(out, "late_mean_position_error_m", s.late_mean_position_error_m);
  append_number(out, "late_max_position_error_m", s.late_max_position_error_m);
  append_count(out, "near_boundary_cycles", s.near_boundary_cycles);
  append_number(out, "max_wakeup_latency_us", s.max_wakeup_latency_us);
  append_count(out, "overruns", s.overruns);
  append_count(out, "command_frames", s.command_frames);
  append_count(out, "tracking_cycles", s.tracking_cycles);
  append_count(out, "drive_over_limit", s.drive_over_limit);
  append_localization(out, s);
  out += "\"final_state\": \"" + s.final_state + "\"";
  if (!s.requests.empty()) out += ", \"requests\": " + answers_json(s.requests);
  out += "}";
  return out;
}

std::expected<SilSummary, SilError> run_scenario(const SilOptions& options) {
  firmware::StartupRequest request;
  request.config_path = options.config_path.c_str();
  // The controller and the simulated drives speak the same profile.
  if (!options.drive_profile.empty()) request.drive_profile = options.drive_profile.c_str();
  firmware::Startup startup = firmware::bootstrap(request);
  if (!startup.ok()) return std::unexpected(SilError{startup.message()});
  const firmware::ValidatedConfig& validated = *startup.config;
  const firmware::FirmwareConfig* config = &validated.config();
  auto sim_config = robot_sim::sim_config_of(*config, startup.text);
  if (!sim_config) return std::unexpected(failure(sim_config.error()));
  const firmware::TrajectoryVariant* trajectory = &validated.trajectory();
  const firmware::ConstraintVariant* constraint = &validated.constraint();
  auto script = parse_sil_script(startup.text, options.config_path);
  if (!script) return std::unexpected(script.error());

  SilSummary summary;
  summary.scenario = options.scenario.empty() ? stem_of(options.config_path) : options.scenario;
  if (options.scenario.empty() && !options.drive_profile.empty()) {
    summary.scenario += "_" + options.drive_profile;
  }

  // Time starts at 1 s so that no timestamp is 0 (0 means "never" in several places).
  constexpr hal::TimeNs kStartNs = 1'000'000'000;
  hal::SimulatedClock clock(kStartNs);
  hal::VirtualCanBus bus(clock, hal::VirtualCanConfig{});
  // The controller's endpoint passes what its SocketCAN socket would (bootstrap's BusPlan).
  hal::VirtualCanEndpointConfig controller_endpoint;
  for (std::size_t i = 0; i < startup.bus.filter_count; ++i) {
    controller_endpoint.filters[controller_endpoint.filter_count++] = startup.bus.filters[i];
  }
  auto controller_bus = bus.attach(controller_endpoint);
  auto drive_bus = bus.attach();
  auto supervisor_bus = bus.attach();
  auto observer_bus = bus.attach();
  if (!controller_bus || !drive_bus || !supervisor_bus || !observer_bus) {
    return std::unexpected(SilError{"virtual bus: cannot attach 4 endpoints"});
  }
  auto loop = firmware::ControlLoop::create(validated, std::move(*startup.plant), **controller_bus,
                                            clock, nullptr);
  if (!loop) return std::unexpected(failure(loop.error()));
  // The scripted client ([sil]): ReferenceService on the loop's channel, called between cycles.
  auto client = RequestClient::create(*config, loop->reference_channel(), std::move(*script));
  if (!client) return std::unexpected(client.error());
  robot_sim::RobotSimNode drive(*sim_config, **drive_bus, clock);
  drive.start();
  SilLocalization localization(*sim_config, *config, *loop, options.localizer);

  FileCloser csv;
  if (!options.out_dir.empty()) {
    summary.csv_path = options.out_dir + "/" + summary.scenario + ".csv";
    summary.json_path = options.out_dir + "/" + summary.scenario + ".json";
    csv.file = std::fopen(summary.csv_path.c_str(), "w");
    if (csv.file == nullptr) {
      return std::unexpected(
          SilError{"cannot write " + summary.csv_path + ": does the directory exist?"});
    }
    std::fprintf(csv.file,
                 "t_s,state,x_est,y_est,theta_est,x_true,y_true,theta_true,x_d,y_d,theta_d,e1,e2,"
                 "e3,v_cmd,omega_cmd,left_cmd_radps,right_cmd_radps,G,mu,V,wake_latency_us\n");
    const Vec<3> x0(sim_config->initial_pose_true.x_m, sim_config->initial_pose_true.y_m,
                    sim_config->initial_pose_true.theta_rad);
    (void)write_boundary(options.out_dir + "/" + summary.scenario + "_boundary.csv", *constraint,
                         x0);
    if (!client->empty() &&
        !client->open_trace(options.out_dir + "/" + summary.scenario + "_reference.csv")) {
      return std::unexpected(SilError{"cannot write the reference trace in " + options.out_dir});
    }
  }

  FileCloser candump;
  if (!options.candump_path.empty()) {
    candump.file = std::fopen(options.candump_path.c_str(), "w");
    if (candump.file == nullptr) {
      return std::unexpected(SilError{"cannot write the candump log " + options.candump_path +
                                      ": does the directory exist?"});
    }
  }

  const double settle_s = options.settle_s >= 0.0 ? options.settle_s : sim_config->settle_s;
  const hal::TimeNs period_ns = loop->period_ns();
  const double dt_s = static_cast<double>(period_ns) * 1e-9;
  const double total_s = options.duration_s > 0.0 ? options.duration_s
                         : client->duration_s() > 0.0
                             ? client->duration_s()
                             : settle_s + firmware::duration_of(*trajectory) + 10.0;
  const auto total_cycles = static_cast<std::uint64_t>(std::ceil(total_s / dt_s));

  protocol::AliveCounter supervisor_counter;
  std::uint16_t status_challenge = 0;  // of the last ControllerStatus: enable must carry it
  bool ever_tracking = false;
  int enable_attempts = 0;
  hal::TimeNs next_enable_ns = kStartNs + static_cast<hal::TimeNs>(settle_s * 1e9);
  hal::TimeNs fault_since_ns = 0;
  summary.max_constraint_value = -INFINITY;
  protocol::DriveCommand command{};
  double mu = NAN;
  const double trajectory_s = firmware::duration_of(*trajectory);
  double late_sum_m = 0.0;
  std::uint64_t late_cycles = 0;
  const std::uint32_t drive_command_id =
      protocol::message_info(protocol::MessageKind::drive_command).can_id;
  const std::uint32_t lyapunov_id =
      protocol::message_info(protocol::MessageKind::telemetry_lyapunov).can_id;
  const std::uint32_t status_id =
      protocol::message_info(protocol::MessageKind::controller_status).can_id;

  for (std::uint64_t k = 0; k < total_cycles; ++k) {
    clock.advance_ns(period_ns);
    const hal::TimeNs now_ns = clock.now_ns();
    // Enable after the settle time; retried a few times in case the first one was refused
    // (e.g. odometry not yet healthy).
    if (!ever_tracking && enable_attempts < 10 && now_ns >= next_enable_ns &&
        loop->state() == ControllerState::idle) {
      protocol::SupervisorCommand enable{protocol::SupervisorAction::enable, 0, status_challenge};
      (void)(*supervisor_bus)->send(protocol::encode(enable, supervisor_counter.next()));
      ++enable_attempts;
      next_enable_ns = now_ns + 200'000'000;
    }
    drive.poll();
    localization.step(now_ns, drive.model().pose());
    const firmware::CycleReport report = loop->cycle();
    ++summary.cycles;
    const double sil_t_s = static_cast<double>(now_ns - kStartNs) * 1e-9;
    client->trace(sil_t_s, report);
    client->send_due(sil_t_s, report.state);  // after the step: the next cycle takes it

    // What was really on the bus this cycle.
    bool command_seen = false;
    hal::CanFrame frame;
    while ((*observer_bus)->receive(frame, 0).ok()) {
      if (candump.file != nullptr) {
        write_candump_line(candump.file, frame, frame.rx_time_ns != 0 ? frame.rx_time_ns : now_ns);
      }
      if (frame.id == drive_command_id) {
        if (auto decoded = protocol::decode_drive_command(frame)) {
          command = decoded->msg;
          command_seen = true;
        }
      } else if (frame.id == lyapunov_id && csv.file != nullptr) {
        // μ is for the CSV row only.
        if (auto decoded = protocol::decode_telemetry_lyapunov(frame)) mu = decoded->msg.mu;
      } else if (frame.id == status_id) {
        if (auto decoded = protocol::decode_controller_status(frame)) {
          status_challenge = decoded->msg.challenge;
        }
      }
    }
    if (const robot_sim::DriveFrontEnd* front_end = drive.front_end(); front_end != nullptr) {
      // CiA 402 / ODrive: the setpoints as the simulated drives decoded them from this cycle's
      // frames, in the drive's units (written apart from the firmware's profiles).
      const robot_sim::WheelCommand setpoint = front_end->received_setpoint();
      command = {setpoint.left_wheel_radps, setpoint.right_wheel_radps, front_end->enabled()};
      command_seen = true;
    }
    const Vec<3> x_est(report.pose[0], report.pose[1], report.pose[2]);
    const Vec<2> u = body_velocity_from(firmware::geometry_of(*config),
                                        {command.left_wheel_radps, command.right_wheel_radps});
    // G and the reference are needed only for a command seen, a tracking cycle or the CSV row.
    const bool csv_row = csv.file != nullptr;
    const double g = command_seen || csv_row ? firmware::constraint_value(*constraint, x_est, u)
                                             : std::numeric_limits<double>::quiet_NaN();
    if (command_seen) {
      ++summary.command_frames;
      summary.max_constraint_value = std::max(summary.max_constraint_value, g);
      if (g > 0.0) ++summary.violating_cycles;
      if (g > -0.02) ++summary.near_boundary_cycles;
    }

    const bool tracking = report.state == ControllerState::tracking;
    Reference<3, 2> ref{};
    if (tracking || csv_row) ref.x_d = tracked_reference(report);
    const robot_sim::Pose2& truth = drive.model().pose();
    const double e_norm =
        std::sqrt(report.error[0] * report.error[0] + report.error[1] * report.error[1] +
                  report.error[2] * report.error[2]);
    const double tx = truth.x_m - ref.x_d(0);
    const double ty = truth.y_m - ref.x_d(1);
    const double tth = wrap_angle(truth.theta_rad - ref.x_d(2));
    if (tracking) {
      if (!ever_tracking) summary.initial_error_norm = e_norm;
      ever_tracking = true;
      ++summary.tracking_cycles;
      summary.iae_error_norm += e_norm * dt_s;
      summary.final_error_norm = e_norm;
      summary.final_true_error_norm = std::sqrt(tx * tx + ty * ty + tth * tth);
      summary.final_position_error_m = std::hypot(tx, ty);
      summary.final_estimate_error_m = std::hypot(x_est(0) - truth.x_m, x_est(1) - truth.y_m);
      if (report.t_s >= 0.5 * trajectory_s) {
        const double position_error_m = std::hypot(tx, ty);
        late_sum_m += position_error_m;
        ++late_cycles;
        summary.late_max_position_error_m =
            std::max(summary.late_max_position_error_m, position_error_m);
      }
    }

    if (csv_row) {
      std::fprintf(csv.file,
                   "%.3f,%s,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,"
                   "%.4f,%.4f,%.6f,%.5f,%.6f,%.1f\n",
                   static_cast<double>(now_ns - kStartNs) * 1e-9, firmware::to_string(report.state),
                   x_est(0), x_est(1), x_est(2), truth.x_m, truth.y_m, truth.theta_rad, ref.x_d(0),
                   ref.x_d(1), wrap_angle(ref.x_d(2)), report.error[0], report.error[1],
                   report.error[2], u(0), u(1), command.left_wheel_radps, command.right_wheel_radps,
                   g, mu, report.lyapunov_v, 0.0);
    }

    // Done: back to IDLE after the trajectory, or one second into a FAULT.
    if (ever_tracking && report.state == ControllerState::idle) break;
    if (report.state == ControllerState::fault) {
      if (fault_since_ns == 0) fault_since_ns = now_ns;
      if (now_ns - fault_since_ns > 1'000'000'000) break;
    }
  }

  const firmware::LoopStats& stats = loop->stats();
  summary.overruns = stats.overruns;
  summary.max_wakeup_latency_us = static_cast<double>(stats.wake_latency.max_ns()) * 1e-3;
  summary.final_state = firmware::to_string(loop->state());
  summary.drive_over_limit = drive.stats().commands_over_limit;
  summary.requests = client->answers();
  if (!summary.requests.empty() && !options.out_dir.empty() &&
      !write_answers_csv(options.out_dir + "/" + summary.scenario + "_requests.csv",
                         summary.requests)) {
    return std::unexpected(SilError{"cannot write the request answers in " + options.out_dir});
  }
  summarize_localization(summary, localization, *loop);
  if (summary.command_frames == 0) summary.max_constraint_value = NAN;
  if (late_cycles > 0)
    summary.late_mean_position_error_m = late_sum_m / static_cast<double>(late_cycles);

  if (!summary.json_path.empty()) {
    std::FILE* json = std::fopen(summary.json_path.c_str(), "w");
    if (json == nullptr) {
      return std::unexpected(SilError{"cannot write " + summary.json_path});
    }
    std::fprintf(json, "%s\n", to_json(summary).c_str());
    std::fclose(json);
  }
  return summary;
}

}  // namespace tclf::sil
