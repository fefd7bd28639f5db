// tclf-cia402-doc --markdown FILE... [--example DOC]: the table of docs/drives/cia402.md: what the
// cia402 profile writes to each drive, printed from the one table the firmware walks
// (cia402_config_table.hpp) with the values of the config FILE... (concatenated; --example
// appends DOC's CiA 402 [drive] example, between its cia402-drive-example markers), and
// the drive-side monitoring times and stopping time derived from it (cia402_monitoring.hpp).
// The ctest cia402_readme_table keeps docs/drives/cia402.md identical to it.
// tclf-cia402-doc --dcf FILE... [--example DOC] [--node ID]: the same writes and the PDO
// mapping as a CiA 306 DCF fragment for one drive (default: the left one), cia402_dcf.hpp;
// tests/tools/test_cia402_dcf.py checks it against the config-table test's golden frames.
// Start-up tool: allocates.
#include <getopt.h>

#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>

#include "cia402_dcf.hpp"
#include "tclf/cli.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/drive/cia402_config_table.hpp"
#include "tclf/firmware/drive/cia402_monitoring.hpp"
#include "tclf/firmware/drive/cia402_profile.hpp"
#include "tclf/version.hpp"

namespace {

using namespace tclf::firmware;
using namespace tclf::firmware::drive::cia402;

bool read_file(const char* path, std::string& text) {
  std::FILE* file = std::fopen(path, "rb");
  if (file == nullptr) return false;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, file)) > 0) text.append(buffer, n);
  std::fclose(file);
  return true;
}

// The lines between "<!-- cia402-drive-example: begin" and "<!-- cia402-drive-example: end",
// without the ``` fences.
std::string readme_example(const std::string& readme) {
  std::string out;
  bool inside = false;
  std::size_t pos = 0;
  while (pos < readme.size()) {
    const std::size_t end = std::min(readme.find('\n', pos), readme.size());
    const std::string_view line(readme.data() + pos, end - pos);
    pos = end + 1;
    if (line.starts_with("<!-- cia402-drive-example: begin")) {
      inside = true;
    } else if (line.starts_with("<!-- cia402-drive-example: end")) {
      inside = false;
    } else if (inside && !line.starts_with("```")) {
      out.append(line).append("\n");
    }
  }
  return out;
}

std::string value_text(const ConfigRow& row, std::uint32_t value) {
  char text[32];
  if (shown_in_hex(row)) {
    std::snprintf(text, sizeof text, "0x%08" PRIX32, value);
  } else {
    std::snprintf(text, sizeof text, "%lld", static_cast<long long>(object_value(row, value)));
  }
  return text;
}

const char* refusal_text(Refusal refusal) {
  switch (refusal) {
    case Refusal::fault:
      return "drive fault";
    case Refusal::monitoring:
      return "drive fault unless `allow_unmonitored`";
    case Refusal::deadline:
      return "absent: not supported (allowed); else as 0x1016";
    case Refusal::absent_is_fine:
      return "absent: nothing to do; else drive fault";
  }
  return "";
}

const char* applies_text(Applies applies) {
  switch (applies) {
    case Applies::profile_velocity:
      return "not written (`profile_velocity` only)";
    case Applies::cyclic_sync_velocity:
      return "not written (`cyclic_sync_velocity` only)";
    case Applies::monitored:
      return "not written (`master_node_id` = 0)";
    case Applies::always:
      break;
  }
  return "";
}

// "How" column: the constant itself, or how it is computed.
std::string how_text(const ConfigRow& row) {
  std::string how = row.transfer == Transfer::read_expect ? "read; must be " : "";
  if (row.value == ValueSource::constant) return how + value_text(row, row.constant);
  return how + describe(row.value);
}

void print_rows(const ConfigValues& values, std::uint8_t node_id) {
  std::printf("| Object | Value | Here (node %u) | Read back | Refused | Why |\n",
              static_cast<unsigned>(node_id));
  std::printf("|---|---|---|---|---|---|\n");
  for (const ConfigRow& row : kConfigTable) {
    std::string here;
    if (!row_applies(row, values)) {
      here = applies_text(row.applies);
    } else if (row.transfer == Transfer::disable_pdo) {
      here = "bit 31 set";
    } else {
      here = value_text(row, row_value(row, values, node_id));
    }
    const char* check = row.check == Check::equal ? "=" : row.check == Check::at_most ? "≤" : "";
    std::printf("| 0x%04X:%02X %s | %s | %s | %s | %s | %s |\n", row.index, row.sub_index, row.name,
                how_text(row).c_str(), here.c_str(), check, refusal_text(row.refusal), row.why);
  }
}

void print_monitoring(const FirmwareConfig& config, const ConfigValues& v) {
  const MonitoringTimes& m = v.monitoring;
  const StoppingTime stop = stopping_time(m, v.max_velocity, v.acceleration);
  const double speed_mps = config.limits.wheel_speed_radps * config.chair.wheel_radius_m;
  const auto distance = [&](std::int32_t detect_ms) {
    return speed_mps * detect_ms / 1000.0 + speed_mps * stop.deceleration_s / 2.0;
  };
  std::printf("\n| Monitoring | Derivation | Here |\n|---|---|---|\n");
  std::printf("| T loop period | `loop.period_ms` | %d ms |\n", m.loop_period_ms);
  std::printf("| S SYNC period | `sync_period_ms`, 0 = T | %d ms |\n", m.sync_period_ms);
  std::printf("| P firmware heartbeat 0x%03X | %d T | %d ms |\n",
              0x700 + static_cast<unsigned>(v.master_node_id), kProducerLoopPeriods,
              m.producer_period_ms);
  std::printf("| J jitter margin | `jitter_margin_ms`, 0 = max(%d T, %d ms) | %d ms |\n",
              drive::kJitterLoopPeriods, drive::kJitterFloorMs, m.jitter_margin_ms);
  std::printf("| C drive's consumer time 0x1016:01 | %d P + J (one lost heartbeat) | %d ms |\n",
              1 + kLostHeartbeats, m.consumer_time_ms);
  std::printf("| D RPDO1 deadline 0x1400:05 | %d S + J | %d ms |\n", kDeadlineSyncPeriods,
              m.rpdo_deadline_ms);
  std::printf("| Quick stop from the top speed | 0x607F / 0x6085 = %" PRIu32 " / %" PRIu32
              " | %.3f s |\n",
              v.max_velocity, v.acceleration, stop.deceleration_s);
  std::printf(
      "| Stopping time after the firmware stops | D + 0x607F / 0x6085 (C + ... without "
      "the deadline) | %.3f s (%.3f s) |\n",
      stop.with_deadline_s, stop.with_heartbeat_s);
  std::printf(
      "| Distance from the top wheel speed %.2f m/s | v · D + v · 0x607F / 0x6085 / 2 "
      "(v · C + ...) | %.2f m (%.2f m) |\n",
      speed_mps, distance(m.rpdo_deadline_ms), distance(m.consumer_time_ms));
}

constexpr const char* kUsage =
    "usage: tclf-cia402-doc --markdown CONFIG.toml... [--example FILE.md]\n"
    "       tclf-cia402-doc --dcf CONFIG.toml... [--example FILE.md] [--node ID]\n"
    "Prints what the cia402 drive profile writes to each drive for the config made of the files\n"
    "given, in order: the table of docs/drives/cia402.md (object, value, why) and the drive-side\n"
    "monitoring and stopping times derived from it, or the same writes and the PDO mapping as a\n"
    "CiA 306 DCF fragment for one drive.\n"
    "\n"
    "  -m, --markdown         print the tables\n"
    "  -d, --dcf              print the DCF fragment\n"
    "  -n, --node ID          the drive of the DCF (default: drive.left_node_id)\n"
    "  -e, --example FILE     add FILE's CiA 402 [drive] example (between its\n"
    "                         cia402-drive-example markers) at this place\n"
    "  -h, --help             this text\n"
    "  -V, --version          print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "printed"},
    {1, "a file cannot be read, or the config is refused or not drive.profile = \"cia402\""},
    {tclf::cli::kUsageStatus, "usage error"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-cia402-doc", kUsage, kExitStatuses};

struct Args {
  bool markdown = false;
  bool dcf = false;
  std::string text;   // the configs, concatenated
  std::string names;  // as given, for the DCF's header
  long node = -1;     // --node; -1: the left drive
  int files = 0;
};

int usage_error(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

// A config file or the documented example, appended in the order given; 0 or 1 (unreadable).
int add_file(Args& args, const char* path, bool example) {
  std::string file;
  if (!read_file(path, file)) {
    std::fprintf(stderr, "tclf-cia402-doc: cannot read %s\n", path);
    return 1;
  }
  // Each file's keys over the earlier ones' (the README's [drive] over the shipped file's).
  auto text = overlay_config_text(args.text, example ? readme_example(file) : file);
  if (!text) {
    std::fprintf(stderr, "tclf-cia402-doc: %s: %s\n", path, text.error().text.data());
    return 1;
  }
  args.text = *text;
  args.names += (args.names.empty() ? "" : " + ") +
                std::string(example ? "the CiA 402 example of " + std::string(path) : path);
  args.files += example ? 0 : 1;
  return 0;
}

// 0: parsed; -1: exit 0 (--help, --version); else the exit status (2 usage, 1 unreadable file).
int parse_args(int argc, char** argv, Args& args) {
  static const option kOptions[] = {{"markdown", no_argument, nullptr, 'm'},
                                    {"dcf", no_argument, nullptr, 'd'},
                                    {"node", required_argument, nullptr, 'n'},
                                    {"example", required_argument, nullptr, 'e'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  // "-": files come back in order as option 1, so --example stays where it was given.
  for (int opt; (opt = getopt_long(argc, argv, "-:mdn:e:hV", kOptions, nullptr)) != -1;) {
    char* end = nullptr;
    switch (opt) {
      case 'm':
        args.markdown = true;
        break;
      case 'd':
        args.dcf = true;
        break;
      case 'n':
        args.node = std::strtol(optarg, &end, 0);
        if (*end != '\0' || end == optarg) return usage_error("--node needs a node ID");
        break;
      case 1:
      case 'e':
        if (add_file(args, optarg, opt == 'e') != 0) return 1;
        break;
      default:
        return tclf::cli::common_option(opt, kProgram, argv, -1);
    }
  }
  if (args.markdown == args.dcf) return usage_error("one of --markdown and --dcf is needed");
  if (args.files == 0) return usage_error("at least one CONFIG.toml is needed");
  if (args.node >= 0 && !args.dcf) return usage_error("--node goes with --dcf");
  return 0;
}

int print_dcf(const FirmwareConfig& config, const ConfigValues& values, const Args& args) {
  const long left = config.drive.left_node_id;
  const long node = args.node < 0 ? left : args.node;
  if (node != left && node != config.drive.right_node_id) {
    std::fprintf(stderr,
                 "tclf-cia402-doc: --node %ld is neither drive.left_node_id (%ld) nor "
                 "drive.right_node_id (%d)\n",
                 node, left, config.drive.right_node_id);
    return 1;
  }
  std::string error;
  const std::string dcf =
      dcf_text(config, values, static_cast<std::uint8_t>(node), args.names, error);
  if (dcf.empty()) {
    std::fprintf(stderr, "tclf-cia402-doc: %s\n", error.c_str());
    return 1;
  }
  std::fputs(dcf.c_str(), stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (const int rc = parse_args(argc, argv, args); rc != 0) return rc < 0 ? 0 : rc;
  const auto config = parse_config(args.text);
  if (!config) {
    std::fprintf(stderr, "tclf-cia402-doc: %s\n", config.error().text.data());
    return 1;
  }
  if (config->drive.profile != DriveProfileType::cia402) {
    std::fprintf(stderr, "tclf-cia402-doc: the config's drive.profile is not \"cia402\"\n");
    return 1;
  }
  if (auto valid = tclf::firmware::drive::Cia402Profile::validate(*config); !valid) {
    std::fprintf(stderr, "tclf-cia402-doc: %s\n", valid.error().text.data());
    return 1;
  }
  const ConfigValues values = config_values(*config);
  if (args.dcf) return print_dcf(*config, values, args);
  print_rows(values, static_cast<std::uint8_t>(config->drive.left_node_id));
  print_monitoring(*config, values);
  return 0;
}
