#include "tclf/cli.hpp"

#include <getopt.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "tclf/version.hpp"

namespace tclf::cli {

namespace {

// The synopsis: the leading "usage: " line and the lines indented under it.
std::string_view synopsis(std::string_view usage) {
  std::size_t end = 0;
  while (end < usage.size()) {
    const std::string_view rest = usage.substr(end);
    if (!rest.starts_with(end == 0 ? "usage: " : "       ")) break;
    const std::size_t newline = rest.find('\n');
    end += newline == std::string_view::npos ? rest.size() : newline + 1;
  }
  return usage.substr(0, end);
}

// The option getopt_long refused, as the user wrote it: "--no-such", or "-x" from a cluster.
std::string refused_option(char* const* argv) {
  const char* word = argv[optind - 1];
  if (optopt != 0 && std::strncmp(word, "--", 2) != 0)
    return std::string("-") + static_cast<char>(optopt);
  return word;
}

}  // namespace

std::string given_option(char* const* argv) {
  // A value given as the next word: optarg is that word, and the option the one before it.
  const bool separate = optarg != nullptr && optind >= 2 && optarg == argv[optind - 1];
  const std::string_view word = argv[optind - (separate ? 2 : 1)];
  return std::string(word.substr(0, word.starts_with("--") ? word.find('=') : word.size()));
}

void print_help(std::FILE* out, const Program& program) {
  std::fputs(program.usage, out);
  std::fputs("\nExit status:\n", out);
  for (const ExitStatus& row : program.exit_statuses) {
    std::fprintf(out, "  %d  %s\n", row.code, row.meaning);
  }
}

int usage_error(const Program& program, const std::string& why) {
  const std::string_view lines = synopsis(program.usage);
  std::fprintf(stderr, "%s: %s\n%.*sTry '%s --help' for more information.\n", program.name,
               why.c_str(), static_cast<int>(lines.size()), lines.data(), program.name);
  return kUsageStatus;
}

int common_option(int opt, const Program& program, char* const* argv, int done_status) {
  switch (opt) {
    case 'h':
      print_help(stdout, program);
      return done_status;
    case 'V':
      tclf::version::print_version(stdout, program.name);
      return done_status;
    case ':':
      return usage_error(program, std::string(argv[optind - 1]) + " needs a value");
    default:
      return usage_error(program, "unknown option " + refused_option(argv));
  }
}

bool parse_number(const char* text, double& out, double lo, double hi) {
  char* end = nullptr;
  out = std::strtod(text, &end);
  return end != text && *end == '\0' && std::isfinite(out) && out >= lo && out <= hi;
}

}  // namespace tclf::cli
