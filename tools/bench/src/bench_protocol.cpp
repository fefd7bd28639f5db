// Protocol cost per control step: encode a DriveCommand, decode it, run the E2E check.
#include <benchmark/benchmark.h>

#include <cstdint>

#include "tclf/protocol/protocol.hpp"

namespace {

void BM_protocol_drive_command_roundtrip_e2e(benchmark::State& state) {
  tclf::protocol::E2EChecker checker{};
  std::uint8_t counter = 0;
  std::int64_t now_ns = 0;
  double wheel = 0.0;
  for (auto _ : state) {
    tclf::protocol::DriveCommand cmd{wheel, -wheel, true};
    const auto frame = tclf::protocol::encode(cmd, counter);
    const auto decoded = tclf::protocol::decode_drive_command(frame);
    if (decoded) {
      benchmark::DoNotOptimize(checker.check(decoded->alive_counter, now_ns));
    }
    counter = static_cast<std::uint8_t>((counter + 1) % 15);
    now_ns += 10'000'000;
    wheel = wheel > 10.0 ? -10.0 : wheel + 0.37;  // vary the payload
  }
}
BENCHMARK(BM_protocol_drive_command_roundtrip_e2e);

}  // namespace
