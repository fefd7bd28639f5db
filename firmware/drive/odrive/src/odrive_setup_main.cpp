// tclf-odrive-setup --config FILE [--firmware 0.5|0.6] [--bitrate BPS] [--markdown]: print the
// odrivetool
// commands that set up the two ODrive axes for FILE's [drive] and loop: node IDs, bit rate, the
// heartbeat and encoder message rates, the axis watchdog and the velocity and current limits,
// each derived by the functions the profile uses (odrive_cansimple.hpp), so the deploy step and
// the profile's checks cannot drift. --firmware overrides [drive] odrive_firmware; --markdown
// puts the commands in a fenced code block. The blocks of docs/drives/odrive.md are this tool's
// output (tests/support/check_readme_section.sh).
#include <getopt.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tclf/cli.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/drive/odrive_cansimple.hpp"
#include "tclf/firmware/drive/odrive_profile.hpp"
#include "tclf/version.hpp"

namespace {

using tclf::firmware::FirmwareConfig;
using tclf::firmware::OdriveFirmware;
namespace odrive = tclf::firmware::drive::odrive;

// One axis's settings; `axis` is "odrv0.axis0" or "odrv0.axis1".
void print_axis(const FirmwareConfig& c, const char* axis, int node_id, bool v06) {
  std::printf("%s.config.can.node_id = %d\n", axis, node_id);
  std::printf("%s.config.can.%s = %d  # drive.heartbeat_timeout_ms / 3\n", axis,
              v06 ? "heartbeat_msg_rate_ms" : "heartbeat_rate_ms",
              odrive::heartbeat_rate_ms(c.drive.heartbeat_timeout_ms));
  std::printf("%s.config.can.%s = %d  # loop.period_ms (at most timeouts.odometry_ms / 3)\n", axis,
              v06 ? "encoder_msg_rate_ms" : "encoder_rate_ms",
              odrive::encoder_rate_ms(c.loop.period_ms, c.timeouts.odometry_ms));
  std::printf("%s.config.watchdog_timeout = %g  # 5 x loop.period_ms + J [s]\n", axis,
              odrive::watchdog_timeout_ms(c.loop.period_ms, c.drive.jitter_margin_ms) / 1000.0);
  std::printf("%s.config.enable_watchdog = True\n", axis);
  std::printf("%s.controller.config.enable_vel_limit = True\n", axis);
  std::printf(
      "%s.controller.config.vel_limit = %.9g  # limits.wheel_speed_radps x drive.gear_ratio / 2 pi "
      "[turn/s]\n",
      axis, static_cast<double>(odrive::vel_limit_turns_per_s(c)));
  std::printf("%s.%s = %g  # drive.odrive_current_limit_a [A]\n", axis,
              v06 ? "config.motor.current_soft_max" : "motor.config.current_lim",
              static_cast<double>(odrive::current_limit_a(c)));
}

void print_setup(const FirmwareConfig& c, const char* path, long bitrate) {
  const bool v06 = c.drive.odrive_firmware == OdriveFirmware::v0_6;
  std::printf("# tclf-odrive-setup --config %s --firmware %s\n", path, v06 ? "0.6" : "0.5");
  if (v06) {
    // ODrive Pro / S1: one axis per board, each board on its own USB session.
    const int nodes[2] = {c.drive.left_node_id, c.drive.right_node_id};
    for (int i = 0; i < 2; ++i) {
      std::printf("# %s board (firmware 0.6), alone on USB:\n", i == 0 ? "left" : "right");
      std::printf("odrv0.can.config.baud_rate = %ld\n", bitrate);
      print_axis(c, "odrv0.axis0", nodes[i], true);
      std::printf("odrv0.save_configuration()\n");
    }
    return;
  }
  // ODrive v3.x: one board, axis0 the left wheel and axis1 the right one.
  std::printf("# one ODrive v3.x board (firmware 0.5): axis0 left, axis1 right\n");
  std::printf("odrv0.can.config.baud_rate = %ld\n", bitrate);
  print_axis(c, "odrv0.axis0", c.drive.left_node_id, false);
  print_axis(c, "odrv0.axis1", c.drive.right_node_id, false);
  std::printf("odrv0.save_configuration()\n");
}

constexpr const char* kUsage =
    "usage: tclf-odrive-setup --config FILE [--firmware 0.5|0.6] [--bitrate BPS] [--markdown]\n"
    "Prints the odrivetool commands that set up the two ODrive axes for FILE's [drive] and\n"
    "[loop]: node IDs, bit rate, heartbeat and encoder message rates, the axis watchdog, the\n"
    "velocity and current limits.\n"
    "\n"
    "  -c, --config FILE      firmware TOML with drive.profile = \"odrive\"\n"
    "  -f, --firmware V       0.5 or 0.6: overrides [drive] odrive_firmware\n"
    "  -b, --bitrate BPS      CAN bit rate (default 500000, as 80-tclf-can0.network)\n"
    "  -m, --markdown         the commands in a fenced code block (docs/drives/odrive.md)\n"
    "  -h, --help             this text\n"
    "  -V, --version          print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "printed"},
    {1, "the config is refused"},
    {tclf::cli::kUsageStatus, "usage error"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-odrive-setup", kUsage, kExitStatuses};

int usage_error(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

struct Options {
  const char* path = nullptr;
  const char* firmware = nullptr;
  long bitrate = 500000;  // firmware/deploy/80-tclf-can0.network's BitRate=
  bool markdown = false;
};

// 0: go on; -1: exit 0 (--help, --version); otherwise the exit status.
int parse_options(int argc, char** argv, Options& o) {
  static const option kOptions[] = {{"config", required_argument, nullptr, 'c'},
                                    {"firmware", required_argument, nullptr, 'f'},
                                    {"bitrate", required_argument, nullptr, 'b'},
                                    {"markdown", no_argument, nullptr, 'm'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  char* end = nullptr;
  for (int opt; (opt = getopt_long(argc, argv, ":c:f:b:mhV", kOptions, nullptr)) != -1;) {
    switch (opt) {
      case 'c':
        o.path = optarg;
        break;
      case 'f':
        if (std::strcmp(optarg, "0.5") != 0 && std::strcmp(optarg, "0.6") != 0) {
          return usage_error("--firmware must be 0.5 or 0.6");
        }
        o.firmware = optarg;
        break;
      case 'b':
        o.bitrate = std::strtol(optarg, &end, 10);
        if (end == optarg || *end != '\0' || o.bitrate <= 0) {
          return usage_error("--bitrate must be a positive number of bit/s");
        }
        break;
      case 'm':
        o.markdown = true;
        break;
      default:
        return tclf::cli::common_option(opt, kProgram, argv, -1);
    }
  }
  if (optind < argc) return usage_error(std::string("unexpected argument ") + argv[optind]);
  if (o.path == nullptr) return usage_error("--config is needed");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int rc = parse_options(argc, argv, o); rc != 0) return rc < 0 ? 0 : rc;
  auto config = tclf::firmware::load_config(o.path);
  if (!config) {
    std::fprintf(stderr, "tclf-odrive-setup: %s\n", config.error().text.data());
    return 1;
  }
  // The axes are set up for the ODrive profile, whatever [drive] profile the file names: its
  // node IDs, endpoints and periods must be ones that profile runs with.
  if (auto odrive = tclf::firmware::drive::OdriveProfile::validate(*config); !odrive) {
    std::fprintf(stderr, "tclf-odrive-setup: %s: %s\n", o.path, odrive.error().text.data());
    return 1;
  }
  if (o.firmware != nullptr) {
    config->drive.odrive_firmware =
        std::strcmp(o.firmware, "0.5") == 0 ? OdriveFirmware::v0_5 : OdriveFirmware::v0_6;
  }
  if (o.markdown) std::printf("```python\n");
  print_setup(*config, o.path, o.bitrate);
  if (o.markdown) std::printf("```\n");
  return 0;
}
