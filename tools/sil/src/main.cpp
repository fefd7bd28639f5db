// tclf-sil: runs the firmware's ControlLoop against the simulated wheelchair, lock-step on the
// in-process virtual bus (deterministic: two runs give identical files). See kUsage.
#include <getopt.h>
#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "tclf/cli.hpp"
#include "tclf/sil/sil_runner.hpp"
#include "tclf/version.hpp"

namespace {

constexpr const char* kUsage =
    "usage: tclf-sil --config FILE --out DIR [--duration S] [--scenario NAME] [--settle S]\n"
    "                [--drive-profile tclf|cia402|odrive] [--candump FILE] [--no-localizer]\n"
    "                [--quiet]\n"
    "Runs the firmware's control loop against the simulated wheelchair on an in-process virtual\n"
    "bus, lock-step and deterministic. Writes DIR/NAME.csv, DIR/NAME.json and\n"
    "DIR/NAME_boundary.csv and prints the summary JSON on stdout. With [[sil.request]] tables\n"
    "(run-time reference requests at set times, docs/sil-scenarios.md) also\n"
    "DIR/NAME_requests.csv (each answer) and DIR/NAME_reference.csv (the reference status).\n"
    "\n"
    "  -c, --config FILE      firmware TOML (with its [sim] section)\n"
    "  -o, --out DIR          output directory (created)\n"
    "  -d, --duration S       simulated seconds; default: [sil] duration_s, else\n"
    "                         settle + trajectory + 10 s to stop\n"
    "  -s, --scenario NAME    file names; default: the config file's stem\n"
    "      --settle S         seconds before the first enable (default 0.5)\n"
    "  -p, --drive-profile NAME\n"
    "                         tclf, cia402 or odrive: overrides [drive] profile for the\n"
    "                         controller and the simulated drives\n"
    "      --candump FILE     also every frame of the virtual bus as a candump -L log\n"
    "                         (canplayer, tclf-hil replay)\n"
    "      --no-localizer     [sim]'s simulated localizer sends nothing: the same run on\n"
    "                         odometry alone (to compare with [localization])\n"
    "  -q, --quiet            no summary on stdout\n"
    "      --sil              ignored (tclf-controller --sil passes its arguments on)\n"
    "  -h, --help             this text\n"
    "  -V, --version          print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "the scenario ran and its files are written"},
    {1, "the run failed (config refused, output not writable)"},
    {tclf::cli::kUsageStatus, "usage error"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-sil", kUsage, kExitStatuses};

int usage_error(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

bool parse_seconds(const char* text, double& out) {
  return tclf::cli::parse_number(text, out, 0.0);
}

// 0: go on; -1: exit 0 (--help, --version); otherwise the exit status.
int parse_options(int argc, char** argv, tclf::sil::SilOptions& options) {
  enum { kSettle = 256, kCandump, kSil, kNoLocalizer };
  static const option kOptions[] = {{"config", required_argument, nullptr, 'c'},
                                    {"out", required_argument, nullptr, 'o'},
                                    {"duration", required_argument, nullptr, 'd'},
                                    {"scenario", required_argument, nullptr, 's'},
                                    {"settle", required_argument, nullptr, kSettle},
                                    {"drive-profile", required_argument, nullptr, 'p'},
                                    {"candump", required_argument, nullptr, kCandump},
                                    {"no-localizer", no_argument, nullptr, kNoLocalizer},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"sil", no_argument, nullptr, kSil},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  for (int opt; (opt = getopt_long(argc, argv, ":c:o:d:s:p:qhV", kOptions, nullptr)) != -1;) {
    switch (opt) {
      case 'c':
        options.config_path = optarg;
        break;
      case 'o':
        options.out_dir = optarg;
        break;
      case 'd':
        if (!parse_seconds(optarg, options.duration_s))
          return usage_error("--duration must be a number of seconds >= 0");
        break;
      case 's':
        options.scenario = optarg;
        break;
      case kSettle:
        if (!parse_seconds(optarg, options.settle_s))
          return usage_error("--settle must be a number of seconds >= 0");
        break;
      case 'p':
        options.drive_profile = optarg;
        break;
      case kCandump:
        options.candump_path = optarg;
        break;
      case 'q':
        options.quiet = true;
        break;
      case kNoLocalizer:
        options.localizer = false;
        break;
      case kSil:
        break;
      default:
        return tclf::cli::common_option(opt, kProgram, argv, -1);
    }
  }
  if (optind < argc) return usage_error(std::string("unexpected argument ") + argv[optind]);
  if (options.config_path.empty() || options.out_dir.empty()) {
    return usage_error("--config and --out are needed");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  tclf::sil::SilOptions options;
  if (const int rc = parse_options(argc, argv, options); rc != 0) return rc < 0 ? 0 : rc;
  if (::mkdir(options.out_dir.c_str(), 0755) != 0 && errno != EEXIST) {
    std::fprintf(stderr, "tclf-sil: cannot create %s\n", options.out_dir.c_str());
    return 1;
  }
  const auto summary = tclf::sil::run_scenario(options);
  if (!summary) {
    std::fprintf(stderr, "tclf-sil: %s\n", summary.error().text.data());
    return 1;
  }
  if (!options.quiet) {
    std::printf("%s\n", tclf::sil::to_json(*summary).c_str());
  }
  return 0;
}
