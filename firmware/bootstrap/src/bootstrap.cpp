#include "tclf/firmware/bootstrap.hpp"

#include <utility>

#include "tclf/firmware/certificate.hpp"

namespace tclf::firmware {

namespace {

void fail(Startup& startup, StartupStage stage, std::string error) {
  startup.failed_at = stage;
  startup.errors.push_back(std::move(error));
}

// read: the file, every key against its row, then the command line's overrides; the config
// as read, or nullopt with the errors in startup.
std::optional<FirmwareConfig> read_stage(const StartupRequest& request, Startup& startup,
                                         std::vector<std::string>& defaulted) {
  const char* path = request.config_path != nullptr ? request.config_path : "";
  auto text = read_config_file_text(path);
  if (!text) {
    fail(startup, StartupStage::read, std::string(text.error().message()));
    return std::nullopt;
  }
  startup.text = std::move(*text);
  ConfigCheck check = read_config_text(startup.text, path, request.use);
  if (!check.config) {
    for (std::string& error : check.errors) fail(startup, StartupStage::read, std::move(error));
    return std::nullopt;
  }
  defaulted = std::move(check.defaulted);
  FirmwareConfig& config = *check.config;
  if (request.can_interface != nullptr) {
    if (auto set = set_can_interface(config.can, request.can_interface); !set) {
      fail(startup, StartupStage::read, "--can: " + std::string(set.error().message()));
      return std::nullopt;
    }
  }
  if (request.drive_profile != nullptr) {
    if (auto set = set_drive_profile(config.drive, request.drive_profile); !set) {
      fail(startup, StartupStage::read, "--drive-profile: " + std::string(set.error().message()));
      return std::nullopt;
    }
  }
  return config;
}

// certified: a stale alpha_max would report "inside W" for a trajectory the chair does not
// follow, so the certificate must be for this config ([safety], and [envelope] for run-time
// references); checked before anything opens or moves.
bool certify_stage(const StartupRequest& request, Startup& startup) {
  const FirmwareConfig& config = startup.config->config();
  if (auto certified = check_region_certificate(config, request.config_path); !certified) {
    fail(startup, StartupStage::certified, std::string(certified.error().message()));
    return false;
  }
  // The same for alpha_max(E), which judges every run-time reference and replace.
  if (auto certified = check_envelope_certificate(config, request.config_path); !certified) {
    fail(startup, StartupStage::certified, std::string(certified.error().message()));
    return false;
  }
  if (config.safety.region == RegionMode::uncertified) {
    startup.warnings.emplace_back(
        "[safety] region = \"uncertified\": W is unknown; only safety.max_error_norm is "
        "reported");
  }
  return true;
}

bool build_stage(Startup& startup) {
  auto plant = build(*startup.config);
  if (!plant) {
    fail(startup, StartupStage::built, std::string(plant.error().message()));
    return false;
  }
  auto bus = bus_plan(*plant);
  if (!bus) {
    fail(startup, StartupStage::built, std::string(bus.error().message()));
    return false;
  }
  startup.plant.emplace(std::move(*plant));
  startup.bus = *bus;
  return true;
}

}  // namespace

Startup bootstrap(const StartupRequest& request) {
  Startup startup;
  std::vector<std::string> defaulted;
  const std::optional<FirmwareConfig> read = read_stage(request, startup, defaulted);
  if (!read) return startup;
  auto validated = validate(*read);
  if (!validated) {
    fail(startup, StartupStage::validated,
         std::string(request.config_path) + ": " + std::string(validated.error().message()));
    return startup;
  }
  startup.config.emplace(std::move(*validated));
  for (const std::string& key : defaulted) {
    startup.warnings.push_back(key + " (the default; state it in the file)");
  }
  if (request.through == StartupStage::validated) return startup;
  if (!certify_stage(request, startup) || request.through == StartupStage::certified) {
    return startup;
  }
  (void)build_stage(startup);
  return startup;
}

std::string Startup::message() const {
  if (errors.empty()) return {};
  std::string out = failed_at == StartupStage::certified ? "refusing to start: " : "";
  out += errors.front();
  if (errors.size() > 1) {
    out += " (and " + std::to_string(errors.size() - 1) + " more errors)";
  }
  return out;
}

tclf::Error Startup::error() const {
  const std::string line = message();
  return Error::make(
      failed_at == StartupStage::read ? ErrorCode::parse : ErrorCode::invalid_argument, "%s",
      line.c_str());
}

}  // namespace tclf::firmware
