#pragma once
// [localization] of the config as the corrector's parameters (the loop's and the localizer
// front end's: the same gates on both sides of the channel).
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/localization/pose_corrector.hpp"

namespace tclf::firmware {

LocalizationParams localization_params(const LocalizationConfig& config);

}  // namespace tclf::firmware
