// tclf-nav's path files without a bus: what is read from CSV and JSON, and that a malformed file
// is refused with its line and what to change, before anything is sent.
#include <gtest/gtest.h>

#include <string>

#include "tclf/nav/path_file.hpp"
#include "tclf/ros2/messages.hpp"

namespace {

using tclf::nav::parse_path_text;
using tclf::nav::PathFormat;

std::string csv_error(const std::string& text) {
  auto parsed = parse_path_text(text, PathFormat::csv, "legs.csv");
  EXPECT_FALSE(parsed.has_value());
  return parsed ? std::string() : parsed.error();
}
std::string json_error(const std::string& text) {
  auto parsed = parse_path_text(text, PathFormat::json, "legs.json");
  EXPECT_FALSE(parsed.has_value());
  return parsed ? std::string() : parsed.error();
}

TEST(NavPathFile, CsvTimedWithHeaderAndComments) {
  const auto path = parse_path_text(
      "# leg 1\nt,x,y,theta\n0, 0, 0, 0\n1.5, 0.5, 0, 0.1  # on the line\n\n3,1,0.2,0.2\n",
      PathFormat::csv, "legs.csv");
  ASSERT_TRUE(path.has_value()) << path.error();
  EXPECT_TRUE(path->timed);
  EXPECT_TRUE(path->has_theta);
  ASSERT_EQ(path->points.size(), 3U);
  EXPECT_DOUBLE_EQ(path->points[1].t_s, 1.5);
  EXPECT_DOUBLE_EQ(path->points[2].y_m, 0.2);
  EXPECT_DOUBLE_EQ(path->points[2].theta_rad, 0.2);
}

TEST(NavPathFile, CsvColumnsByCountAndByHeader) {
  const auto untimed = parse_path_text("0,0\n1,0\n2,1\n", PathFormat::csv, "p.csv");
  ASSERT_TRUE(untimed.has_value()) << untimed.error();
  EXPECT_FALSE(untimed->timed);
  EXPECT_DOUBLE_EQ(untimed->points[2].x_m, 2.0);
  const auto timed = parse_path_text("0,0,0\n2,1,-1\n", PathFormat::csv, "p.csv");
  ASSERT_TRUE(timed.has_value()) << timed.error();
  EXPECT_TRUE(timed->timed);
  EXPECT_FALSE(timed->has_theta);
  EXPECT_DOUBLE_EQ(timed->points[1].y_m, -1.0);
  // The header may order the columns as it likes.
  const auto reordered = parse_path_text("x,y,t\n5,6,0\n7,8,1\n", PathFormat::csv, "p.csv");
  ASSERT_TRUE(reordered.has_value()) << reordered.error();
  EXPECT_DOUBLE_EQ(reordered->points[1].x_m, 7.0);
  EXPECT_DOUBLE_EQ(reordered->points[1].t_s, 1.0);
}

TEST(NavPathFile, JsonTimedAndUntimed) {
  const auto timed = parse_path_text(
      R"({"points": [{"t": 0, "x": 0, "y": 0, "theta": 0},
                     {"t": 2.5, "x": 1e0, "y": -0.5, "theta": 0.3}]})",
      PathFormat::json, "p.json");
  ASSERT_TRUE(timed.has_value()) << timed.error();
  EXPECT_TRUE(timed->timed);
  EXPECT_TRUE(timed->has_theta);
  EXPECT_DOUBLE_EQ(timed->points[1].t_s, 2.5);
  EXPECT_DOUBLE_EQ(timed->points[1].y_m, -0.5);
  const auto untimed =
      parse_path_text(R"([{"x": 0, "y": 0}, {"x": 1, "y": 0}])", PathFormat::json, "p.json");
  ASSERT_TRUE(untimed.has_value()) << untimed.error();
  EXPECT_FALSE(untimed->timed);
  EXPECT_EQ(untimed->points.size(), 2U);
}

TEST(NavPathFile, MalformedCsvIsRefusedWithItsLineAndTheFix) {
  EXPECT_EQ(csv_error("0,0,0\n1,abc,0\n"), "legs.csv:2: 'abc' is not a number");
  EXPECT_EQ(csv_error("0,0,0\n1,1\n"), "legs.csv:2: 2 columns where the file has 3");
  EXPECT_EQ(csv_error("0,0,0\n2,1,0\n2,2,0\n"),
            "legs.csv:3: t = 2.000000 s does not increase (the point before is at 2.000000 s)");
  EXPECT_EQ(csv_error("1,0,0\n2,1,0\n"),
            "legs.csv:1: the first point's t is 1.000000 s; times are from the path's start: 0");
  EXPECT_EQ(csv_error("0,0,0\n1,nan,0\n"), "legs.csv:2: a value is not a finite number");
  EXPECT_EQ(csv_error("0,0\n"), "legs.csv: 1 points; a path needs at least 2");
  EXPECT_NE(csv_error("t,x,z\n0,0,0\n1,1,0\n").find("unknown column 'z'"), std::string::npos);
  EXPECT_NE(csv_error("x,y,theta\n0,0,0\n1,1,0\n").find("theta needs t"), std::string::npos);
  EXPECT_NE(csv_error("0,0,0,0,0\n").find("5 columns; write x,y"), std::string::npos);
}

TEST(NavPathFile, MoreThanTheControllerTakesIsRefused) {
  std::string text;
  for (std::size_t i = 0; i <= tclf::ros2::kMaxPathPoses; ++i) {
    text += std::to_string(i) + ",0\n";
  }
  EXPECT_EQ(csv_error(text), "legs.csv: 513 points; the controller takes at most 512: split it");
}

TEST(NavPathFile, MalformedJsonIsRefusedWithItsLine) {
  EXPECT_EQ(json_error("[{\"x\": 0, \"y\": 0},\n {\"x\": 1}]"),
            "legs.json:2: a point needs x and y");
  EXPECT_EQ(json_error("[{\"x\": 0, \"y\": 0},\n {\"x\": 1, \"y\": \"a\"}]"),
            "legs.json:2: \"y\" must be a number");
  EXPECT_NE(json_error("[{\"t\": 0, \"x\": 0, \"y\": 0}, {\"x\": 1, \"y\": 0}]")
                .find("every point must have the same keys"),
            std::string::npos);
  EXPECT_NE(json_error("[{\"x\": 0, \"y\": 0, \"z\": 1}]").find("unknown key \"z\""),
            std::string::npos);
  EXPECT_NE(json_error("{\"path\": []}").find("unknown key \"path\""), std::string::npos);
  EXPECT_NE(json_error("[{\"x\": 0, \"y\": 0}, {\"x\": 1, \"y\": 0}] x").find("text after"),
            std::string::npos);
}

}  // namespace
