// tclf-ros2-doc --markdown: the topic table of docs/ros2.md, printed from the transport's endpoint
// table (endpoints.hpp) and the [ros2] defaults, so the document cannot drift from the code.
#include <getopt.h>

#include <cstdio>
#include <string>

#include "tclf/cli.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/ros2/endpoints.hpp"

namespace {

using namespace tclf::ros2;

int print_markdown() {
  const tclf::firmware::Ros2Config defaults;
  std::printf(
      "| direction | topic (`[ros2]` key: default) | DDS topic | type | QoS | frame | units "
      "| QoS from |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (const EndpointInfo& info : kEndpoints) {
    tclf::firmware::Ros2Topic dds{};
    if (!endpoint_dds_topic(defaults, info.endpoint, dds)) return 1;
    std::array<char, kTypeNameCapacity> type{};
    if (!dds_type_name(info.ros_type, type)) return 1;
    std::printf("| %s | `%s`: `%s` | `%s` | `%s` (`%s`) | %s, %s, keep last %d | %s | %s | %s |\n",
                info.writer ? "out" : "in", info.topic_key,
                endpoint_topic(defaults, info.endpoint).data(), dds.data(), info.ros_type,
                type.data(), to_string(info.qos.reliability), to_string(info.qos.durability),
                info.qos.depth, info.frame, info.units, info.qos_source);
  }
  return 0;
}

constexpr const char* kUsage =
    "usage: tclf-ros2-doc --markdown\n"
    "Prints the topic table of docs/ros2.md from the transport's endpoint table\n"
    "(firmware/ros2/include/tclf/ros2/endpoints.hpp) and the [ros2] defaults.\n"
    "\n"
    "  -m, --markdown  the topic table of docs/ros2.md\n"
    "  -h, --help      this text\n"
    "  -V, --version   print the version and exit\n";

constexpr tclf::cli::ExitStatus kExitStatuses[] = {
    {0, "printed"},
    {1, "a default topic or type name does not fit (endpoints.hpp)"},
    {tclf::cli::kUsageStatus, "usage error"},
};
static_assert(tclf::cli::valid_exit_table(kExitStatuses));
constexpr tclf::cli::Program kProgram{"tclf-ros2-doc", kUsage, kExitStatuses};

}  // namespace

int main(int argc, char** argv) {
  static const option kOptions[] = {{"markdown", no_argument, nullptr, 'm'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  bool markdown = false;
  for (int opt; (opt = getopt_long(argc, argv, ":mhV", kOptions, nullptr)) != -1;) {
    if (opt != 'm') return tclf::cli::common_option(opt, kProgram, argv, 0);
    markdown = true;
  }
  if (optind < argc) {
    return tclf::cli::usage_error(kProgram, std::string("unexpected argument ") + argv[optind]);
  }
  if (!markdown) return tclf::cli::usage_error(kProgram, "give --markdown");
  return print_markdown();
}
