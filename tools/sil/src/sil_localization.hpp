#pragma once
// The SIL's localizer: the simulated one of [sim] (ground truth + noise, at its rate and
// latency) feeding the loop's CorrectionChannel through a CorrectionService, as a localizer's
// front end does from its own thread (here lock-step, between cycles). And what the run measured
// of it for the summary.
#include <cstdint>
#include <optional>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/robot_sim/sim_config.hpp"
#include "tclf/robot_sim/sim_localizer.hpp"

namespace tclf::sil {

class SilLocalization {
 public:
  // on = false (tclf-sil --no-localizer): the localizer stays silent whatever [sim] says.
  SilLocalization(const robot_sim::SimConfig& sim, const firmware::FirmwareConfig& config,
                  firmware::ControlLoop& loop, bool on);

  // After the drive's poll (truth is the pose at now_ns), before the loop's cycle.
  void step(std::int64_t now_ns, const robot_sim::Pose2& truth);

  [[nodiscard]] bool active() const { return service_.has_value() && localizer_.enabled(); }
  [[nodiscard]] std::uint64_t submitted() const { return submitted_; }

 private:
  robot_sim::SimLocalizer localizer_;
  std::optional<firmware::CorrectionService> service_;  // none: [localization] off, or not on
  std::uint64_t submitted_ = 0;
};

}  // namespace tclf::sil
