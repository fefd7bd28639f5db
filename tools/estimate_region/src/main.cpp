// tclf-estimate-region: α_max of Definition 4 for the configured scenario, slice data for the
// plots, and a closed-loop validation. See include/tclf/region/region.hpp for the maths.
//   tclf-estimate-region (--config FILE.toml | --scenario paper|wheelchair) --out DIR
//                        [--grid N] [--t-samples K] [--runs R] [--sim-s T] [--quick]
#define TOML_EXCEPTIONS 0
#include <toml++/toml.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include "tclf/bench/scenarios.hpp"
#include "tclf/region/region.hpp"

namespace {

using namespace tclf;
using namespace tclf::bench;
using namespace tclf::region;

struct Options {
  std::string config;
  std::string scenario = "paper";
  std::string out = "region-out";
  GridOptions grid{};
  ValidationOptions validation{};
};

struct Setup {
  bool circle = true;
  CircleTrajectory::Params circle_params{};
  LemniscateTrajectory::Params lemniscate_params{};
  bool ball = true;
  double beta = 6.0;
  WheelchairLimits limits{};
  UnicycleTclf::Params q{};
  ProposedParams params{};
  std::string source;
};

bool read_config(const std::string& path, Setup& s) {
  toml::parse_result parsed = toml::parse_file(path);
  if (!parsed) {
    std::fprintf(stderr, "tclf-estimate-region: %s: %.*s\n", path.c_str(),
                 static_cast<int>(parsed.error().description().size()),
                 parsed.error().description().data());
    return false;
  }
  const toml::table& t = parsed.table();
  const std::string model = t["constraint"]["model"].value_or(std::string("ball"));
  if (model == "ball") {
    s.ball = true;
    s.beta = t["constraint"]["ball_radius"].value_or(6.0);
  } else if (model == "wheelchair") {
    s.ball = false;
    s.limits.forward_speed_mps = t["limits"]["forward_speed_mps"].value_or(1.667);
    s.limits.reverse_speed_mps = t["limits"]["reverse_speed_mps"].value_or(0.556);
    s.limits.yaw_rate_radps = t["limits"]["yaw_rate_radps"].value_or(1.5);
    s.limits.wheel_speed_radps = t["limits"]["wheel_speed_radps"].value_or(12.6);
    s.limits.wheel_radius_m = t["chair"]["wheel_radius_m"].value_or(0.1325);
    s.limits.track_m = t["chair"]["track_m"].value_or(0.496);
    s.limits.p_norm = t["constraint"]["p_norm"].value_or(16.0);
  } else {
    std::fprintf(stderr,
                 "tclf-estimate-region: %s: [constraint] model = \"%s\"; this tool handles "
                 "\"ball\" and \"wheelchair\"\n",
                 path.c_str(), model.c_str());
    return false;
  }
  s.params.c_gain = t["controller"]["c_gain"].value_or(1.0);
  s.q.q_pos = t["controller"]["q_pos"].value_or(0.25);
  s.q.q_head = t["controller"]["q_head"].value_or(0.0625);
  const std::string type = t["trajectory"]["type"].value_or(std::string("circle"));
  if (type == "circle") {
    s.circle = true;
    s.circle_params.radius_m = t["trajectory"]["radius_m"].value_or(2.0);
    s.circle_params.omega_radps =
        t["trajectory"]["angular_rate_radps"].value_or(std::numbers::pi / 4);
  } else if (type == "lemniscate") {
    s.circle = false;
    const double period = t["trajectory"]["period_s"].value_or(40.0);
    s.lemniscate_params.amplitude_m = t["trajectory"]["size_m"].value_or(2.0);
    s.lemniscate_params.omega_radps = 2.0 * std::numbers::pi / period;
    s.lemniscate_params.duration_s = period;
  } else {
    std::fprintf(stderr,
                 "tclf-estimate-region: %s: [trajectory] type = \"%s\"; W needs a periodic "
                 "reference: use \"circle\" or \"lemniscate\"\n",
                 path.c_str(), type.c_str());
    return false;
  }
  s.source = path;
  return true;
}

Setup scenario_setup(const std::string& name) {
  Setup s;
  s.source = "scenario " + name;
  if (name == "wheelchair") {
    const WheelchairScenario w;
    s.circle = false;
    s.lemniscate_params = w.trajectory.params();
    s.ball = false;
    s.limits = w.limits;
  }
  return s;
}

template <class Trajectory, class C>
int run(const Trajectory& trajectory, const C& constraint, const Setup& setup, double period_s,
        const Options& opt) {
  const RegionProblem<Trajectory, C> problem(trajectory, constraint, UnicycleTclf(setup.q),
                                             setup.params, period_s);
  std::filesystem::create_directories(opt.out);
  const double cap = problem.cap();
  std::printf("tclf-estimate-region: %s, sup|u1r| = %.6g m/s, c1 = %.6g, c2 = %.6g\n",
              setup.source.c_str(), problem.u1r_sup(), problem.c1(), problem.c2());

  // Coarse grid, then the grid at half the spacing: the change estimates the sampling error.
  const GridResult coarse = problem.scan(opt.grid, cap);
  GridOptions fine_grid = opt.grid;
  fine_grid.e_points = 2 * opt.grid.e_points - 1;
  fine_grid.t_points = 2 * opt.grid.t_points;
  const double fine_limit = std::min(cap, 1.5 * coarse.alpha);
  const GridResult fine = problem.scan(fine_grid, fine_limit);
  const double alpha_fine = std::min(coarse.alpha, fine.alpha);
  const double change = std::abs(coarse.alpha - alpha_fine);
  // If α converges at least linearly in the spacing, halving again moves it by <= change, and all
  // further halvings by <= change in total; twice that, and never less than 5 %, as the margin.
  const double alpha_max = std::max(0.0, std::min(0.95 * alpha_fine, alpha_fine - 2.0 * change));
  std::printf("  coarse %d^3 x %d: alpha = %.6g (%lld violating of %lld)\n", opt.grid.e_points,
              opt.grid.t_points, coarse.alpha, static_cast<long long>(coarse.violating),
              static_cast<long long>(coarse.evaluated));
  std::printf("  fine   %d^3 x %d: alpha = %.6g (%lld violating of %lld)\n", fine_grid.e_points,
              fine_grid.t_points, fine.alpha, static_cast<long long>(fine.violating),
              static_cast<long long>(fine.evaluated));
  std::printf("  alpha_max = %.6g (safety margin from the grid change %.3g)\n", alpha_max, change);

  // Slices for the plots: (e1, e2) at e3 = 0 and (e1, e3) at e2 = 0; a point violates if F >= 0
  // at any of the t samples.
  const std::string slice_path = opt.out + "/slices.csv";
  std::FILE* sf = std::fopen(slice_path.c_str(), "w");
  if (sf == nullptr) {
    std::fprintf(stderr, "tclf-estimate-region: cannot write %s\n", slice_path.c_str());
    return 1;
  }
  std::fprintf(sf, "slice,a,b,v_bar,violated\n");
  const int ns = opt.grid.e_points < 21 ? 41 : 121;
  const double rho = problem.rho_box_m();
  const double hp = 0.5 * std::numbers::pi;
  for (int slice = 0; slice < 2; ++slice) {
    for (int i = 0; i < ns; ++i) {
      for (int j = 0; j < ns; ++j) {
        const double a = -rho + 2.0 * rho * i / (ns - 1);
        const double b = slice == 0 ? -rho + 2.0 * rho * j / (ns - 1)
                                    : -hp + 2.0 * hp * (1.0 - 1e-9) * j / (ns - 1) + hp * 1e-9;
        const Vec<3> e = slice == 0 ? Vec<3>(a, b, 0.0) : Vec<3>(a, 0.0, b);
        bool violated = false;
        if (e.norm() > 0.0) {
          for (int it = 0; it < opt.grid.t_points && !violated; ++it) {
            violated = !(problem.F(period_s * it / opt.grid.t_points, e) < 0.0);
          }
        }
        std::fprintf(sf, "%s,%.9g,%.9g,%.9g,%d\n", slice == 0 ? "e1e2" : "e1e3", a, b,
                     problem.v_bar(e), violated ? 1 : 0);
      }
    }
  }
  std::fclose(sf);

  const ValidationResult v = problem.validate(alpha_max, opt.validation);
  std::printf(
      "  validation: inside %d runs, %d failures (V̇ > -Q: %d, not converged: %d); "
      "outside %d runs, %d failures (reverse tracking %d)\n",
      v.inside_runs, v.inside_failures, v.inside_vdot_violations, v.inside_not_converged,
      v.outside_runs, v.outside_failures, v.outside_reverse_tracking);

  const std::string json_path = opt.out + "/region.json";
  std::FILE* f = std::fopen(json_path.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "tclf-estimate-region: cannot write %s\n", json_path.c_str());
    return 1;
  }
  std::fprintf(f, "{\n  \"alpha_max\": %.9g,\n", alpha_max);
  std::fprintf(f,
               "  \"validation\": {\"inside_runs\": %d, \"inside_failures\": %d, "
               "\"inside_vdot_violations\": %d, \"inside_not_converged\": %d, "
               "\"inside_constraint_violations\": %d, \"inside_left_w\": %d, "
               "\"inside_max_final_error\": %.6g, \"outside_runs\": %d, \"outside_failures\": %d, "
               "\"outside_reverse_tracking\": %d, \"outside_converged\": %d, \"sim_s\": %g, "
               "\"converged_error\": %g},\n",
               v.inside_runs, v.inside_failures, v.inside_vdot_violations, v.inside_not_converged,
               v.inside_constraint_violations, v.inside_left_w, v.inside_max_final_error,
               v.outside_runs, v.outside_failures, v.outside_reverse_tracking, v.outside_converged,
               opt.validation.sim_s, opt.validation.converged_error);
  std::fprintf(f,
               "  \"details\": {\"source\": \"%s\", \"u1r_sup_mps\": %.9g, \"c1\": %.9g, "
               "\"c2\": %.9g, \"domain\": \"|e3| < pi/2, alpha <= c2\",\n"
               "    \"coarse\": {\"e_points\": %d, \"t_points\": %d, \"alpha\": %.9g, "
               "\"evaluated\": %lld, \"violating\": %lld},\n"
               "    \"fine\": {\"e_points\": %d, \"t_points\": %d, \"alpha\": %.9g, "
               "\"evaluated\": %lld, \"violating\": %lld},\n"
               "    \"alpha_fine\": %.9g, \"grid_change\": %.9g,\n"
               "    \"worst_violation\": {\"t\": %.9g, \"e\": [%.9g, %.9g, %.9g], \"v_bar\": %.9g, "
               "\"F\": %.9g},\n"
               "    \"safety\": \"alpha_max = min(0.95 alpha_fine, alpha_fine - 2 |alpha_coarse - "
               "alpha_fine|)\"}\n}\n",
               setup.source.c_str(), problem.u1r_sup(), problem.c1(), problem.c2(),
               opt.grid.e_points, opt.grid.t_points, coarse.alpha,
               static_cast<long long>(coarse.evaluated), static_cast<long long>(coarse.violating),
               fine_grid.e_points, fine_grid.t_points, fine.alpha,
               static_cast<long long>(fine.evaluated), static_cast<long long>(fine.violating),
               alpha_fine, change, fine.worst.t, fine.worst.e(0), fine.worst.e(1), fine.worst.e(2),
               fine.worst.v_bar, fine.worst.F);
  std::fclose(f);
  std::printf("  wrote %s and %s\n", json_path.c_str(), slice_path.c_str());
  std::printf("Paste into the firmware config:\n[safety]\nalpha_max = %.6g\n", alpha_max);
  return v.inside_failures == 0 ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  for (int i = 1; i < argc; ++i) {
    const auto arg = [&](const char* name) {
      return std::strcmp(argv[i], name) == 0 && i + 1 < argc;
    };
    if (arg("--config")) {
      opt.config = argv[++i];
    } else if (arg("--scenario")) {
      opt.scenario = argv[++i];
    } else if (arg("--out")) {
      opt.out = argv[++i];
    } else if (arg("--grid")) {
      opt.grid.e_points = std::atoi(argv[++i]);
    } else if (arg("--t-samples")) {
      opt.grid.t_points = std::atoi(argv[++i]);
    } else if (arg("--runs")) {
      opt.validation.inside_runs = opt.validation.outside_runs = std::atoi(argv[++i]);
    } else if (arg("--sim-s")) {
      opt.validation.sim_s = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--quick") == 0) {
      opt.grid = {11, 4};
      opt.validation.inside_runs = opt.validation.outside_runs = 8;
      opt.validation.sim_s = 5.0;
      opt.validation.converged_error = 0.5;
    } else {
      std::fprintf(stderr,
                   "usage: %s (--config FILE | --scenario paper|wheelchair) --out DIR [--grid N] "
                   "[--t-samples K] [--runs R] [--sim-s T] [--quick]\n",
                   argv[0]);
      return 2;
    }
  }
  if (opt.grid.e_points < 3 || opt.grid.t_points < 1) {
    std::fprintf(stderr, "tclf-estimate-region: --grid must be >= 3 and --t-samples >= 1\n");
    return 2;
  }
  Setup setup;
  if (!opt.config.empty()) {
    if (!read_config(opt.config, setup)) return 2;
  } else if (opt.scenario == "paper" || opt.scenario == "wheelchair") {
    setup = scenario_setup(opt.scenario);
  } else {
    std::fprintf(stderr, "tclf-estimate-region: --scenario %s: use paper or wheelchair\n",
                 opt.scenario.c_str());
    return 2;
  }
  auto with_trajectory = [&](const auto& constraint) {
    if (setup.circle) {
      const CircleTrajectory tr(setup.circle_params);
      return run(tr, constraint, setup,
                 2.0 * std::numbers::pi / std::abs(setup.circle_params.omega_radps), opt);
    }
    const LemniscateTrajectory tr(setup.lemniscate_params);
    return run(tr, constraint, setup,
               2.0 * std::numbers::pi / std::abs(setup.lemniscate_params.omega_radps), opt);
  };
  if (setup.ball) return with_trajectory(PaperConstraint{setup.beta});
  return with_trajectory(make_wheelchair_constraint(setup.limits));
}
