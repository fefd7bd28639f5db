#include "sil_localization.hpp"

#include "tclf/firmware/localization/localization_config.hpp"

namespace tclf::sil {

SilLocalization::SilLocalization(const robot_sim::SimConfig& sim,
                                 const firmware::FirmwareConfig& config,
                                 firmware::ControlLoop& loop, bool on)
    : localizer_(sim.localizer) {
  if (on && loop.correction_channel() != nullptr) {
    service_.emplace(firmware::localization_params(config.localization, config.loop.period_ms),
                     *loop.correction_channel());
  }
}

void SilLocalization::step(std::int64_t now_ns, const robot_sim::Pose2& truth) {
  if (!active()) return;
  localizer_.observe(now_ns, truth);
  robot_sim::LocalizerFix fix;
  while (localizer_.deliver(now_ns, fix)) {
    firmware::PoseCorrection c;
    c.stamp_ns = fix.stamp_ns;
    c.map_pose = {fix.pose.x_m, fix.pose.y_m, fix.pose.theta_rad};
    const double var_pos = fix.position_std_m * fix.position_std_m;
    c.covariance = {var_pos, 0.0, 0.0, var_pos, 0.0, fix.heading_std_rad * fix.heading_std_rad};
    c.sequence = fix.sequence;
    (void)service_->submit(c);
    ++submitted_;
  }
}

}  // namespace tclf::sil
