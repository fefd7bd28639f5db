#include <atomic>

#include "tclf/firmware/drive/profiles.hpp"
#include "tclf/firmware/validated_config.hpp"

namespace tclf::firmware {

namespace {
std::atomic<std::uint64_t> validation_count{0};
}  // namespace

std::expected<ValidatedConfig, tclf::Error> validate(const FirmwareConfig& config) {
  validation_count.fetch_add(1, std::memory_order_relaxed);
  auto built = check_config_rules(config);
  if (!built) return std::unexpected(built.error());
  if (auto drive = drive::validate_profile(config); !drive) return std::unexpected(drive.error());
  if (auto plan = drive::check_id_plan(config); !plan) return std::unexpected(plan.error());
  return ValidatedConfig(config, *built);
}

std::uint64_t validations_run() { return validation_count.load(std::memory_order_relaxed); }

}  // namespace tclf::firmware
