#pragma once
// The configuration schema: one row per TOML key, with its type, unit, allowed range, whether W's
// certificate covers it and a one-line doc. The parser, validate_config, the region certificate
// and the configuration reference of docs/ (tclf-config-doc) all read this table; defaults are
// FirmwareConfig's member initializers, read through each row's field.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "tclf/firmware/config.hpp"

namespace tclf::firmware {

enum class KeyType : std::uint8_t {
  number,       // finite double in [min, max]
  integer,      // integer in [min, max]
  choice,       // one of choices (stored as the enum's index)
  text,         // 1 .. 15 characters (CAN interface name)
  triple,       // [a, b, c], each in [min, max]
  waypoints,    // 2 .. kMaxWaypoints [t_s, x_m, y_m], each in [min, max]
  certificate,  // inline table written by tools/estimate-region
  name,         // a ROS 2 name of min .. max (≤ 63) characters (ros2_names.hpp checks its form)
};

const char* to_string(KeyType type);

struct ConfigKey {
  const char* section;
  const char* key;
  KeyType type;
  const char* unit;  // "" when dimensionless
  double min;
  double max;
  bool region_input;  // part of W's certificate: tools/estimate-region reads it
  const char* doc;
  std::span<const char* const> choices{};
  // Where the value lives (the one matching type; null for waypoints and certificate, whose
  // fields are fixed).
  double* (*number_at)(FirmwareConfig&) = nullptr;
  std::int32_t* (*integer_at)(FirmwareConfig&) = nullptr;
  std::uint8_t* (*choice_at)(FirmwareConfig&) = nullptr;
  std::array<char, 16>* (*text_at)(FirmwareConfig&) = nullptr;
  std::array<double, 3>* (*triple_at)(FirmwareConfig&) = nullptr;
  Ros2Name* (*name_at)(FirmwareConfig&) = nullptr;

  [[nodiscard]] double number_in(const FirmwareConfig& c) const {
    return *number_at(const_cast<FirmwareConfig&>(c));  // read only
  }
  [[nodiscard]] std::int32_t integer_in(const FirmwareConfig& c) const {
    return *integer_at(const_cast<FirmwareConfig&>(c));
  }
  [[nodiscard]] std::uint8_t choice_in(const FirmwareConfig& c) const {
    return *choice_at(const_cast<FirmwareConfig&>(c));
  }
};

// The whole table, in section order, and the sections it names (plus "sim", which belongs to the
// simulator, and "sil", the SIL's scripted requests).
std::span<const ConfigKey> config_schema();
std::span<const char* const> config_sections();
const ConfigKey* find_config_key(std::string_view section, std::string_view key);

// False for the keys a chair's file is expected to state (its geometry, limits, wiring and bus:
// no default can know them) for the config's drive profile; tclf-controller warns at start
// about each one left to its default.
bool usually_defaulted(const ConfigKey& row, const FirmwareConfig& config);
// The tables and keys a deployment config must have (ConfigUse::deployment).
inline constexpr std::array<const char*, 3> kRequiredSections = {"chair", "limits", "drive"};
inline constexpr std::array<std::array<const char*, 2>, 1> kRequiredKeys = {{{"can", "interface"}}};

// Renders a row's value in c into out (canonical: %.17g for numbers, names for choices);
// returns the length written (truncated at size - 1).
std::size_t format_value(const ConfigKey& row, const FirmwareConfig& c, char* out,
                         std::size_t size);

}  // namespace tclf::firmware
