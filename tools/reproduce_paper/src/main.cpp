// tclf-reproduce-paper --out DIR [--csv-every N]
// Runs the Sec. 6.3 simulation for the four controllers and writes DIR/metrics.json and one
// DIR/<controller>.csv each (every N-th step, default 10; the metrics use every step).
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "tclf/paper/paper_sim.hpp"

namespace {

using tclf::paper::RunResult;

// Shortest decimal that reads back as the same double, with ".0" on integers (6.0, not 6).
std::string json_number(double v) {
  char buf[40];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) {
      break;
    }
  }
  std::string s = buf;
  if (s.find_first_of(".eEn") == std::string::npos) {
    s += ".0";
  }
  return s;
}

int usage() {
  std::fprintf(stderr, "usage: tclf-reproduce-paper --out DIR [--csv-every N]\n");
  return 2;
}

bool write_csv(const std::string& path, const RunResult& run, long every) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "tclf-reproduce-paper: cannot write %s: %s\n", path.c_str(),
                 std::strerror(errno));
    return false;
  }
  std::fprintf(f, "t,e1,e2,e3,u1,u2,u_norm,e_norm,V,mu\n");
  const long n = static_cast<long>(run.series.size());
  for (long i = 0; i < n; ++i) {
    if (i % every != 0 && i != n - 1) {
      continue;
    }
    const auto& p = run.series[static_cast<std::size_t>(i)];
    std::fprintf(f, "%.6f,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n", p.t, p.e1, p.e2,
                 p.e3, p.u1, p.u2, p.u_norm, p.e_norm, p.V, p.mu);
  }
  return std::fclose(f) == 0;
}

bool write_metrics(const std::string& path, const tclf::paper::Sec63Setup& s,
                   const std::vector<RunResult>& runs, long every) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "tclf-reproduce-paper: cannot write %s: %s\n", path.c_str(),
                 std::strerror(errno));
    return false;
  }
  const auto n = [](double v) { return json_number(v); };
  std::string json =
      "{\"setup\": {\"beta\": " + n(s.beta) + ", \"dt\": " + n(s.dt_s) +
      ", \"T\": " + n(s.duration_s) + ", \"e0\": [" + n(s.e0(0)) + ", " + n(s.e0(1)) + ", " +
      n(s.e0(2)) + "],\n           \"radius\": " + n(s.radius_m) +
      ", \"omega\": " + n(s.omega_radps) + ", \"c_gain\": " + n(s.c_gain) +
      ", \"integrator\": \"rk4_zoh\", \"csv_every\": " + std::to_string(every) +
      ", \"violation_tolerance\": " + n(s.violation_tolerance) + "},\n \"controllers\": {";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const auto& m = runs[i].metrics;
    json += std::string(i == 0 ? "" : ",") + "\n  \"" + std::string(key(runs[i].kind)) +
            "\": {\"max_input_norm\": " + n(m.max_input_norm) +
            ", \"iae_error_norm\": " + n(m.iae_error_norm) +
            ", \"final_error_norm\": " + n(m.final_error_norm) +
            ", \"constraint_violation_steps\": " + std::to_string(m.constraint_violation_steps) +
            ",\n    \"ise_error_norm\": " + n(m.ise_error_norm) +
            ", \"time_error_below_0p1\": " + n(m.time_error_below_0p1_s) +
            ", \"max_mu\": " + n(m.max_mu) + ", \"steps\": " + std::to_string(m.steps) +
            ", \"description\": \"" + std::string(description(runs[i].kind)) + "\"}";
  }
  // The Sec. 6.4 statements, evaluated on these runs.
  const auto find = [&](tclf::paper::ControllerKind kind) -> const tclf::paper::Metrics& {
    for (const auto& r : runs) {
      if (r.kind == kind) {
        return r.metrics;
      }
    }
    return runs.front().metrics;  // main() always runs all four
  };
  const auto& proposed = find(tclf::paper::ControllerKind::proposed);
  const auto& sontag = find(tclf::paper::ControllerKind::sontag);
  const auto& norm_constrained = find(tclf::paper::ControllerKind::norm_constrained);
  bool all_converge = true;
  for (const auto& r : runs) {
    all_converge = all_converge && r.metrics.final_error_norm < 1e-2;
  }
  const auto b = [](bool v) { return std::string(v ? "true" : "false"); };
  json +=
      "},\n \"claims\": {\"proposed_within_beta\": " + b(proposed.constraint_violation_steps == 0) +
      ", \"sontag_exceeds_beta\": " + b(sontag.constraint_violation_steps > 0) +
      ", \"proposed_iae_below_norm_constrained\": " +
      b(proposed.iae_error_norm < norm_constrained.iae_error_norm) +
      ",\n            \"all_final_error_below_1e-2\": " + b(all_converge) +
      ", \"sontag_smallest_final_error\": " +
      b(sontag.final_error_norm < proposed.final_error_norm &&
        sontag.final_error_norm < norm_constrained.final_error_norm) +
      ", \"sontag_smallest_iae\": " +
      b(sontag.iae_error_norm < proposed.iae_error_norm &&
        sontag.iae_error_norm < norm_constrained.iae_error_norm) +
      "}}\n";
  const bool written = std::fputs(json.c_str(), f) >= 0;
  return std::fclose(f) == 0 && written;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out_dir;
  long every = 10;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--out" && i + 1 < argc) {
      out_dir = argv[++i];
    } else if (arg == "--csv-every" && i + 1 < argc) {
      every = std::strtol(argv[++i], nullptr, 10);
    } else {
      return usage();
    }
  }
  if (out_dir.empty() || every < 1) {
    return usage();
  }
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    std::fprintf(stderr, "tclf-reproduce-paper: cannot create %s: %s\n", out_dir.c_str(),
                 ec.message().c_str());
    return 1;
  }

  const tclf::paper::Sec63Setup setup;
  std::vector<RunResult> runs;
  bool ok = true;
  for (const auto kind : tclf::paper::kAllControllers) {
    runs.push_back(tclf::paper::simulate_sec63(kind, setup));
    ok = write_csv(out_dir + "/" + std::string(key(kind)) + ".csv", runs.back(), every) && ok;
  }
  ok = write_metrics(out_dir + "/metrics.json", setup, runs, every) && ok;

  std::printf(
      "Sec. 6.3: circle r = %.1f m, omega = pi/4 rad/s, e(0) = (3, 2, pi/3), beta = %.1f,"
      " RK4 + ZOH, dt = %.0f ms, T = %.0f s\n",
      setup.radius_m, setup.beta, setup.dt_s * 1e3, setup.duration_s);
  std::printf("%-18s %14s %14s %16s %16s\n", "controller", "max |u|", "IAE |e|", "|e(T)|",
              "steps |u|>beta");
  for (const auto& r : runs) {
    std::printf("%-18s %14.4f %14.4f %16.3e %16ld\n", std::string(key(r.kind)).c_str(),
                r.metrics.max_input_norm, r.metrics.iae_error_norm, r.metrics.final_error_norm,
                r.metrics.constraint_violation_steps);
  }
  std::printf("wrote %s/metrics.json and %s/<controller>.csv (every %ld-th step)\n",
              out_dir.c_str(), out_dir.c_str(), every);
  return ok ? 0 : 1;
}
