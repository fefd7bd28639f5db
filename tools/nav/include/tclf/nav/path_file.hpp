#pragma once
// The path files tclf-nav sends (docs/ros2.md, "tclf-nav"): timed waypoints (t, x, y[, theta])
// for the timed-path topic, or an untimed path (x, y) for the untimed-path topic, in the map
// frame, metres, seconds, radians.
//
//   CSV:  one point a line, comma separated; '#' starts a comment; an optional header line
//         names the columns (t,x,y[,theta] or x,y); without one, 2 columns are x,y and 3 or 4
//         are t,x,y[,theta].
//   JSON: an array of points, or an object {"points": [...]}; each point an object with x, y
//         and, timed, t and optionally theta (every point alike).
//
// What the transport refuses unseen is refused here first, with the line and what to change: a
// non-finite number, fewer than 2 or more than kMaxPathPoses points, times that do not start at
// 0 or do not increase. Tools only: allocates.
#include <expected>
#include <string>
#include <string_view>
#include <vector>

namespace tclf::nav {

struct Waypoint {
  double t_s = 0.0;  // timed: time from the first point (the first is 0)
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;  // with has_theta only
};

struct PathFile {
  bool timed = false;
  bool has_theta = false;  // timed only: every point has theta
  std::vector<Waypoint> points;
};

enum class PathFormat { csv, json };

// source names the text in messages ("legs.csv"); errors are "SOURCE:LINE: what to change".
std::expected<PathFile, std::string> parse_path_text(std::string_view text, PathFormat format,
                                                     std::string_view source);
// By the name's ending (.csv, .json; anything else: JSON when the text starts with '[' or '{').
std::expected<PathFile, std::string> read_path_file(const char* path);

}  // namespace tclf::nav
