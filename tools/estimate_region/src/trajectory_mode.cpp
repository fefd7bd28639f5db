// tclf-estimate-region, one trajectory: alpha_max of Definition 4 for the configured periodic
// [trajectory], slice data for the plots, a closed-loop validation, and the certificate of W in
// [safety]. See include/tclf/region/region.hpp for the maths.
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <type_traits>
#include <variant>

#include "tclf/firmware/build.hpp"
#include "tclf/firmware/certificate.hpp"
#include "tool.hpp"

namespace tclf::region::tool {

namespace {

template <class Trajectory, class C>
Estimate run(const Trajectory& trajectory, const C& constraint, const fw::FirmwareConfig& config,
             double period_s, const Options& opt) {
  const RegionProblem<Trajectory, C> problem(trajectory, constraint,
                                             UnicycleTclf(fw::tclf_params_of(config.controller)),
                                             fw::proposed_params_of(config.controller), period_s);
  const double cap = problem.cap();
  std::printf("tclf-estimate-region: %s, sup|u1r| = %.6g m/s, c1 = %.6g, c2 = %.6g\n",
              opt.config.c_str(), problem.u1r_sup(), problem.c1(), problem.c2());

  // Coarse grid, then the grid at half the spacing: the change estimates the sampling error.
  const GridResult coarse = problem.scan(opt.grid, cap);
  GridOptions fine_grid = opt.grid;
  fine_grid.e_points = 2 * opt.grid.e_points - 1;
  fine_grid.t_points = 2 * opt.grid.t_points;
  const double fine_limit = std::min(cap, 1.5 * coarse.alpha);
  const GridResult fine = problem.scan(fine_grid, fine_limit);
  const double alpha_fine = std::min(coarse.alpha, fine.alpha);
  const double change = std::abs(coarse.alpha - alpha_fine);
  const double alpha_max = alpha_with_margin(coarse.alpha, fine.alpha);
  std::printf("  coarse %d^3 x %d: alpha = %.6g (%lld violating of %lld)\n", opt.grid.e_points,
              opt.grid.t_points, coarse.alpha, static_cast<long long>(coarse.violating),
              static_cast<long long>(coarse.evaluated));
  std::printf("  fine   %d^3 x %d: alpha = %.6g (%lld violating of %lld)\n", fine_grid.e_points,
              fine_grid.t_points, fine.alpha, static_cast<long long>(fine.violating),
              static_cast<long long>(fine.evaluated));
  std::printf("  alpha_max = %.6g (safety margin from the grid change %.3g)\n", alpha_max, change);
  if (opt.mode == Mode::alpha_only) return {alpha_max, 0};
  std::filesystem::create_directories(opt.out);

  // Slices for the plots: (e1, e2) at e3 = 0 and (e1, e3) at e2 = 0; a point violates if F >= 0
  // at any of the t samples.
  const std::string slice_path = opt.out + "/slices.csv";
  std::FILE* sf = std::fopen(slice_path.c_str(), "w");
  if (sf == nullptr) {
    std::fprintf(stderr, "tclf-estimate-region: cannot write %s\n", slice_path.c_str());
    std::exit(1);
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
    std::exit(1);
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
               opt.config.c_str(), problem.u1r_sup(), problem.c1(), problem.c2(), opt.grid.e_points,
               opt.grid.t_points, coarse.alpha, static_cast<long long>(coarse.evaluated),
               static_cast<long long>(coarse.violating), fine_grid.e_points, fine_grid.t_points,
               fine.alpha, static_cast<long long>(fine.evaluated),
               static_cast<long long>(fine.violating), alpha_fine, change, fine.worst.t,
               fine.worst.e(0), fine.worst.e(1), fine.worst.e(2), fine.worst.v_bar, fine.worst.F);
  std::fclose(f);
  std::printf("  wrote %s and %s\n", json_path.c_str(), slice_path.c_str());
  return {alpha_max, v.inside_failures};
}

int check(const fw::FirmwareConfig& config, const Options& opt) {
  if (auto ok = fw::check_region_certificate(config, opt.config.c_str()); !ok) {
    std::fprintf(stderr, "tclf-estimate-region: %s: %s\n", opt.config.c_str(),
                 ok.error().text.data());
    return 1;
  }
  std::printf("tclf-estimate-region: %s: the certificate matches (region = \"%s\")\n",
              opt.config.c_str(), fw::to_string(config.safety.region));
  return 0;
}

}  // namespace

int trajectory_mode(const Options& opt, const fw::ValidatedConfig& validated) {
  const fw::FirmwareConfig& config = validated.config();
  if (opt.mode == Mode::check) return check(config, opt);
  const fw::TrajectoryType type = config.trajectory.type;
  if (type != fw::TrajectoryType::circle && type != fw::TrajectoryType::lemniscate) {
    std::fprintf(stderr,
                 "tclf-estimate-region: %s: trajectory.type = \"%s\"; W needs a periodic "
                 "reference: use \"circle\" or \"lemniscate\"\n",
                 opt.config.c_str(), fw::to_string(type));
    return 2;
  }
  // One period of the reference: 2π / angular_rate for both the circle (99) and the lemniscate.
  const double period_s = 2.0 * std::numbers::pi / config.trajectory.angular_rate_radps;
  const Estimate estimate = std::visit(
      [&](const auto& tr, const auto& u) -> Estimate {
        using T = std::decay_t<decltype(tr)>;
        if constexpr (std::is_same_v<T, CircleTrajectory> ||
                      std::is_same_v<T, LemniscateTrajectory>) {
          return run(tr, u, config, period_s, opt);
        } else {
          return {};
        }
      },
      validated.trajectory(), validated.constraint());
  if (opt.mode == Mode::alpha_only) {
    std::printf("alpha_max = %.6g\n", rounded_down(estimate.alpha_max));
    return 0;
  }
  if (estimate.inside_failures != 0) {
    std::fprintf(stderr, "tclf-estimate-region: %d runs from inside W failed: not certified\n",
                 estimate.inside_failures);
    return 3;
  }
  if (opt.mode == Mode::certify) {
    return certify_into(
        opt, estimate.alpha_max,
        {"safety", "region", fw::format_certificate_line, fw::check_region_certificate});
  }
  std::printf(
      "To certify %s with this: add --certify (writes [safety] alpha_max and "
      "certificate)\n",
      opt.config.c_str());
  return 0;
}

}  // namespace tclf::region::tool
