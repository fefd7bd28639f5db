// The one start-up path (tclf/firmware/bootstrap.hpp): a ValidatedConfig comes from validate()
// only, validation runs once per start-up and includes the drives' ID plan, the certificate of W
// is checked, and the bus's filters are the plant's drive profile's.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <type_traits>
#include <variant>

#include "tclf/firmware/bootstrap.hpp"
#include "tclf/protocol/messages.hpp"

namespace tclf::firmware {
namespace {

static_assert(!std::is_constructible_v<ValidatedConfig, FirmwareConfig>,
              "a ValidatedConfig comes from validate() only");
static_assert(!std::is_constructible_v<ValidatedConfig, const FirmwareConfig&, ConfigObjects>);
static_assert(!std::is_default_constructible_v<ValidatedConfig>);
static_assert(!std::is_constructible_v<Plant, const ValidatedConfig&>,
              "a Plant comes from build()");

const std::string kWheelchair = std::string(TCLF_DEPLOY_DIR) + "/wheelchair.toml";

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// wheelchair.toml with its first line that starts with `key` replaced by `line`, in a file.
std::string changed_copy(const std::string& name, const std::string& key, const std::string& line) {
  std::string text = slurp(kWheelchair);
  const std::size_t at = text.find("\n" + key);
  EXPECT_NE(at, std::string::npos) << key;
  if (at != std::string::npos) text.replace(at + 1, text.find('\n', at + 1) - at - 1, line);
  const std::string path = ::testing::TempDir() + "tclf_bootstrap_" + name + ".toml";
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

Startup start(const std::string& path, StartupStage through = StartupStage::built,
              const char* profile = nullptr) {
  StartupRequest request;
  request.config_path = path.c_str();
  request.drive_profile = profile;
  request.through = through;
  return bootstrap(request);
}

TEST(Bootstrap, TheChairsConfigStartsThroughEveryStage) {
  const Startup s = start(kWheelchair);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_TRUE(s.config.has_value());
  ASSERT_TRUE(s.plant.has_value());
  EXPECT_EQ(s.config->config().trajectory.type, TrajectoryType::lemniscate);
  EXPECT_TRUE(std::holds_alternative<LemniscateTrajectory>(s.plant->trajectory()));
  EXPECT_TRUE(std::holds_alternative<WheelchairU>(s.plant->constraint()));
  EXPECT_TRUE(std::holds_alternative<Proposed<WheelchairU>>(s.plant->controller()));
  EXPECT_TRUE(std::holds_alternative<drive::TclfProfile>(s.plant->drive()));
  EXPECT_FALSE(s.text.empty());
}

// Each start-up validates once: the rules, the ID plan and Assumption 2 are not run again by
// build() or by anyone after it.
TEST(Bootstrap, ValidatesOncePerStartUp) {
  for (const char* profile : {"tclf", "cia402", "odrive"}) {
    const std::uint64_t before = validations_run();
    const Startup s = start(kWheelchair, StartupStage::built, profile);
    ASSERT_TRUE(s.ok()) << profile << ": " << s.message();
    EXPECT_EQ(validations_run() - before, 1U) << profile;
  }
}

// The drives' ID plan is part of validation: a config whose ODrive node covers SupervisorCommand
// (0x180..0x19F is node 12) is no ValidatedConfig, before any profile is built.
TEST(Bootstrap, TheIdPlanIsPartOfValidation) {
  FirmwareConfig config;
  config.drive.profile = DriveProfileType::odrive;
  config.drive.right_node_id = 12;
  ASSERT_TRUE(validate_config(config).has_value()) << "the key rules alone allow it";
  const auto validated = validate(config);
  ASSERT_FALSE(validated.has_value());
  EXPECT_NE(validated.error().message().find("SupervisorCommand"), std::string_view::npos)
      << validated.error().message();
}

// The [drive] rules are the configured profile's (P::validate, drive_profile.hpp): validate()
// runs them, validate_config does not, and only the profile the config names is asked.
TEST(Bootstrap, TheDriveProfilesRulesArePartOfValidation) {
  FirmwareConfig config;
  config.drive.odrive_endpoint_vel_limit = config.drive.odrive_endpoint_enable_watchdog;
  ASSERT_TRUE(validate(config).has_value()) << "the tclf profile reads no ODrive endpoint";
  config.drive.profile = DriveProfileType::odrive;
  ASSERT_TRUE(validate_config(config).has_value()) << "the key rules alone allow it";
  const auto odrive = validate(config);
  ASSERT_FALSE(odrive.has_value());
  EXPECT_EQ(odrive.error().message(),
            "drive.odrive_endpoint_* name endpoint 201 twice: take the four IDs from the "
            "firmware's flat_endpoints.json");
  FirmwareConfig cia402;
  cia402.drive.profile = DriveProfileType::cia402;
  cia402.drive.master_node_id = cia402.drive.right_node_id;
  ASSERT_TRUE(validate_config(cia402).has_value()) << "the key rules alone allow it";
  const auto refused = validate(cia402);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().message(),
            "drive.master_node_id = 2 is a drive's node ID: the firmware's heartbeat needs an ID "
            "of its own");
}

// A trajectory changed after its certificate was written: refused at the certified stage, as
// tclf-controller does, with the section and the re-certify command; nothing is built.
TEST(Bootstrap, AStaleCertificateStopsTheStartUp) {
  const std::string path =
      changed_copy("stale", "angular_rate_radps", "angular_rate_radps = 0.157");
  const Startup s = start(path);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.failed_at, StartupStage::certified);
  EXPECT_FALSE(s.plant.has_value());
  const std::string message = s.message();
  EXPECT_EQ(message.rfind("refusing to start: the certificate of W is stale; it fails on "
                          "[trajectory]",
                          0),
            0U)
      << message;
  EXPECT_NE(message.find("tools/estimate-region --config " + path + " --out DIR --certify"),
            std::string::npos)
      << message;
  // Stopping at validated (the tools that write the certificate) does not check it.
  EXPECT_TRUE(start(path, StartupStage::validated).ok());
  std::filesystem::remove(path);
}

// [envelope] changed after alpha_max(E) was certified: refused at the same stage, naming the
// section, before anything is built (run-time references would be judged against a stale W).
TEST(Bootstrap, AStaleEnvelopeCertificateStopsTheStartUp) {
  const std::string path = changed_copy("stale_envelope", "v_max_mps", "v_max_mps = 0.9");
  const Startup s = start(path);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.failed_at, StartupStage::certified);
  EXPECT_FALSE(s.plant.has_value());
  const std::string message = s.message();
  EXPECT_NE(message.find("the certificate of W by envelope is stale: [envelope] changed"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("--envelope --certify"), std::string::npos) << message;
  std::filesystem::remove(path);
}

// The read stage reports every key error at once, with its position; validation does not run.
TEST(Bootstrap, EveryKeyErrorOfTheFileIsReported) {
  std::string path = changed_copy("keys", "period_ms", "period_ms = 0");
  {
    std::string text = slurp(path);
    text += "\n[nonsense]\nx = 1\n";
    std::ofstream(path, std::ios::binary) << text;
  }
  const std::uint64_t before = validations_run();
  const Startup s = start(path);
  ASSERT_EQ(s.errors.size(), 2U) << s.message();
  EXPECT_EQ(s.failed_at, StartupStage::read);
  EXPECT_NE(s.errors[0].find("loop.period_ms = 0"), std::string::npos) << s.errors[0];
  EXPECT_NE(s.errors[1].find("[nonsense]"), std::string::npos) << s.errors[1];
  EXPECT_NE(s.message().find("(and 1 more errors)"), std::string::npos);
  EXPECT_EQ(validations_run(), before);
  std::filesystem::remove(path);
}

TEST(Bootstrap, AnOverrideIsValidatedWithTheRest) {
  const Startup bad = start(kWheelchair, StartupStage::built, "canopen");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.failed_at, StartupStage::read);
  EXPECT_EQ(bad.message().rfind("--drive-profile: ", 0), 0U) << bad.message();
  const Startup odrive = start(kWheelchair, StartupStage::built, "odrive");
  ASSERT_TRUE(odrive.ok()) << odrive.message();
  EXPECT_EQ(odrive.config->config().drive.profile, DriveProfileType::odrive);
  EXPECT_TRUE(std::holds_alternative<drive::OdriveProfile>(odrive.plant->drive()));
}

// The bus passes the profile's frames and SupervisorCommand, and holds the native DriveCommand
// latest-wins.
TEST(Bootstrap, TheBusPlanIsTheProfilesReceiveIdsAndTheSupervisor) {
  const auto supervisor = protocol::message_info(protocol::MessageKind::supervisor_command).can_id;
  const Startup native = start(kWheelchair);
  ASSERT_TRUE(native.ok()) << native.message();
  ASSERT_EQ(native.bus.filter_count, 3U);  // WheelOdometry, DriveStatus, SupervisorCommand
  EXPECT_EQ(native.bus.filters[0].id,
            protocol::message_info(protocol::MessageKind::wheel_odometry).can_id);
  EXPECT_EQ(native.bus.filters[2].id, supervisor);
  EXPECT_EQ(native.bus.filters[2].mask, 0x7FFU);
  ASSERT_EQ(native.bus.cyclic_id_count, 1U);
  EXPECT_EQ(native.bus.cyclic_ids[0],
            protocol::message_info(protocol::MessageKind::drive_command).can_id);
  const Startup cia402 = start(kWheelchair, StartupStage::built, "cia402");
  ASSERT_TRUE(cia402.ok()) << cia402.message();
  EXPECT_EQ(cia402.bus.filter_count, 9U);  // 4 per node, and SupervisorCommand
  EXPECT_EQ(cia402.bus.filters[8].id, supervisor);
  EXPECT_EQ(cia402.bus.cyclic_id_count, 0U);
}

}  // namespace
}  // namespace tclf::firmware
