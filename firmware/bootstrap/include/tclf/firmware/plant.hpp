#pragma once
// The plant a validated config describes: the trajectory, the input constraint U, the controller
// over U and the drive profile, as std::variants (no RTTI, no heap), and the bus's acceptance
// filters for them. build() makes it from what validate() already built; ControlLoop::create
// takes it. Start-up only.
#include <array>
#include <cstddef>
#include <cstdint>
#include <expected>
#include <variant>

#include "tclf/core/controllers/norm_constrained.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/controllers/scaled_sontag.hpp"
#include "tclf/core/error.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/drive/profiles.hpp"
#include "tclf/firmware/validated_config.hpp"
#include "tclf/hal/can_bus.hpp"

namespace tclf::firmware {

using Tclf = UnicycleTclf;
template <class C>
using Proposed = ProposedController<Tclf, C>;
template <class C>
using Scaled = ScaledSontagController<Tclf, C>;

// Every configured constraint × controller combination, chosen at start-up (no RTTI, no heap).
using ControllerVariant =
    std::variant<std::monostate, Proposed<BallU>, Proposed<EllipseU>, Proposed<AsymmetricU>,
                 Proposed<WheelSpeedU>, Proposed<WheelchairU>, Scaled<BallU>, Scaled<EllipseU>,
                 Scaled<AsymmetricU>, Scaled<WheelSpeedU>, Scaled<WheelchairU>,
                 NormConstrainedController<Tclf>>;

// The control law of [controller] over the given U: (62) for proposed, (102)-(103) for
// norm_constrained (the ball only), the scaled Sontag formula for scaled_sontag.
std::expected<ControllerVariant, Error> make_controller(const FirmwareConfig& config,
                                                        const ConstraintVariant& constraint);

class Plant;
std::expected<Plant, tclf::Error> build(const ValidatedConfig& validated);

class Plant {
 public:
  [[nodiscard]] const TrajectoryVariant& trajectory() const { return trajectory_; }
  [[nodiscard]] const ConstraintVariant& constraint() const { return constraint_; }
  [[nodiscard]] const ControllerVariant& controller() const { return controller_; }
  [[nodiscard]] const drive::DriveProfileVariant& drive() const { return drive_; }
  // The loop takes the profile over (it has the profile's state from then on).
  [[nodiscard]] drive::DriveProfileVariant& drive() { return drive_; }

 private:
  friend std::expected<Plant, tclf::Error> build(const ValidatedConfig& validated);
  Plant(const ValidatedConfig& validated, const ControllerVariant& controller,
        drive::DriveProfileVariant drive)
      : trajectory_(validated.trajectory()),
        constraint_(validated.constraint()),
        controller_(controller),
        drive_(std::move(drive)) {}

  TrajectoryVariant trajectory_;
  ConstraintVariant constraint_;
  ControllerVariant controller_;
  drive::DriveProfileVariant drive_;
};

// The bus's acceptance filter table: room for every backend's (SocketCAN takes 16).
inline constexpr std::size_t kMaxBusFilters = 16;

// What the controller's bus should pass and hold: the drive profile's receive IDs and
// SupervisorCommand (everything else is dropped before the loop sees it), and the IDs it sends
// every cycle, which a backend that can holds latest-wins (SocketCanConfig::add_cyclic_id).
struct BusPlan {
  std::array<hal::CanFilter, kMaxBusFilters> filters{};
  std::size_t filter_count = 0;
  std::array<std::uint32_t, 1> cyclic_ids{};
  std::size_t cyclic_id_count = 0;
};

// The plan for the plant's drive profile; an error when its IDs do not fit the table.
std::expected<BusPlan, tclf::Error> bus_plan(const Plant& plant);

}  // namespace tclf::firmware
