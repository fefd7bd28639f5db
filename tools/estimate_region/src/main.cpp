// tclf-estimate-region: alpha_max of Definition 4 for a firmware config, slice data for the plots,
// a closed-loop validation, and the certificate of W. See include/tclf/region/region.hpp and
// envelope_region.hpp for the maths. The config is read through the firmware's schema
// (tclf::firmware::bootstrap, as far as validate()), and the trajectory, U, Q and C are the
// objects the controller is built from. Options and exit status: kUsage.
#include <getopt.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tclf/cli.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/firmware/config.hpp"
#include "tool.hpp"

using namespace tclf::region::tool;

namespace {

constexpr const char* kUsage =
    "usage: tclf-estimate-region --config FILE --out DIR [--envelope] [--grid N] [--t-samples K]\n"
    "                            [--v-samples K] [--runs R] [--sim-s T] [--quick]\n"
    "                            [--certify | --alpha-only | --check]\n"
    "Estimates alpha_max of the certified region W = {e : V(e) < alpha_max} (Definition 4) for a\n"
    "firmware config, writes slice data for the plots and validates W in closed loop.\n"
    "\n"
    "  -c, --config FILE   firmware TOML (read through the firmware's schema)\n"
    "  -o, --out DIR       output directory (not needed with --alpha-only or --check)\n"
    "      --envelope      alpha_max(E) for every reference inside [envelope] (run-time\n"
    "                      references) instead of the configured [trajectory]'s\n"
    "      --grid N        grid points per error axis, >= 3\n"
    "      --t-samples K   trajectory time samples per period, >= 1\n"
    "      --v-samples K   reference speed samples across the envelope (--envelope), >= 2\n"
    "      --runs R        closed-loop validation runs inside and outside W\n"
    "      --sim-s T       seconds per validation run\n"
    "      --quick         a coarse grid and few short runs (smoke tests)\n"
    "      --certify       also write alpha_max and the certificate into FILE's [safety] table\n"
    "                      ([envelope] with --envelope)\n"
    "      --alpha-only    only the grid scans: print alpha_max (what --certify would write)\n"
    "      --check         only compare the certificate in FILE with the config\n"
    "  -h, --help          this text\n"
    "  -V, --version       print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "done (--check: the certificate matches)"},
    {1, "--check: the certificate is stale or missing; --certify: FILE not written"},
    {tclf::cli::kUsageStatus, "usage error, or a config W cannot be estimated for"},
    {3, "a validation run from inside W failed: not certified"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-estimate-region", kUsage, kExitStatuses};

int usage_error(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

bool parse_int(const char* text, int& out) {
  char* end = nullptr;
  const long value = std::strtol(text, &end, 10);
  out = static_cast<int>(value);
  return end != text && *end == '\0' && value >= 0 && value <= 1'000'000;
}

bool parse_seconds(const char* text, double& out) {
  return tclf::cli::parse_number(text, out) && out > 0.0;
}

// The grid and validation options as given: part of the certificate line.
void keep_option(Options& opt, const char* name, const char* value) {
  opt.grid_options += (opt.grid_options.empty() ? "" : " ") + std::string(name) +
                      (value != nullptr ? std::string(" ") + value : std::string());
}

void set_quick(Options& opt) {
  opt.grid = {11, 4};
  opt.envelope_grid = {11, 4};
  opt.validation.inside_runs = opt.validation.outside_runs = opt.envelope_validation.runs = 8;
  opt.validation.sim_s = opt.envelope_validation.sim_s = 5.0;
  opt.validation.converged_error = opt.envelope_validation.converged_error = 0.5;
}

enum OptionId {
  kGrid = 256,
  kTSamples,
  kVSamples,
  kRuns,
  kSimS,
  kQuick,
  kEnvelope,
  kCertify,
  kAlphaOnly,
  kCheck
};

constexpr const char* kNumericNames[] = {"--grid", "--t-samples", "--v-samples", "--runs",
                                         "--sim-s"};

// A grid or validation option; 0 or the exit status.
int apply_numeric(int id, const char* value, Options& opt) {
  int n = 0;
  double s = 0.0;
  switch (id) {
    case kGrid:
      if (!parse_int(value, n)) return usage_error("--grid needs a number");
      opt.grid.e_points = opt.envelope_grid.e_points = n;
      break;
    case kTSamples:
      if (!parse_int(value, opt.grid.t_points)) return usage_error("--t-samples needs a number");
      break;
    case kVSamples:
      if (!parse_int(value, n)) return usage_error("--v-samples needs a number");
      opt.envelope_grid.v_points = n;
      break;
    case kRuns:
      if (!parse_int(value, n) || n < 1) return usage_error("--runs must be >= 1");
      opt.validation.inside_runs = opt.validation.outside_runs = opt.envelope_validation.runs = n;
      break;
    default:  // kSimS
      if (!parse_seconds(value, s)) return usage_error("--sim-s must be > 0");
      opt.validation.sim_s = opt.envelope_validation.sim_s = s;
      break;
  }
  return 0;
}

// 0: go on; -1: exit 0 (--help, --version); otherwise the exit status.
int parse_options(int argc, char** argv, Options& opt) {
  static const option kOptions[] = {{"config", required_argument, nullptr, 'c'},
                                    {"out", required_argument, nullptr, 'o'},
                                    {"grid", required_argument, nullptr, kGrid},
                                    {"t-samples", required_argument, nullptr, kTSamples},
                                    {"v-samples", required_argument, nullptr, kVSamples},
                                    {"runs", required_argument, nullptr, kRuns},
                                    {"sim-s", required_argument, nullptr, kSimS},
                                    {"quick", no_argument, nullptr, kQuick},
                                    {"envelope", no_argument, nullptr, kEnvelope},
                                    {"certify", no_argument, nullptr, kCertify},
                                    {"alpha-only", no_argument, nullptr, kAlphaOnly},
                                    {"check", no_argument, nullptr, kCheck},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  for (int id; (id = getopt_long(argc, argv, ":c:o:hV", kOptions, nullptr)) != -1;) {
    if (id >= kGrid && id <= kSimS) {
      if (const int rc = apply_numeric(id, optarg, opt); rc != 0) return rc;
      keep_option(opt, kNumericNames[id - kGrid], optarg);
      continue;
    }
    switch (id) {
      case 'c':
        opt.config = optarg;
        break;
      case 'o':
        opt.out = optarg;
        break;
      case kQuick:
        set_quick(opt);
        keep_option(opt, "--quick", nullptr);
        break;
      case kEnvelope:
        opt.envelope = true;
        break;
      case kCertify:
        opt.mode = Mode::certify;
        break;
      case kAlphaOnly:
        opt.mode = Mode::alpha_only;
        break;
      case kCheck:
        opt.mode = Mode::check;
        break;
      default:
        return tclf::cli::common_option(id, kProgram, argv, -1);
    }
  }
  if (optind < argc) return usage_error(std::string("unexpected argument ") + argv[optind]);
  if (opt.config.empty()) return usage_error("--config is needed");
  if (opt.out.empty() && (opt.mode == Mode::estimate || opt.mode == Mode::certify)) {
    return usage_error("--out is needed (except with --alpha-only or --check)");
  }
  if (opt.grid.e_points < 3 || opt.grid.t_points < 1 || opt.envelope_grid.v_points < 2) {
    return usage_error("--grid must be >= 3, --t-samples >= 1 and --v-samples >= 2");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (const int rc = parse_options(argc, argv, opt); rc != 0) return rc < 0 ? 0 : rc;
  // The firmware's start-up as far as the validated config (the schema's ranges, the cross-key
  // rules, the ID plan, Assumption 2): the certificate is what this tool writes, so it is not
  // checked here, and the trajectory and U are the ones validation built.
  fw::StartupRequest request;
  request.config_path = opt.config.c_str();
  request.use = fw::ConfigUse::library;
  request.through = fw::StartupStage::validated;
  const fw::Startup startup = fw::bootstrap(request);
  if (!startup.ok()) {
    std::fprintf(stderr, "tclf-estimate-region: %s\n", startup.message().c_str());
    return 2;
  }
  const fw::ValidatedConfig& validated = *startup.config;
  const fw::FirmwareConfig& config = validated.config();
  if (opt.mode != Mode::check && config.controller.type != fw::ControllerType::proposed) {
    std::fprintf(stderr,
                 "tclf-estimate-region: %s: controller.type = \"%s\"; W is certified for the "
                 "minimizing input k̄ of the proposed controller (62) only\n",
                 opt.config.c_str(), fw::to_string(config.controller.type));
    return 2;
  }
  return opt.envelope ? envelope_mode(opt, validated) : trajectory_mode(opt, validated);
}
