// tclf::cli (firmware/version/include/tclf/cli.hpp): what an exit-status table must hold, and the
// "Exit status:" section --help prints from it, in the form tests/cli/exit_status_table.sh reads
// for docs/deploy.md. Each program's own --help, -h, --version and bad option:
// check_program_cli.sh.
#include <getopt.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "tclf/cli.hpp"

namespace tclf::cli {
namespace {

constexpr ExitStatus kGoodTable[] = {{0, "done"}, {1, "failed"}, {kUsageStatus, "usage error"}};
static_assert(valid_exit_table(kGoodTable));

TEST(ExitStatusTable, RefusesATableAPersonCannotRelyOn) {
  constexpr ExitStatus kNoSuccess[] = {{1, "failed"}, {kUsageStatus, "usage error"}};
  constexpr ExitStatus kNoUsage[] = {{0, "done"}, {1, "failed"}};
  constexpr ExitStatus kUnordered[] = {{0, "done"}, {kUsageStatus, "usage error"}, {1, "failed"}};
  constexpr ExitStatus kTwice[] = {{0, "done"}, {kUsageStatus, "usage"}, {kUsageStatus, "bad"}};
  constexpr ExitStatus kNoMeaning[] = {{0, "done"}, {1, ""}, {kUsageStatus, "usage error"}};
  constexpr ExitStatus kShellReserved[] = {{0, "done"}, {kUsageStatus, "usage"}, {126, "no"}};
  EXPECT_FALSE(valid_exit_table(kNoSuccess));
  EXPECT_FALSE(valid_exit_table(kNoUsage));
  EXPECT_FALSE(valid_exit_table(kUnordered));
  EXPECT_FALSE(valid_exit_table(kTwice));
  EXPECT_FALSE(valid_exit_table(kNoMeaning));
  EXPECT_FALSE(valid_exit_table(kShellReserved));
  EXPECT_TRUE(valid_exit_table(kGoodTable));
}

std::string help_text(const Program& program) {
  std::FILE* file = std::tmpfile();
  EXPECT_NE(file, nullptr);
  if (file == nullptr) return {};
  print_help(file, program);
  std::rewind(file);
  std::string text;
  for (int c; (c = std::fgetc(file)) != EOF;) text.push_back(static_cast<char>(c));
  std::fclose(file);
  return text;
}

TEST(ProgramHelp, EndsWithTheTableAsExitStatusLines) {
  const Program program{"tclf-example",
                        "usage: tclf-example --out FILE\n"
                        "       tclf-example --check FILE\n"
                        "Does one thing.\n"
                        "\n"
                        "  -o, --out FILE  where\n",
                        kGoodTable};
  EXPECT_EQ(help_text(program),
            "usage: tclf-example --out FILE\n"
            "       tclf-example --check FILE\n"
            "Does one thing.\n"
            "\n"
            "  -o, --out FILE  where\n"
            "\n"
            "Exit status:\n"
            "  0  done\n"
            "  1  failed\n"
            "  2  usage error\n");
}

// What given_option names after getopt_long returned the option with a value, as typed.
std::string option_of(std::vector<std::string> words) {
  static const option kLong[] = {{"samples", required_argument, nullptr, 's'},
                                 {nullptr, 0, nullptr, 0}};
  words.insert(words.begin(), "tclf-example");
  std::vector<char*> argv;
  for (std::string& word : words) argv.push_back(word.data());
  argv.push_back(nullptr);
  optind = 0;  // glibc: start over
  opterr = 0;
  const int opt = getopt_long(static_cast<int>(words.size()), argv.data(), ":j:", kLong, nullptr);
  EXPECT_TRUE(opt == 's' || opt == 'j') << opt;
  return given_option(argv.data());
}

TEST(GivenOption, IsTheOptionAsTypedWithoutItsValue) {
  EXPECT_EQ(option_of({"--samples", "x"}), "--samples");
  EXPECT_EQ(option_of({"--samples=x"}), "--samples");
  EXPECT_EQ(option_of({"--sam", "x"}), "--sam");
  EXPECT_EQ(option_of({"-j", "x"}), "-j");
  EXPECT_EQ(option_of({"-jx"}), "-jx");
}

// One reader for every program's numeric options: a typo or a NaN is a usage error, never 0.
TEST(ParseNumber, TakesTheWholeTextFiniteAndInRange) {
  double v = 0.0;
  EXPECT_TRUE(parse_number("1.5", v));
  EXPECT_EQ(v, 1.5);
  EXPECT_TRUE(parse_number("-2e-3", v, -1.0, 1.0));
  for (const char* bad : {"", "1.5x", "x", "nan", "inf", "-inf", "1e999"}) {
    EXPECT_FALSE(parse_number(bad, v)) << bad;
  }
  EXPECT_FALSE(parse_number("0.05", v, 0.1, 600.0));
  EXPECT_FALSE(parse_number("601", v, 0.1, 600.0));
  EXPECT_TRUE(parse_number("600", v, 0.1, 600.0));
}

}  // namespace
}  // namespace tclf::cli
