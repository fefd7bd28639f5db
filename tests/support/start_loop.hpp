#pragma once
// A ControlLoop from a config built in code, through the start-up stages every program uses
// (tclf/firmware/bootstrap.hpp): validate(), build(), ControlLoop::create. Tests only.
#include <expected>
#include <utility>

#include "tclf/core/error.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/plant.hpp"
#include "tclf/firmware/validated_config.hpp"

namespace tclf::test {

inline std::expected<firmware::ControlLoop, Error> start_loop(
    const firmware::FirmwareConfig& config, hal::CanBus& bus, hal::Clock& clock,
    firmware::TelemetrySink* sink = nullptr) {
  auto validated = firmware::validate(config);
  if (!validated) return std::unexpected(validated.error());
  auto plant = firmware::build(*validated);
  if (!plant) return std::unexpected(plant.error());
  return firmware::ControlLoop::create(*validated, std::move(*plant), bus, clock, sink);
}

}  // namespace tclf::test
