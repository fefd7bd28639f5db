// tclf-config-doc --markdown: print the configuration reference of docs/configuration.md,
// generated from the schema table (config_schema.cpp), so the documented ranges and defaults
// cannot drift from the checked ones. tests/support/check_readme_section.sh keeps the page
// identical to it.
// tclf-config-doc --effective FILE: parse and validate FILE through the schema and print every
// key with the value the firmware runs with (defaults filled in) as TOML, so that programs in
// other languages (tools/hil) read a config through the same schema instead of guessing defaults.
// tclf-config-doc --fingerprint FILE: the fingerprint FirmwareVersion carries for FILE.
#include <getopt.h>

#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>

#include "tclf/cli.hpp"
#include "tclf/firmware/config_fingerprint.hpp"
#include "tclf/firmware/config_schema.hpp"

namespace {

using namespace tclf::firmware;

void print_range(const ConfigKey& row) {
  switch (row.type) {
    case KeyType::number:
    case KeyType::triple:
    case KeyType::waypoints:
      std::printf("%g … %g", row.min, row.max);
      if (row.type != KeyType::number) std::printf(" each");
      break;
    case KeyType::integer:
      std::printf("%lld … %lld", static_cast<long long>(row.min), static_cast<long long>(row.max));
      break;
    case KeyType::choice:
      for (std::size_t i = 0; i < row.choices.size(); ++i) {
        std::printf("%s`%s`", i == 0 ? "" : ", ", row.choices[i]);
      }
      break;
    case KeyType::text:
    case KeyType::name:
      std::printf("%g … %g characters", row.min, row.max);
      break;
    case KeyType::certificate:
      std::printf("see below");
      break;
  }
}

void print_default(const ConfigKey& row, const FirmwareConfig& defaults) {
  char value[128];
  switch (row.type) {
    case KeyType::number:
      std::printf("%g", row.number_in(defaults));
      return;
    case KeyType::triple: {
      const auto& v = *row.triple_at(const_cast<FirmwareConfig&>(defaults));
      std::printf("[%g, %g, %g]", v[0], v[1], v[2]);
      return;
    }
    case KeyType::waypoints:
    case KeyType::certificate:
      std::printf("none");
      return;
    case KeyType::integer:
    case KeyType::choice:
    case KeyType::text:
    case KeyType::name:
      format_value(row, defaults, value, sizeof value);
      if (value[0] == '\0') {
        std::printf("`\"\"`");  // an empty name (the root namespace)
        return;
      }
      std::printf(row.type == KeyType::integer ? "%s" : "`%s`", value);
      return;
  }
}

// The validated config, section by section; waypoints and the certificate are left out (the
// first has no scalar form here, the second is not a setting).
int print_effective(const char* path) {
  const auto config = load_config(path);
  if (!config) {
    std::fprintf(stderr, "tclf-config-doc: %s\n", config.error().text.data());
    return 1;
  }
  const char* section = "";
  char value[128];
  for (const ConfigKey& row : config_schema()) {
    if (row.type == KeyType::waypoints || row.type == KeyType::certificate) continue;
    if (std::strcmp(section, row.section) != 0) {
      section = row.section;
      std::printf("%s[%s]\n", section == config_schema().front().section ? "" : "\n", section);
    }
    format_value(row, *config, value, sizeof value);
    const bool quoted =
        row.type == KeyType::choice || row.type == KeyType::text || row.type == KeyType::name;
    std::printf(quoted ? "%s = \"%s\"\n" : "%s = %s\n", row.key, value);
  }
  return 0;
}

// The fingerprint of FILE's validated config (config_fingerprint.hpp), as the controller sends
// it in FirmwareVersion.config_hash and in full.
int print_fingerprint(const char* path) {
  const auto config = load_config(path);
  if (!config) {
    std::fprintf(stderr, "tclf-config-doc: %s\n", config.error().text.data());
    return 1;
  }
  const std::uint64_t fingerprint = config_fingerprint(*config);
  std::printf("config_hash=0x%08" PRIx32 " fingerprint=0x%016" PRIx64 "\n",
              fold_fingerprint(fingerprint), fingerprint);
  return 0;
}

int print_markdown() {
  const FirmwareConfig defaults{};
  std::printf("| Key | Type | Unit | Range | Default | W input | Meaning |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const ConfigKey& row : config_schema()) {
    std::printf("| `%s.%s` | %s | %s | ", row.section, row.key, to_string(row.type),
                row.unit[0] != '\0' ? row.unit : "–");
    print_range(row);
    std::printf(" | ");
    print_default(row, defaults);
    std::printf(" | %s | ", row.region_input ? "yes" : "");
    for (const char* c = row.doc; *c != '\0'; ++c) {
      if (*c == '|') std::putchar('\\');  // a literal | inside a Markdown table cell
      std::putchar(*c);
    }
    std::printf(" |\n");
  }
  return 0;
}

constexpr const char* kUsage =
    "usage: tclf-config-doc --markdown | --effective FILE | --fingerprint FILE\n"
    "Prints what the configuration schema (firmware/config/src/config_schema.cpp) says.\n"
    "\n"
    "  -m, --markdown          the configuration reference of docs/configuration.md\n"
    "  -e, --effective FILE    FILE validated, every key with the value the firmware runs with\n"
    "                          (defaults filled in), as TOML\n"
    "  -f, --fingerprint FILE  the fingerprint of FILE's validated config, as FirmwareVersion\n"
    "                          carries it (config_hash) and in full\n"
    "  -h, --help              this text\n"
    "  -V, --version           print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "printed"},
    {1, "FILE is refused (the message names the key, the value and the allowed range)"},
    {tclf::cli::kUsageStatus, "usage error"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-config-doc", kUsage, kExitStatuses};

int usage_error(const std::string& why) { return tclf::cli::usage_error(kProgram, why); }

}  // namespace

int main(int argc, char** argv) {
  static const option kOptions[] = {{"markdown", no_argument, nullptr, 'm'},
                                    {"effective", required_argument, nullptr, 'e'},
                                    {"fingerprint", required_argument, nullptr, 'f'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  int mode = 0;
  const char* path = nullptr;
  for (int opt; (opt = getopt_long(argc, argv, ":me:f:hV", kOptions, nullptr)) != -1;) {
    if (opt != 'm' && opt != 'e' && opt != 'f')
      return tclf::cli::common_option(opt, kProgram, argv, 0);
    if (mode != 0) return usage_error("give one of --markdown, --effective, --fingerprint");
    mode = opt;
    path = optarg;
  }
  if (optind < argc) return usage_error(std::string("unexpected argument ") + argv[optind]);
  switch (mode) {
    case 'm':
      return print_markdown();
    case 'e':
      return print_effective(path);
    case 'f':
      return print_fingerprint(path);
    default:
      return usage_error("give one of --markdown, --effective, --fingerprint");
  }
}
