// tclf-ros2-doc --markdown: the topic table of docs/ros2.md, printed from the transport's endpoint
// table (endpoints.hpp) and the [ros2] defaults, so the document cannot drift from the code.
#include <cstdio>
#include <cstring>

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

}  // namespace

int main(int argc, char** argv) {
  if (argc == 2 && std::strcmp(argv[1], "--markdown") == 0) return print_markdown();
  std::fprintf(
      stderr,
      "usage: tclf-ros2-doc --markdown   the topic table of docs/ros2.md (endpoints.hpp)\n");
  return 2;
}
