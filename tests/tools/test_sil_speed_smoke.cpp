// Smoke test of tclf-sil-speed --quick: it writes sil_speed.json with the throughput and the
// Monte Carlo success rates per scenario, controller and level. No timing is asserted.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace {

TEST(SilSpeedSmoke, QuickRunWritesJsonWithEveryKey) {
  const std::string out_dir = TCLF_SMOKE_OUT_DIR "/sil_speed_smoke";
  const std::string command = "rm -rf '" + out_dir + "' && '" + TCLF_SIL_SPEED_EXE +
                              "' --quick --out '" + out_dir + "' > '" + out_dir + ".log' 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  std::ifstream file(out_dir + "/sil_speed.json");
  std::stringstream text;
  text << file.rdbuf();
  const std::string json = text.str();
  ASSERT_FALSE(json.empty());
  for (const char* key :
       {"\"throughput\"", "\"sim_s_per_wall_s_median\"", "\"monte_carlo\"", "\"threads\"",
        "\"failed_to_run\": 0,", "\"scenarios\"", "\"name\": \"wheelchair\"", "\"name\": \"paper\"",
        "\"controller\": \"proposed\"", "\"controller\": \"norm_constrained\"",
        "\"controller\": \"scaled_sontag\"", "\"success_rate\"", "\"position_offset_m\"",
        "\"heading_offset_rad\"", "\"odom_noise\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << "missing " << key << " in\n" << json;
  }
  // norm_constrained is defined for the ball only: reported as not valid on the wheelchair.
  EXPECT_NE(json.find("\"valid\": false"), std::string::npos) << json;
}

}  // namespace
