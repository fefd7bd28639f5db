#include "tclf/firmware/config.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <optional>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "tclf/core/angle.hpp"
#include "tclf/core/trajectories/validate.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config_schema.hpp"
#include "tclf/firmware/ros2_names.hpp"

namespace tclf::firmware {

namespace {
template <class Enum, std::size_t K>
const char* name_of(Enum value, const std::array<const char*, K>& names) {
  const auto index = static_cast<std::size_t>(value);
  return index < K ? names[index] : "unknown";
}
}  // namespace

const char* to_string(ConstraintModel model) { return name_of(model, kConstraintModelNames); }
const char* to_string(ControllerType type) { return name_of(type, kControllerTypeNames); }
const char* to_string(TrajectoryType type) { return name_of(type, kTrajectoryTypeNames); }
const char* to_string(RegionMode mode) { return name_of(mode, kRegionModeNames); }
const char* to_string(DriveProfileType profile) { return name_of(profile, kDriveProfileNames); }
const char* to_string(EnvelopeMode mode) { return name_of(mode, kEnvelopeModeNames); }
const char* to_string(LocalizationMode mode) { return name_of(mode, kLocalizationModeNames); }

namespace {

using Unexpected = std::unexpected<tclf::Error>;

const char* type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "table";
    case toml::node_type::array:
      return "array";
    case toml::node_type::string:
      return "string";
    case toml::node_type::integer:
      return "integer";
    case toml::node_type::floating_point:
      return "floating-point number";
    case toml::node_type::boolean:
      return "boolean";
    default:
      return "date/time";
  }
}

// The range checks, shared by the parser (before it stores a value) and validate_config.
std::expected<void, Error> check_number(const ConfigKey& row, const char* what, double value) {
  if (!std::isfinite(value) || value < row.min || value > row.max) {
    return Unexpected(Error::make(ErrorCode::invalid_argument, "%s.%s = %g is outside [%g, %g]",
                                  row.section, what, value, row.min, row.max));
  }
  return {};
}

std::expected<void, Error> check_integer(const ConfigKey& row, std::int64_t value) {
  const auto lo = static_cast<long long>(row.min);
  const auto hi = static_cast<long long>(row.max);
  if (value < lo || value > hi) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "%s.%s = %lld is outside [%lld, %lld]", row.section, row.key,
                                  static_cast<long long>(value), lo, hi));
  }
  return {};
}

std::string allowed_choices(const ConfigKey& row) {
  std::string allowed;
  for (const char* name : row.choices) {
    allowed += allowed.empty() ? "\"" : ", \"";
    allowed += name;
    allowed += '"';
  }
  return allowed;
}

template <std::size_t K>
std::expected<void, Error> check_numbers(const ConfigKey& row, const char* what,
                                         const std::array<double, K>& values) {
  for (std::size_t i = 0; i < K; ++i) {
    char item[48];
    std::snprintf(item, sizeof item, "%s[%zu]", what, i);
    if (auto valid = check_number(row, item, values[i]); !valid) return valid;
  }
  return {};
}

std::expected<void, Error> check_row(const ConfigKey& row, const FirmwareConfig& c) {
  switch (row.type) {
    case KeyType::number:
      return check_number(row, row.key, row.number_in(c));
    case KeyType::integer:
      return check_integer(row, row.integer_in(c));
    case KeyType::choice:
      if (row.choice_in(c) >= row.choices.size()) {
        return Unexpected(Error::make(ErrorCode::invalid_argument,
                                      "%s.%s = enumerator %d is not one of %s", row.section,
                                      row.key, row.choice_in(c), allowed_choices(row).c_str()));
      }
      return {};
    case KeyType::text: {
      const auto& text = *row.text_at(const_cast<FirmwareConfig&>(c));
      const std::size_t length = strnlen(text.data(), text.size());
      if (length == 0 || length >= text.size()) {
        return Unexpected(Error::make(ErrorCode::invalid_argument,
                                      "%s.%s must be 1 to %zu characters (IFNAMSIZ)", row.section,
                                      row.key, text.size() - 1));
      }
      return {};
    }
    case KeyType::triple:
      return check_numbers(row, row.key, *row.triple_at(const_cast<FirmwareConfig&>(c)));
    case KeyType::name:
      return check_ros2_name_length(row, *row.name_at(const_cast<FirmwareConfig&>(c)));
    case KeyType::waypoints: {
      const TrajectoryConfig& t = c.trajectory;
      if (t.waypoint_count > kMaxWaypoints) {
        return Unexpected(Error::make(ErrorCode::invalid_argument,
                                      "trajectory.waypoints has %zu points; at most %zu",
                                      t.waypoint_count, kMaxWaypoints));
      }
      for (std::size_t i = 0; i < t.waypoint_count; ++i) {
        char what[32];
        std::snprintf(what, sizeof what, "waypoints[%zu]", i);
        if (auto valid = check_numbers(row, what, t.waypoints[i]); !valid) return valid;
      }
      return {};
    }
    case KeyType::certificate:
      return {};
  }
  return {};
}

// Reads one TOML value into the field of its row, with the row's type and range.
class Reader {
 public:
  using node_type = toml::node;
  explicit Reader(FirmwareConfig& config) : config_(config) {}

  std::expected<void, Error> read(const ConfigKey& row, const toml::node& node) {
    switch (row.type) {
      case KeyType::number: {
        const std::optional<double> value = node.is_number() ? node.value<double>() : std::nullopt;
        if (!value) return wrong_type(row, "a number", node);
        if (auto valid = check_number(row, row.key, *value); !valid) return valid;
        *row.number_at(config_) = *value;
        return {};
      }
      case KeyType::integer: {
        if (!node.is_integer()) return wrong_type(row, "an integer", node);
        const std::int64_t value = node.as_integer()->get();
        if (auto valid = check_integer(row, value); !valid) return valid;
        *row.integer_at(config_) = static_cast<std::int32_t>(value);
        return {};
      }
      case KeyType::choice: {
        const std::optional<std::string_view> text =
            node.is_string() ? node.value<std::string_view>() : std::nullopt;
        for (std::size_t i = 0; text && i < row.choices.size(); ++i) {
          if (*text == row.choices[i]) {
            *row.choice_at(config_) = static_cast<std::uint8_t>(i);
            return {};
          }
        }
        const std::string shown = text ? std::string(*text) : std::string("a ") + type_name(node);
        return Unexpected(Error::make(ErrorCode::invalid_argument,
                                      "%s.%s = \"%s\" is not one of %s", row.section, row.key,
                                      shown.c_str(), allowed_choices(row).c_str()));
      }
      case KeyType::text: {
        if (!node.is_string()) return wrong_type(row, "a string", node);
        const std::string_view text = *node.value<std::string_view>();
        auto& out = *row.text_at(config_);
        if (text.empty() || text.size() >= out.size()) {
          return Unexpected(Error::make(ErrorCode::invalid_argument,
                                        "%s.%s = \"%.*s\" must be 1 to %zu characters (IFNAMSIZ)",
                                        row.section, row.key, static_cast<int>(text.size()),
                                        text.data(), out.size() - 1));
        }
        out.fill('\0');
        std::memcpy(out.data(), text.data(), text.size());
        return {};
      }
      case KeyType::triple:
        return numbers(row, node, row.key, *row.triple_at(config_));
      case KeyType::name:
        if (!node.is_string()) return wrong_type(row, "a string", node);
        return read_ros2_name(row, *node.value<std::string_view>(), *row.name_at(config_));
      case KeyType::waypoints:
        return waypoints(row, node);
      case KeyType::certificate:
        return certificate(row, node);
    }
    return {};
  }

 private:
  static Unexpected wrong_type(const ConfigKey& row, const char* wanted, const toml::node& node) {
    return Unexpected(Error::make(ErrorCode::parse, "%s.%s must be %s (got a %s)", row.section,
                                  row.key, wanted, type_name(node)));
  }

  // A fixed-length array of numbers, each in the row's range.
  template <std::size_t K>
  static std::expected<void, Error> numbers(const ConfigKey& row, const toml::node& node,
                                            const char* what, std::array<double, K>& out) {
    const toml::array* array = node.as_array();
    if (array == nullptr || array->size() != K) {
      return Unexpected(Error::make(ErrorCode::parse, "%s.%s must be an array of %zu numbers",
                                    row.section, what, K));
    }
    std::array<double, K> values{};
    for (std::size_t i = 0; i < K; ++i) {
      const toml::node* item = array->get(i);
      const std::optional<double> value =
          (item != nullptr && item->is_number()) ? item->value<double>() : std::nullopt;
      if (!value) {
        return Unexpected(
            Error::make(ErrorCode::parse, "%s.%s[%zu] must be a number", row.section, what, i));
      }
      values[i] = *value;
    }
    if (auto valid = check_numbers(row, what, values); !valid) return valid;
    out = values;
    return {};
  }

  std::expected<void, Error> waypoints(const ConfigKey& row, const toml::node& node) {
    const toml::array* array = node.as_array();
    if (array == nullptr || array->size() < 2 || array->size() > kMaxWaypoints) {
      return Unexpected(Error::make(ErrorCode::parse,
                                    "trajectory.waypoints must be an array of 2 to %zu "
                                    "[t_s, x_m, y_m] arrays",
                                    kMaxWaypoints));
    }
    TrajectoryConfig& t = config_.trajectory;
    for (std::size_t i = 0; i < array->size(); ++i) {
      char what[32];
      std::snprintf(what, sizeof what, "waypoints[%zu]", i);
      if (auto r = numbers(row, *array->get(i), what, t.waypoints[i]); !r) return r;
    }
    t.waypoint_count = array->size();
    return {};
  }

  // { chair = "0x...", limits = "0x...", ..., options = "--grid 21 ..." }: 16 hex digits each,
  // one per certified section: [safety] certificate has kCertifiedSections, [envelope]
  // certificate kEnvelopeCertifiedSections.
  std::expected<void, Error> certificate(const ConfigKey& row, const node_type& node) {
    if (std::string_view(row.section) == "envelope") {
      EnvelopeCertificate& cert = config_.envelope.certificate;
      return read_certificate(row, node, kEnvelopeCertifiedSections, cert);
    }
    RegionCertificate& cert = config_.safety.certificate;
    return read_certificate(row, node, kCertifiedSections, cert);
  }

  // The certificate's options string (the estimate's settings), NUL-padded.
  static std::expected<void, Error> read_options(const ConfigKey& row, std::string_view text,
                                                 std::array<char, 96>& options) {
    if (text.size() >= options.size()) {
      return Unexpected(Error::make(ErrorCode::invalid_argument,
                                    "%s.certificate.options is longer than %zu characters",
                                    row.section, options.size() - 1));
    }
    options.fill('\0');
    std::memcpy(options.data(), text.data(), text.size());
    return {};
  }

  template <std::size_t K, class Certificate>
  static std::expected<void, Error> read_certificate(const ConfigKey& row, const node_type& node,
                                                     const std::array<const char*, K>& sections,
                                                     Certificate& cert) {
    std::array<std::uint64_t, K>& fingerprints = cert.fingerprint;
    const toml::table* table = node.as_table();
    if (table == nullptr) return wrong_type(row, "an inline table", node);
    std::string names;
    for (const char* name : sections) names += (names.empty() ? "" : ", ") + std::string(name);
    std::array<bool, K> seen{};
    for (const auto& [key, value] : *table) {
      const std::optional<std::string_view> text = value.template value<std::string_view>();
      if (!text) {
        return Unexpected(Error::make(ErrorCode::parse, "%s.certificate.%.*s must be a string",
                                      row.section, static_cast<int>(key.str().size()),
                                      key.str().data()));
      }
      if (key.str() == "options") {
        if (auto copied = read_options(row, *text, cert.options); !copied) return copied;
        continue;
      }
      std::size_t index = K;
      for (std::size_t i = 0; i < K; ++i) {
        if (key.str() == sections[i]) index = i;
      }
      std::uint64_t fingerprint = 0;
      const char* end = text->data() + text->size();
      const bool hex = text->size() == 18 && text->starts_with("0x") &&
                       std::from_chars(text->data() + 2, end, fingerprint, 16).ptr == end;
      if (key.str() == "seal" && hex) {
        cert.seal = fingerprint;
        cert.sealed = true;
        continue;
      }
      if (index == K || !hex) {
        return Unexpected(Error::make(
            ErrorCode::parse,
            "%s.certificate.%.*s = \"%.*s\": the certificate has one \"0x\" + 16 hex digit "
            "fingerprint per section (%s), options and a seal; it is written by "
            "tools/estimate-region --certify",
            row.section, static_cast<int>(key.str().size()), key.str().data(),
            static_cast<int>(text->size()), text->data(), names.c_str()));
      }
      fingerprints[index] = fingerprint;
      seen[index] = true;
    }
    for (std::size_t i = 0; i < K; ++i) {
      if (!seen[i]) {
        return Unexpected(Error::make(ErrorCode::parse,
                                      "%s.certificate has no fingerprint for [%s]; re-certify "
                                      "with tools/estimate-region --certify",
                                      row.section, sections[i]));
      }
    }
    cert.present = true;
    return {};
  }

  FirmwareConfig& config_;
};

std::string known_keys(std::string_view section) {
  std::string list;
  for (const ConfigKey& row : config_schema()) {
    if (section != row.section) continue;
    list += list.empty() ? "" : ", ";
    list += row.key;
  }
  return list;
}

// The keys of section a chair's file is expected to state (config_schema.hpp usually_defaulted).
std::string stated_keys(std::string_view section) {
  std::string list;
  for (const ConfigKey& row : config_schema()) {
    if (section != row.section || usually_defaulted(row, FirmwareConfig{})) continue;
    list += list.empty() ? "" : ", ";
    list += row.key;
  }
  return list;
}

}  // namespace

std::expected<void, tclf::Error> set_can_interface(CanConfig& can, std::string_view name) {
  if (name.empty() || name.size() >= can.interface.size()) {
    return Unexpected(Error::make(
        ErrorCode::invalid_argument, "CAN interface name \"%.*s\" must be 1 to %zu characters",
        static_cast<int>(name.size()), name.data(), can.interface.size() - 1));
  }
  can.interface.fill('\0');
  std::memcpy(can.interface.data(), name.data(), name.size());
  return {};
}

std::optional<std::array<std::uint8_t, 3>> parse_dotted_version(std::string_view text) {
  std::array<std::uint8_t, 3> parts{};
  const char* p = text.data();
  const char* const end = text.data() + text.size();
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (i > 0) {
      if (p == end || *p != '.') return std::nullopt;
      ++p;
    }
    unsigned value = 0;
    const auto [next, ec] = std::from_chars(p, end, value);
    if (ec != std::errc{} || next == p || value > 255U) return std::nullopt;
    parts[i] = static_cast<std::uint8_t>(value);
    p = next;
  }
  if (p != end) return std::nullopt;
  return parts;
}

std::expected<void, tclf::Error> set_drive_profile(DriveConfig& drive, std::string_view name) {
  for (std::size_t i = 0; i < kDriveProfileNames.size(); ++i) {
    if (name == kDriveProfileNames[i]) {
      drive.profile = static_cast<DriveProfileType>(i);
      return {};
    }
  }
  return Unexpected(Error::make(ErrorCode::invalid_argument,
                                "drive profile \"%.*s\" is not one of tclf, cia402, odrive",
                                static_cast<int>(name.size()), name.data()));
}

namespace {

// "SOURCE:LINE:COLUMN: " of a TOML node or parse error.
std::string position(std::string_view source, const toml::source_region& region) {
  char text[32];
  std::snprintf(text, sizeof text, ":%u:%u: ", region.begin.line, region.begin.column);
  return std::string(source) + text;
}

// An error and where it is, to report them in file order (toml++ tables are sorted by key).
struct Located {
  std::uint32_t line = 0;  // 0: no position (a missing table or key)
  std::uint32_t column = 0;
  std::string text;
};

Located at(std::string_view source, const toml::node& node, const std::string& message) {
  const toml::source_position& p = node.source().begin;
  return {p.line, p.column, position(source, node.source()) + message};
}

std::string joined(std::span<const char* const> names) {
  std::string list;
  for (const char* name : names) list += (list.empty() ? "" : ", ") + std::string(name);
  return list;
}

// Unknown top-level keys, tables that are not tables, and (deployment) the missing required
// ones.
void check_tables(const toml::table& root, std::string_view source, ConfigUse use,
                  std::vector<Located>& errors) {
  const std::string sections = joined(config_sections());
  for (const auto& [key, node] : root) {
    bool known = false;
    for (const char* name : config_sections()) known = known || key.str() == name;
    // Appended, not "literal" + std::string: GCC 12 at -O3 reports a false -Wrestrict inside
    // libstdc++'s operator+ here.
    std::string text;
    if (!known) {
      text.append("unknown top-level key or table [").append(key.str()).append("]; known: ");
      text.append(sections);
    } else if (!node.is_table()) {
      text.append("[").append(key.str()).append("] must be a table");
    }
    if (!text.empty()) errors.push_back(at(source, node, text));
  }
  if (use != ConfigUse::deployment) return;
  for (const char* section : kRequiredSections) {
    if (root.get_as<toml::table>(section) == nullptr) {
      errors.push_back({0, 0,
                        std::string(source) + ": missing required table [" + section +
                            "]: the chair's file states it (at least: " + stated_keys(section) +
                            ")"});
    }
  }
  for (const auto& [section, key] : kRequiredKeys) {
    const toml::table* table = root.get_as<toml::table>(section);
    if (table == nullptr || !table->contains(key)) {
      const ConfigKey* row = find_config_key(section, key);
      errors.push_back({0, 0,
                        std::string(source) + ": missing required key " + section + "." + key +
                            " (" + (row != nullptr ? row->doc : "") + ")"});
    }
  }
}

// Every key of every table into config, each error with its position.
void read_tables(const toml::table& root, std::string_view source, FirmwareConfig& config,
                 std::vector<Located>& errors) {
  Reader reader(config);
  for (const char* section : config_sections()) {
    const toml::table* table = root.get_as<toml::table>(section);
    // [sim] belongs to the simulator (tools/robot_sim reads it), [sil] to the SIL's script
    // (tools/sil, sil_script.hpp): not read here.
    const std::string_view name = section;
    if (table == nullptr || name == "sim" || name == "sil") continue;
    for (const auto& [key, node] : *table) {
      const ConfigKey* row = find_config_key(section, key.str());
      if (row == nullptr) {
        errors.push_back(at(source, node,
                            "unknown key " + std::string(section) + "." + std::string(key.str()) +
                                "; known keys: " + known_keys(section)));
      } else if (auto read = reader.read(*row, node); !read) {
        errors.push_back(at(source, node, std::string(read.error().message())));
      }
    }
  }
}

// The keys the file left out that the schema expects stated, with the default they got.
std::vector<std::string> defaulted_keys(const toml::table& root, std::string_view source,
                                        const FirmwareConfig& config) {
  std::vector<std::string> defaulted;
  for (const ConfigKey& row : config_schema()) {
    if (usually_defaulted(row, config) || std::string_view(row.section) == "sim") continue;
    const toml::table* table = root.get_as<toml::table>(row.section);
    if (table != nullptr && table->contains(row.key)) continue;
    char value[96];
    format_value(row, config, value, sizeof value);
    defaulted.push_back(std::string(source) + ": " + row.section + "." + row.key + " = " + value);
  }
  return defaulted;
}

}  // namespace

namespace {

// Every key of the text against its schema row; with the rules, then validate_config.
ConfigCheck check_text(std::string_view toml_text, std::string_view source, ConfigUse use,
                       bool rules) {
  ConfigCheck check;
  toml::parse_result parsed = toml::parse(toml_text);
  if (!parsed) {
    const toml::parse_error& err = parsed.error();
    check.errors.push_back(position(source, err.source()) +
                           "TOML syntax error: " + std::string(err.description()));
    return check;
  }
  const toml::table& root = parsed.table();
  std::vector<Located> errors;
  check_tables(root, source, use, errors);
  FirmwareConfig config;
  read_tables(root, source, config, errors);
  std::stable_sort(errors.begin(), errors.end(), [](const Located& a, const Located& b) {
    return a.line != b.line ? a.line < b.line : a.column < b.column;
  });
  for (Located& e : errors) check.errors.push_back(std::move(e.text));
  // The cross-key rules need every key read: they run on a config without key errors.
  if (!check.errors.empty()) return check;
  if (auto valid = rules ? validate_config(config) : std::expected<void, Error>{}; !valid) {
    check.errors.push_back(std::string(source) + ": " + std::string(valid.error().message()));
    return check;
  }
  check.defaulted = defaulted_keys(root, source, config);
  check.config = config;
  return check;
}

}  // namespace

ConfigCheck check_config_text(std::string_view toml_text, std::string_view source, ConfigUse use) {
  return check_text(toml_text, source, use, /*rules=*/true);
}

ConfigCheck read_config_text(std::string_view toml_text, std::string_view source, ConfigUse use) {
  return check_text(toml_text, source, use, /*rules=*/false);
}

std::expected<std::string, tclf::Error> read_config_file_text(const char* path) {
  std::FILE* file = std::fopen(path, "rb");
  if (file == nullptr) {
    return Unexpected(
        Error::make(ErrorCode::io, "cannot open config file %s: %s", path, std::strerror(errno)));
  }
  std::string text;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, file)) > 0 && text.size() <= (1U << 20)) {
    text.append(buffer, n);
  }
  std::fclose(file);
  if (text.size() > (1U << 20)) {
    return Unexpected(Error::make(ErrorCode::io, "config file %s is larger than 1 MiB", path));
  }
  return text;
}

ConfigCheck check_config_file(const char* path, ConfigUse use) {
  auto text = read_config_file_text(path);
  if (!text) {
    ConfigCheck check;
    check.errors.emplace_back(text.error().message());
    return check;
  }
  return check_config_text(*text, path, use);
}

namespace {

// The first error, and how many more there are, as one Error.
tclf::Error first_error(const ConfigCheck& check) {
  if (check.errors.size() == 1) {
    return Error::make(ErrorCode::parse, "%s", check.errors.front().c_str());
  }
  return Error::make(ErrorCode::parse, "%s (and %zu more errors)", check.errors.front().c_str(),
                     check.errors.size() - 1);
}

}  // namespace

std::expected<FirmwareConfig, tclf::Error> parse_config(std::string_view toml_text) {
  ConfigCheck check = check_config_text(toml_text, "config", ConfigUse::library);
  if (!check.config) return Unexpected(first_error(check));
  return *check.config;
}

namespace {

// [envelope]: off accepts nothing at run time and checks nothing more; otherwise E must lie
// inside U with the certificate's margin (its four corners, core check_envelope_inside), and
// an uncertified E claims no alpha_max.
std::expected<void, tclf::Error> validate_envelope(const EnvelopeConfig& envelope,
                                                   const ConstraintVariant& constraint,
                                                   const char* model) {
  if (envelope.mode == EnvelopeMode::off) return {};
  if (envelope.mode == EnvelopeMode::uncertified && envelope.alpha_max != 0.0) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "envelope.mode = \"uncertified\" runs with W unknown, but "
                                  "envelope.alpha_max = %g claims one: set alpha_max = 0 or "
                                  "certify with tools/estimate-region --envelope --certify",
                                  envelope.alpha_max));
  }
  const auto inside = std::visit(
      [&](const auto& u) { return check_envelope_inside(envelope_of(envelope), u); }, constraint);
  if (!inside) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "[envelope] against constraint.model = \"%s\": %s", model,
                                  inside.error().text.data()));
  }
  return {};
}

// The rules between the periods and timeouts of [loop], [timeouts] and [localization].
std::expected<void, tclf::Error> check_period_keys(const FirmwareConfig& config) {
  const LoopConfig& loop = config.loop;
  const TimeoutConfig& t = config.timeouts;
  if (loop.status_period_ms < loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "loop.status_period_ms = %d is shorter than loop.period_ms = %d",
                                  loop.status_period_ms, loop.period_ms));
  }
  if (t.odometry_ms < 2 * loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "timeouts.odometry_ms = %d must be at least 2 loop periods "
                                  "(loop.period_ms = %d)",
                                  t.odometry_ms, loop.period_ms));
  }
  if (t.odometry_fault_ms <= t.odometry_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "timeouts.odometry_fault_ms = %d must be longer than "
                                  "timeouts.odometry_ms = %d",
                                  t.odometry_fault_ms, t.odometry_ms));
  }
  const LocalizationConfig& loc = config.localization;
  if (loc.mode != LocalizationMode::off &&
      loc.max_age_ms > kLocalizationHistoryCycles * loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "localization.max_age_ms = %d is longer than the odometry "
                                  "history (%d cycles of loop.period_ms = %d ms): lower it",
                                  loc.max_age_ms, kLocalizationHistoryCycles, loop.period_ms));
  }
  if (t.drive_status_ms < 2 * loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "timeouts.drive_status_ms = %d must be at least 2 loop periods "
                                  "(loop.period_ms = %d)",
                                  t.drive_status_ms, loop.period_ms));
  }
  return {};
}

// The rules between the keys of [limits], [chair], [trajectory] and [safety].
std::expected<void, tclf::Error> check_limit_keys(const FirmwareConfig& config) {
  const double wheel_top_mps = config.limits.wheel_speed_radps * config.chair.wheel_radius_m;
  if (config.limits.forward_speed_mps > wheel_top_mps * 1.0001) {
    return Unexpected(
        Error::make(ErrorCode::invalid_argument,
                    "limits.forward_speed_mps = %g exceeds what limits.wheel_speed_radps = %g on "
                    "chair.wheel_radius_m = %g allows (%g m/s)",
                    config.limits.forward_speed_mps, config.limits.wheel_speed_radps,
                    config.chair.wheel_radius_m, wheel_top_mps));
  }
  if (config.trajectory.type == TrajectoryType::waypoints && config.trajectory.waypoint_count < 2) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "trajectory.type = \"waypoints\" needs trajectory.waypoints = "
                                  "[[t_s, x_m, y_m], ...] with at least 2 points"));
  }
  const SafetyConfig& safety = config.safety;
  if (safety.e2e_window_bad > safety.e2e_window_frames) {
    return Unexpected(
        Error::make(ErrorCode::invalid_argument,
                    "safety.e2e_window_bad = %d is more than safety.e2e_window_frames "
                    "= %d: the window rule could never trip",
                    safety.e2e_window_bad, safety.e2e_window_frames));
  }
  if (safety.region == RegionMode::uncertified && safety.alpha_max != 0.0) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "safety.region = \"uncertified\" runs with W unknown, but "
                                  "safety.alpha_max = %g claims one: set alpha_max = 0 or certify "
                                  "with tools/estimate-region --certify",
                                  safety.alpha_max));
  }
  return {};
}

// The rules between the keys of [loop], [timeouts], [limits], [trajectory] and [safety], each
// naming both keys.
std::expected<void, tclf::Error> check_cross_keys(const FirmwareConfig& config) {
  if (auto periods = check_period_keys(config); !periods) return periods;
  return check_limit_keys(config);
}

// Assumption 2 along the whole trajectory, and a start that does not face backwards.
std::expected<void, tclf::Error> check_reference(const FirmwareConfig& config,
                                                 const TrajectoryVariant& trajectory,
                                                 const ConstraintVariant& constraint) {
  // Assumption 2: u_r(t) inside U (with a margin) along the whole trajectory, u1r > 0.
  std::expected<void, Error> assumption2 = std::visit(
      [](const auto& traj, const auto& u) {
        return validate_reference(traj, u, /*gamma_mps=*/1e-3, /*margin=*/0.01, /*dt_s=*/0.01);
      },
      trajectory, constraint);
  if (!assumption2) {
    return Unexpected(Error::make(ErrorCode::assumption_violated,
                                  "trajectory (type \"%s\") against constraint.model = \"%s\" "
                                  "(Assumption 2): %s",
                                  to_string(config.trajectory.type),
                                  to_string(config.constraint.model),
                                  assumption2.error().text.data()));
  }
  // The TCLF is local in the heading error: a start facing backwards converges to reverse
  // tracking (V (87) and Q vanish at e = (0, 0, ±π)). Refuse it at load time.
  const Reference<3, 2> start = reference_at(trajectory, 0.0);
  const double e3 = wrap_angle(config.trajectory.initial_pose[2] - start.x_d(2));
  if (std::abs(e3) >= config.safety.reverse_heading_rad) {
    return Unexpected(Error::make(
        ErrorCode::assumption_violated,
        "trajectory.initial_pose heading error |e3| = %.3f rad is at or above "
        "safety.reverse_heading_rad = %.3f: the chair would track the path in reverse; turn it "
        "around first",
        std::abs(e3), config.safety.reverse_heading_rad));
  }
  return {};
}

// The trajectory and U as the config builds them, the envelope inside U, and Assumption 2.
std::expected<ConfigObjects, tclf::Error> build_and_check(const FirmwareConfig& config) {
  if (config.controller.type == ControllerType::norm_constrained &&
      config.constraint.model != ConstraintModel::ball) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "controller.type = \"norm_constrained\" (102)-(103) is defined "
                                  "for the ball only; constraint.model = \"%s\" needs \"proposed\" "
                                  "or \"scaled_sontag\"",
                                  to_string(config.constraint.model)));
  }
  auto trajectory = make_trajectory(config.trajectory);
  if (!trajectory) {
    return Unexpected(
        Error::make(trajectory.error().code, "trajectory: %s", trajectory.error().text.data()));
  }
  auto constraint = make_constraint(config);
  if (!constraint) {
    return Unexpected(
        Error::make(constraint.error().code, "constraint: %s", constraint.error().text.data()));
  }
  if (auto envelope =
          validate_envelope(config.envelope, *constraint, to_string(config.constraint.model));
      !envelope) {
    return Unexpected(envelope.error());
  }
  if (auto start = check_reference(config, *trajectory, *constraint); !start) {
    return Unexpected(start.error());
  }
  return ConfigObjects{*trajectory, *constraint};
}

}  // namespace

std::expected<ConfigObjects, tclf::Error> check_config_rules(const FirmwareConfig& config) {
  // Every key against its row: a config built in code gets the parser's checks and messages.
  for (const ConfigKey& row : config_schema()) {
    if (auto valid = check_row(row, config); !valid) return Unexpected(valid.error());
  }
  if (auto cross = check_cross_keys(config); !cross) return Unexpected(cross.error());
  // The [drive] rules between keys are the profile's (drive_profile.hpp, P::validate), run by
  // validate() of tclf_bootstrap: this library sits below the profiles.
  if (auto ros2 = validate_ros2(config.ros2, config.loop); !ros2) return Unexpected(ros2.error());
  return build_and_check(config);
}

std::expected<void, tclf::Error> validate_config(const FirmwareConfig& config) {
  auto rules = check_config_rules(config);
  if (!rules) return Unexpected(rules.error());
  return {};
}

std::expected<FirmwareConfig, tclf::Error> load_config(const char* path) {
  ConfigCheck check = check_config_file(path, ConfigUse::library);
  if (!check.config) return Unexpected(first_error(check));
  return *check.config;
}

}  // namespace tclf::firmware
