#pragma once
// A config that passed validate(): every key inside its schema row, the cross-key rules, the
// drive profile's rules and the drives' ID plan, and Assumption 2 on the trajectory and U it built
// to check it (kept here, so nothing is built twice). Only validate() makes one; build()
// (plant.hpp) and ControlLoop::create take it, and do not validate again. Start-up only.
#include <cstdint>
#include <expected>
#include <type_traits>

#include "tclf/core/error.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"

namespace tclf::firmware {

class ValidatedConfig;

// The whole validation, once: validate_config's rules (check_config_rules of build.hpp), then
// the configured drive profile's [drive] rules and the ID plan (drive/profiles.hpp
// validate_profile, check_id_plan). The error is the first rule the config breaks.
std::expected<ValidatedConfig, tclf::Error> validate(const FirmwareConfig& config);

// How many times validate() has run in this process (the tests check that a start-up validates
// once).
std::uint64_t validations_run();

class ValidatedConfig {
 public:
  [[nodiscard]] const FirmwareConfig& config() const { return config_; }
  // What validate() built to check Assumption 2: the trajectory and U of the config.
  [[nodiscard]] const TrajectoryVariant& trajectory() const { return trajectory_; }
  [[nodiscard]] const ConstraintVariant& constraint() const { return constraint_; }

 private:
  friend std::expected<ValidatedConfig, tclf::Error> validate(const FirmwareConfig& config);
  ValidatedConfig(const FirmwareConfig& config, const ConfigObjects& built)
      : config_(config), trajectory_(built.trajectory), constraint_(built.constraint) {}

  FirmwareConfig config_;
  TrajectoryVariant trajectory_;
  ConstraintVariant constraint_;
};

static_assert(!std::is_constructible_v<ValidatedConfig, FirmwareConfig>,
              "a ValidatedConfig comes from validate() only");
static_assert(!std::is_default_constructible_v<ValidatedConfig>);

}  // namespace tclf::firmware
