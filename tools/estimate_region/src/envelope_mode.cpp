// tclf-estimate-region --envelope: alpha_max(E) for every reference inside [envelope], its
// closed-loop validation on random references inside E, and the certificate in [envelope]. See
// include/tclf/region/envelope_region.hpp and docs/research/envelope-certificate.md.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <variant>

#include "tclf/firmware/build.hpp"
#include "tclf/firmware/certificate.hpp"
#include "tool.hpp"

namespace tclf::region::tool {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void write_json(const Options& opt, const ReferenceEnvelope& e, double c2,
                const EnvelopeEstimate& est, const EnvelopeValidationResult& v, double scan_s,
                double validation_s) {
  const EnvelopeGridResult& coarse = est.coarse;
  const EnvelopeGridResult& fine = est.fine;
  std::filesystem::create_directories(opt.out);
  const std::string path = opt.out + "/region.json";
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "tclf-estimate-region: cannot write %s\n", path.c_str());
    std::exit(1);
  }
  const EnvelopeSample& w = fine.worst;
  std::fprintf(f, "{\n  \"mode\": \"envelope\",\n  \"alpha_max\": %.9g,\n", est.alpha_max);
  std::fprintf(f,
               "  \"envelope\": {\"v_min_mps\": %.9g, \"v_max_mps\": %.9g, "
               "\"yaw_rate_max_radps\": %.9g, \"accel_max_mps2\": %.9g, "
               "\"decel_max_mps2\": %.9g},\n",
               e.v_min_mps, e.v_max_mps, e.yaw_rate_max_radps, e.accel_max_mps2, e.decel_max_mps2);
  std::fprintf(f,
               "  \"validation\": {\"runs\": %d, \"failures\": %d, \"vdot_violations\": %d, "
               "\"not_converged\": %d, \"constraint_violations\": %d, \"left_w\": %d, "
               "\"max_final_error\": %.6g, \"references_refused\": %d, \"sim_s\": %g, "
               "\"converged_error\": %g},\n",
               v.runs, v.failures, v.vdot_violations, v.not_converged, v.constraint_violations,
               v.left_w, v.max_final_error, v.references_refused, opt.envelope_validation.sim_s,
               opt.envelope_validation.converged_error);
  std::fprintf(f,
               "  \"details\": {\"source\": \"%s\", \"c1\": %.9g, \"c2\": %.9g, "
               "\"domain\": \"|e3| < pi/2, alpha <= c2\", \"scanned_v_bar_below\": %.9g,\n"
               "    \"coarse\": {\"e_points\": %d, \"v_points\": %d, \"alpha\": %.9g, "
               "\"evaluated\": %lld, \"violating\": %lld},\n"
               "    \"fine\": {\"e_points\": %d, \"v_points\": %d, \"alpha\": %.9g, "
               "\"evaluated\": %lld, \"violating\": %lld},\n"
               "    \"alpha_coarse\": %.9g, \"alpha_fine\": %.9g,\n"
               "    \"worst_violation\": {\"u1r\": %.9g, \"u2r\": %.9g, \"u1r_dot\": %.9g, "
               "\"e_body\": [%.9g, %.9g, %.9g], \"v_bar\": %.9g, \"F\": %.9g},\n"
               "    \"scan_s\": %.3f, \"validation_s\": %.3f,\n"
               "    \"safety\": \"alpha_max = min(0.95 alpha_fine, alpha_fine - 2 |alpha_coarse - "
               "alpha_fine|)\"}\n}\n",
               opt.config.c_str(), 2.0 * e.v_max_mps, c2, est.limit, opt.envelope_grid.e_points,
               opt.envelope_grid.v_points, coarse.alpha, static_cast<long long>(coarse.evaluated),
               static_cast<long long>(coarse.violating), est.fine_grid.e_points,
               est.fine_grid.v_points, fine.alpha, static_cast<long long>(fine.evaluated),
               static_cast<long long>(fine.violating), est.alpha_coarse, est.alpha_fine, w.u1r,
               w.u2r, w.u1r_dot, w.e(0), w.e(1), w.e(2), w.v_bar, w.F, scan_s, validation_s);
  std::fclose(f);
  std::printf("  wrote %s\n", path.c_str());
}

template <class C>
Estimate run_envelope(const C& constraint, const fw::FirmwareConfig& config, const Options& opt) {
  const ReferenceEnvelope e = fw::envelope_of(config.envelope);
  const EnvelopeProblem<C> problem(e, constraint,
                                   UnicycleTclf(fw::tclf_params_of(config.controller)),
                                   fw::proposed_params_of(config.controller));
  std::printf(
      "tclf-estimate-region --envelope: %s, E: u1r in [%g, %g] m/s, |u2r| <= %g rad/s, u1r_dot "
      "in [-%g, %g] m/s2; c1 = %.6g, c2 = %.6g\n",
      opt.config.c_str(), e.v_min_mps, e.v_max_mps, e.yaw_rate_max_radps, e.decel_max_mps2,
      e.accel_max_mps2, problem.c1(), problem.c2());
  const Clock::time_point start = Clock::now();
  const EnvelopeEstimate est = problem.estimate(opt.envelope_grid);
  const double scan_s = seconds_since(start);
  for (const auto& [limit, alpha] : est.zooms) {
    std::printf("  locate %d^3 x %d u1r in V̄ < %.6g: alpha = %.6g\n", opt.envelope_grid.e_points,
                opt.envelope_grid.v_points, limit, alpha);
  }
  const EnvelopeGridResult& coarse = est.coarse;
  const EnvelopeGridResult& fine = est.fine;
  const EnvelopeGridOptions& fine_grid = est.fine_grid;
  const double alpha_max = est.alpha_max;
  std::printf("  coarse %d^3 x %d u1r x 4 corners: alpha = %.6g (%lld violating of %lld)\n",
              opt.envelope_grid.e_points, opt.envelope_grid.v_points, coarse.alpha,
              static_cast<long long>(coarse.violating), static_cast<long long>(coarse.evaluated));
  std::printf("  fine   %d^3 x %d u1r x 4 corners: alpha = %.6g (%lld violating of %lld)\n",
              fine_grid.e_points, fine_grid.v_points, fine.alpha,
              static_cast<long long>(fine.violating), static_cast<long long>(fine.evaluated));
  std::printf("  alpha_max(E) = %.6g (scans %.1f s)\n", alpha_max, scan_s);
  if (opt.mode == Mode::alpha_only) return {alpha_max, 0};
  const Clock::time_point validation_start = Clock::now();
  const EnvelopeValidationResult v = problem.validate(alpha_max, opt.envelope_validation);
  const double validation_s = seconds_since(validation_start);
  std::printf(
      "  validation: %d runs on random references inside E, %d failures (V̇ > -Q: %d, not "
      "converged: %d, outside U: %d; %.1f s)\n",
      v.runs, v.failures, v.vdot_violations, v.not_converged, v.constraint_violations,
      validation_s);
  write_json(opt, e, problem.c2(), est, v, scan_s, validation_s);
  return {alpha_max, v.failures};
}

}  // namespace

int envelope_mode(const Options& opt, const fw::ValidatedConfig& validated) {
  const fw::FirmwareConfig& config = validated.config();
  if (opt.mode == Mode::check) {
    if (auto ok = fw::check_envelope_certificate(config, opt.config.c_str()); !ok) {
      std::fprintf(stderr, "tclf-estimate-region: %s: %s\n", opt.config.c_str(),
                   ok.error().text.data());
      return 1;
    }
    std::printf("tclf-estimate-region: %s: the envelope certificate matches (mode = \"%s\")\n",
                opt.config.c_str(), fw::to_string(config.envelope.mode));
    return 0;
  }
  const fw::ConstraintVariant& constraint = validated.constraint();
  // E inside int U with the margin (validate_config checks it only when mode != "off").
  const ReferenceEnvelope e = fw::envelope_of(config.envelope);
  const auto inside =
      std::visit([&](const auto& u) { return check_envelope_inside(e, u); }, constraint);
  if (!inside) {
    std::fprintf(stderr, "tclf-estimate-region: %s: [envelope]: %s\n", opt.config.c_str(),
                 inside.error().text.data());
    return 2;
  }
  const Estimate estimate =
      std::visit([&](const auto& u) { return run_envelope(u, config, opt); }, constraint);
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
        {"envelope", "mode", fw::format_envelope_certificate_line, fw::check_envelope_certificate});
  }
  std::printf(
      "To certify %s with this: add --certify (writes [envelope] mode, alpha_max and "
      "certificate)\n",
      opt.config.c_str());
  return 0;
}

}  // namespace tclf::region::tool
