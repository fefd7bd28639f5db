#include "tclf/firmware/localization/localization_config.hpp"

namespace tclf::firmware {

static_assert(OdometryHistory::kCapacity == static_cast<std::size_t>(kLocalizationHistoryCycles),
              "config validates localization.max_age_ms against the history's capacity");

LocalizationParams localization_params(const LocalizationConfig& c, std::int32_t loop_period_ms) {
  LocalizationParams p;
  p.max_age_s = static_cast<double>(c.max_age_ms) * 1e-3;
  p.max_position_std_m = c.max_position_std_m;
  p.max_heading_std_rad = c.max_heading_std_rad;
  p.max_jump_m = c.max_jump_m;
  p.max_jump_rad = c.max_jump_rad;
  p.blend_s = static_cast<double>(c.blend_ms) * 1e-3;
  p.refusals_to_report = static_cast<std::uint32_t>(c.refusals_in_row);
  p.future_tolerance_s = static_cast<double>(loop_period_ms) * 1e-3;
  return p;
}

}  // namespace tclf::firmware
