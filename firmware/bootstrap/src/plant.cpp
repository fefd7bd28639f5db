#include "tclf/firmware/plant.hpp"

#include <span>

#include "tclf/protocol/messages.hpp"

namespace tclf::firmware {

std::expected<ControllerVariant, Error> make_controller(const FirmwareConfig& config,
                                                        const ConstraintVariant& constraint) {
  const Tclf tclf(tclf_params_of(config.controller));
  // c_gain and the solver's iteration budget ([controller] solver_max_iterations).
  const ProposedParams params = proposed_params_of(config.controller);
  switch (config.controller.type) {
    case ControllerType::proposed:
      return std::visit(
          [&](const auto& c) {
            return ControllerVariant{Proposed<std::decay_t<decltype(c)>>(tclf, c, params)};
          },
          constraint);
    case ControllerType::scaled_sontag:
      return std::visit(
          [&](const auto& c) {
            return ControllerVariant{Scaled<std::decay_t<decltype(c)>>(tclf, c)};
          },
          constraint);
    case ControllerType::norm_constrained:
      if (const auto* ball = std::get_if<BallU>(&constraint); ball != nullptr) {
        return ControllerVariant{NormConstrainedController<Tclf>(tclf, ball->beta, params)};
      }
      return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                         "controller.type = \"norm_constrained\" needs "
                                         "constraint.model = \"ball\""));
  }
  return std::unexpected(Error::make(ErrorCode::invalid_argument, "unknown controller.type"));
}

std::expected<Plant, tclf::Error> build(const ValidatedConfig& validated) {
  auto controller = make_controller(validated.config(), validated.constraint());
  if (!controller) return std::unexpected(controller.error());
  auto drive = drive::make_drive_profile(validated.config());
  if (!drive) return std::unexpected(drive.error());
  return Plant(validated, *controller, std::move(*drive));
}

std::expected<BusPlan, tclf::Error> bus_plan(const Plant& plant) {
  BusPlan plan;
  std::array<std::uint32_t, kMaxBusFilters - 1> ids{};  // one filter is SupervisorCommand's
  auto count = drive::receive_ids(plant.drive(), ids);
  if (!count) return std::unexpected(count.error());
  for (std::size_t i = 0; i < *count; ++i)
    plan.filters[plan.filter_count++] = {ids[i], 0x7FF, false};
  const auto can_id = [](protocol::MessageKind kind) {
    return protocol::message_info(kind).can_id;
  };
  plan.filters[plan.filter_count++] = {can_id(protocol::MessageKind::supervisor_command), 0x7FF,
                                       false};
  // The native DriveCommand goes out every cycle: only the newest one matters.
  if (std::holds_alternative<drive::TclfProfile>(plant.drive())) {
    plan.cyclic_ids[plan.cyclic_id_count++] = can_id(protocol::MessageKind::drive_command);
  }
  return plan;
}

}  // namespace tclf::firmware
