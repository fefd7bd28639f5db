#pragma once
// What every tclf program's command line shares: its help text and exit-status table, the
// usage-error message and exit status, and the getopt_long cases -h/--help, -V/--version, a
// missing value (':') and an unknown option. Start-up code (allocates).
//
// A program's exit statuses are stated once, in its ExitStatus table: --help prints the table as
// its "Exit status:" section, tests/cli/exit_status_table.sh makes docs/deploy.md's table of every
// program from those sections (ctest exit_status_readme_table), and the program returns the
// table's codes.
#include <cstddef>
#include <cstdio>
#include <limits>
#include <span>
#include <string>

namespace tclf::cli {

inline constexpr int kUsageStatus = 2;

// One row of a program's exit-status table.
struct ExitStatus {
  int code;
  const char* meaning;  // one line, a person's words: what happened, or what to check
};

// What every table must hold (static_assert it next to the table): codes ascending and distinct
// in 0..125 (126 and up mean "not run" or "killed by a signal" to a shell), what 0 and
// kUsageStatus mean, and no empty meaning.
constexpr bool valid_exit_table(std::span<const ExitStatus> table) {
  bool has_success = false;
  bool has_usage = false;
  for (std::size_t i = 0; i < table.size(); ++i) {
    const ExitStatus& row = table[i];
    if (row.code < 0 || row.code > 125) return false;
    if (i > 0 && row.code <= table[i - 1].code) return false;
    if (row.meaning == nullptr || row.meaning[0] == '\0') return false;
    has_success = has_success || row.code == 0;
    has_usage = has_usage || row.code == kUsageStatus;
  }
  return has_success && has_usage;
}

// A program's command line as --help shows it.
struct Program {
  const char* name;  // "tclf-sil"
  // "usage: NAME ..." (more synopsis lines indented by 7 spaces), a short description, a blank
  // line, the options; ends in '\n'. Without the exit statuses: print_help adds them.
  const char* usage;
  std::span<const ExitStatus> exit_statuses;
};

// --help: usage, a blank line, "Exit status:" and one "  N  meaning" line per row of the table.
void print_help(std::FILE* out, const Program& program);

// On stderr: "NAME: why", the synopsis (the usage lines) and where the rest is; returns
// kUsageStatus.
int usage_error(const Program& program, const std::string& why);

// The option getopt_long has just returned, as the user wrote it, without its value: "--samples"
// for "--samples 5" and "--samples=5", "-j" for "-j 4", "-j4" for "-j4". For messages such as
// "--samples needs a positive number".
std::string given_option(char* const* argv);

// For the default case of a getopt_long loop whose optstring starts with ':' (or "-:"). -h prints
// the help on stdout and -V the version (with the git hash); both return done_status, what the
// caller returns for "exit 0 now". Anything else is a usage error naming the option.
int common_option(int opt, const Program& program, char* const* argv, int done_status);

// An option's number: the whole text is one (strtod), finite and within [lo, hi]. out holds
// what strtod read either way.
bool parse_number(const char* text, double& out,
                  double lo = -std::numeric_limits<double>::infinity(),
                  double hi = std::numeric_limits<double>::infinity());

}  // namespace tclf::cli
