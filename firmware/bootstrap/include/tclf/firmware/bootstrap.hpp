#pragma once
// The one start-up path of every program that runs a firmware config: tclf-controller, tclf-sil,
// tclf-robot-sim, the benches and tclf-estimate-region. Its stages, in order:
//   read       the file; every key against its schema row (all errors at once, with positions);
//              the command line's --can and --drive-profile applied
//   validated  validate(), once: the cross-key rules, the ID plan, Assumption 2 (a ValidatedConfig)
//   certified  the certificate of W matches the config (certificate.hpp), as the chair requires
//   built      build(): trajectory, U, controller and drive profile, and the bus's filters
// A program stops after the stage it needs (the robot sim and estimate-region after validated);
// ControlLoop::create takes the ValidatedConfig and the Plant. Start-up only: allocates.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/plant.hpp"
#include "tclf/firmware/validated_config.hpp"

namespace tclf::firmware {

enum class StartupStage : std::uint8_t { read, validated, certified, built };

struct StartupRequest {
  const char* config_path = nullptr;
  // deployment: the chair's file must state the keys no default can know (config.hpp ConfigUse).
  ConfigUse use = ConfigUse::deployment;
  const char* can_interface = nullptr;         // --can: overrides [can] interface
  const char* drive_profile = nullptr;         // --drive-profile: overrides [drive] profile
  StartupStage through = StartupStage::built;  // the last stage to run
};

struct Startup {
  std::string text;                       // the file as read ([sim] is the simulator's)
  std::optional<ValidatedConfig> config;  // from validated on
  std::optional<Plant> plant;             // built
  BusPlan bus{};                          // built
  // Why it stopped, each problem of the stage that failed: "SOURCE[:LINE:COLUMN]: message"
  // (read), "SOURCE: message" (validated), the certificate's message (certified), or build's.
  // Empty: every stage asked for passed.
  std::vector<std::string> errors;
  StartupStage failed_at = StartupStage::read;  // meaningful when errors is not empty
  // What a person should hear that does not stop the start: keys the file left to a default
  // that it should state, W unknown (region = "uncertified").
  std::vector<std::string> warnings;

  [[nodiscard]] bool ok() const { return errors.empty(); }
  // The errors as one line: the first (a certificate's as "refusing to start: ..."), and how
  // many more there are; error() is the same as an Error (cut at its 255 characters).
  [[nodiscard]] std::string message() const;
  [[nodiscard]] tclf::Error error() const;
};

Startup bootstrap(const StartupRequest& request);

}  // namespace tclf::firmware
