#include "tclf/ros2/controller_node.hpp"

#include <cinttypes>
#include <utility>

#include "tclf/firmware/localization/localization_config.hpp"
#include "tclf/hal/clock.hpp"

namespace tclf::ros2 {

namespace {

std::optional<firmware::CorrectionService> make_corrections(const firmware::FirmwareConfig& config,
                                                            firmware::ControlLoop& loop) {
  firmware::CorrectionChannel* channel = loop.correction_channel();
  if (channel == nullptr) return std::nullopt;  // [localization] mode = "off"
  return firmware::CorrectionService(
      firmware::localization_params(config.localization, config.loop.period_ms), *channel);
}

}  // namespace

ControllerNode::ControllerNode(const firmware::FirmwareConfig& config, firmware::ControlLoop& loop,
                               firmware::ReferenceService service, const hal::Clock& clock)
    : config_(config),
      loop_(&loop),
      clock_(clock),
      service_(std::move(service)),
      corrections_(make_corrections(config, loop)),
      front_end_(service_, corrections_ ? &*corrections_ : nullptr, outbox_, odometry_, clock_,
                 hal::ms_to_ns(config.localization.max_age_ms)) {}

ControllerNode::~ControllerNode() { stop(); }

std::expected<std::unique_ptr<ControllerNode>, Error> ControllerNode::create(
    const firmware::FirmwareConfig& config, firmware::ControlLoop& loop, hal::Clock& clock) {
  auto service = firmware::ReferenceService::create(config, loop.reference_channel());
  if (!service) {
    return std::unexpected(
        Error::make(service.error().code, "ros2: %s", service.error().text.data()));
  }
  std::unique_ptr<ControllerNode> node(
      new ControllerNode(config, loop, std::move(*service), clock));
  auto participant = Ros2Participant::create(config.ros2, node->front_end_, node->outbox_);
  if (!participant) return std::unexpected(participant.error());
  node->participant_ = std::move(*participant);
  return node;
}

std::expected<void, Error> ControllerNode::start() { return participant_->start(); }

void ControllerNode::stop() {
  if (participant_) participant_->stop();
}

firmware::CycleObserver* ControllerNode::observer(firmware::CycleObserver* next) {
  feed_.emplace(config_, *loop_, outbox_, odometry_, clock_, next);
  return &*feed_;
}

void ControllerNode::print_stats(std::FILE* out) const {
  const Ros2Stats s = participant_->stats();
  const FrontEndStats f = front_end_.stats();
  std::fprintf(out,
               "ros2: domain %d; paths received %" PRIu64 " timed, %" PRIu64
               " untimed; accepted %" PRIu64 ", refused %" PRIu64 " by the firmware\n",
               config_.ros2.domain_id, s.timed_path.received, s.untimed_path.received,
               f.paths_accepted, f.paths_refused);
  std::fprintf(out,
               "ros2: corrections received %" PRIu64 ", handed to the loop %" PRIu64
               ", refused %" PRIu64 " (too old %" PRIu64 ", localization off %" PRIu64 ")\n",
               s.correction.received, f.corrections_submitted, f.corrections_refused,
               f.corrections_too_old, f.corrections_localization_off);
  std::fprintf(out,
               "ros2: published odom %" PRIu64 ", tf %" PRIu64 ", diagnostics %" PRIu64
               ", results %" PRIu64 " (results dropped %" PRIu64 ")\n",
               s.odom.published, s.tf.published, s.diagnostics.published, s.results.published,
               s.results_dropped);
  const auto dropped_by_dds = [](const InputStats& in) {
    return in.dds_malformed + in.dds_oversize + in.dds_lost + in.dds_rejected;
  };
  std::fprintf(
      out,
      "ros2: samples Cyclone DDS dropped (malformed, oversize, lost, rejected): paths %" PRIu64
      ", corrections %" PRIu64 "; readers of odom at exit %" PRIu64 "\n",
      dropped_by_dds(s.timed_path) + dropped_by_dds(s.untimed_path), dropped_by_dds(s.correction),
      s.matched_readers);
}

}  // namespace tclf::ros2
