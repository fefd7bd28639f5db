#pragma once
// [localization] of the config as the corrector's parameters (the loop's and the localizer
// front end's: the same gates on both sides of the channel).
#include <cstdint>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/localization/pose_corrector.hpp"

namespace tclf::firmware {

// future_tolerance_s is one loop period: a correction published between a cycle's clock read and
// its read of the channel, or stamped through the CLOCK_REALTIME → loop clock offset, is not
// from the future.
LocalizationParams localization_params(const LocalizationConfig& config,
                                       std::int32_t loop_period_ms);

}  // namespace tclf::firmware
