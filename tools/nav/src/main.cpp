// tclf-nav: a command-line DDS client of tclf-controller's ROS 2 interface (docs/ros2.md,
// "tclf-nav"), for people and scripts: sends a path and waits for its answer, sends a map
// correction, prints what the controller publishes. The topics, types and QoS are the
// transport's (endpoints.hpp) under the [ros2] names of the controller's own config file.
#include <getopt.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "tclf/cli.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/nav/client.hpp"
#include "tclf/nav/path_file.hpp"

namespace {

using namespace tclf;

constexpr const char* kUsage =
    "usage: tclf-nav --config FILE [OPTIONS] send-path [--append] PATHFILE\n"
    "       tclf-nav --config FILE [--timeout-s S] [--json] cancel\n"
    "       tclf-nav --config FILE [--cov-xy M2] [--cov-theta RAD2] pose X Y THETA\n"
    "       tclf-nav --config FILE [--count N] [--timeout-s S] watch\n"
    "       tclf-nav --config FILE topics\n"
    "       tclf-nav --config FILE batch\n"
    "Talks to tclf-controller's ROS 2 interface ([ros2] mode = \"on\") over DDS, as a ROS 2\n"
    "node would: the domain, namespace and topic names are the [ros2] keys of FILE, the\n"
    "controller's own config; the network is CYCLONEDDS_URI's (unset: loopback only).\n"
    "\n"
    "Commands:\n"
    "  send-path PATHFILE  publish a nav_msgs/msg/Path and wait for the TrajectoryRequestResult\n"
    "                      that answers it (matched by the path's stamp); print it. PATHFILE is\n"
    "                      CSV (t,x,y[,theta] timed, or x,y untimed; a header line may name the\n"
    "                      columns) or JSON ([{\"t\":0,\"x\":0,\"y\":0,\"theta\":0}, ...], or x, "
    "y\n"
    "                      only). Timed paths go to timed_path_topic, untimed ones to\n"
    "                      untimed_path_topic, which the controller times at\n"
    "                      ros2.cruise_speed_mps. Either replaces the running reference;\n"
    "                      with --append it goes to timed_path_append_topic or\n"
    "                      untimed_path_append_topic and continues it (it must start where\n"
    "                      the running one ends)\n"
    "  cancel              an empty Path: the running reference slows to a stop along its\n"
    "                      path (STOPPING, then IDLE); waits for and prints its answer\n"
    "  pose X Y THETA      the chair's pose in map_frame (m, m, rad) as a correction, in the form\n"
    "                      ros2.correction_source takes: \"pose\": a PoseWithCovarianceStamped on\n"
    "                      pose_topic; \"tf\": the map -> odom transform on tf_topic that puts\n"
    "                      base_frame there, made from the controller's newest odometry\n"
    "  watch               print odometry, diagnostics and request results, one JSON object a\n"
    "                      line, until --count lines or --timeout-s\n"
    "  topics              print the DDS topic, type and QoS of every endpoint under FILE\n"
    "  batch               read command lines from stdin, one a line (options and command as\n"
    "                      above, without --config), on one DDS participant; after each\n"
    "                      command's output print \"tclf-nav: exit N\", N its exit status\n"
    "\n"
    "Options:\n"
    "  -c, --config FILE      the controller's TOML config (required)\n"
    "  -t, --timeout-s S      how long to wait for the controller, 0.1..600 (default 5; watch:\n"
    "                         how long to print, default: until --count or Ctrl-C)\n"
    "      --cruise-mps V     send-path, untimed: the speed the controller times it at; the\n"
    "                         Path message carries none, so V must be FILE's\n"
    "                         ros2.cruise_speed_mps (a check that both sides agree)\n"
    "      --append           send-path: continue the running reference, not replace it\n"
    "      --json             send-path, cancel: print the answer as one JSON object\n"
    "      --cov-xy M2        pose: variance of x and of y (default 0.0025)\n"
    "      --cov-theta RAD2   pose: variance of the heading (default 0.0025)\n"
    "  -n, --count N          watch: stop after N lines (default 0: no limit)\n"
    "  -h, --help             this text\n"
    "  -V, --version          print the version and exit\n";

constexpr cli::ExitStatus kExitStatuses[] = {
    {0,
     "send-path, cancel: accepted; pose: sent; watch: --count lines printed, or --timeout-s "
     "ended; batch: the end of stdin"},
    {1, "error (config file, path file, DDS)"},
    {cli::kUsageStatus, "usage error"},
    {3, "send-path, cancel: the controller refused it (the reason is printed)"},
    {4,
     "no answer within --timeout-s (is tclf-controller running with [ros2] mode = \"on\"?); "
     "watch: fewer than --count lines"},
};
static_assert(cli::valid_exit_table(kExitStatuses));
constexpr cli::Program kProgram{"tclf-nav", kUsage, kExitStatuses};

int usage_error(const std::string& why) { return cli::usage_error(kProgram, why); }

struct Options {
  const char* config = nullptr;
  double timeout_s = -1.0;
  double cruise_mps = -1.0;
  bool json = false;
  bool append = false;
  double cov_xy = 0.0025;
  double cov_theta = 0.0025;
  long count = 0;
  std::vector<std::string> args;
};

int parse_options(int argc, char** argv, Options& o) {
  enum : int { kCruise = 1000, kJson, kAppend, kCovXy, kCovTheta };
  static const option kOptions[] = {{"config", required_argument, nullptr, 'c'},
                                    {"timeout-s", required_argument, nullptr, 't'},
                                    {"cruise-mps", required_argument, nullptr, kCruise},
                                    {"json", no_argument, nullptr, kJson},
                                    {"append", no_argument, nullptr, kAppend},
                                    {"cov-xy", required_argument, nullptr, kCovXy},
                                    {"cov-theta", required_argument, nullptr, kCovTheta},
                                    {"count", required_argument, nullptr, 'n'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, 'V'},
                                    {nullptr, 0, nullptr, 0}};
  opterr = 0;
  double count = 0.0;
  // Options anywhere; a number (pose -1.5 2 0) is an argument, never an option.
  while (optind < argc) {
    const char* arg = argv[optind];
    double number = 0.0;
    if (arg[0] != '-' || arg[1] == '\0' || cli::parse_number(arg, number, -1e300, 1e300)) {
      o.args.emplace_back(arg);
      ++optind;
      continue;
    }
    if (std::string_view(arg) == "--") {
      for (++optind; optind < argc; ++optind) o.args.emplace_back(argv[optind]);
      break;
    }
    const int opt = getopt_long(argc, argv, "+:c:t:n:hV", kOptions, nullptr);
    if (opt == -1) break;
    switch (opt) {
      case 'c':
        o.config = optarg;
        break;
      case 't':
        if (!cli::parse_number(optarg, o.timeout_s, 0.1, 600.0)) {
          return usage_error("--timeout-s must be 0.1..600");
        }
        break;
      case kCruise:
        if (!cli::parse_number(optarg, o.cruise_mps, 0.0, 100.0) || o.cruise_mps <= 0.0) {
          return usage_error("--cruise-mps must be a positive speed in m/s");
        }
        break;
      case kJson:
        o.json = true;
        break;
      case kAppend:
        o.append = true;
        break;
      case kCovXy:
        if (!cli::parse_number(optarg, o.cov_xy, 0.0, 1e6))
          return usage_error("--cov-xy must be >= 0");
        break;
      case kCovTheta:
        if (!cli::parse_number(optarg, o.cov_theta, 0.0, 1e6)) {
          return usage_error("--cov-theta must be >= 0");
        }
        break;
      case 'n':
        if (!cli::parse_number(optarg, count, 0, 1e9) || count != std::floor(count)) {
          return usage_error("--count must be a whole number >= 0");
        }
        o.count = static_cast<long>(count);
        break;
      default:
        return cli::common_option(opt, kProgram, argv, -1);
    }
  }
  return 0;
}

int error(const std::string& what) {
  std::fprintf(stderr, "tclf-nav: %s\n", what.c_str());
  return 1;
}

nav::Millis millis(double s) { return nav::Millis(std::llround(s * 1000.0)); }

int answer(nav::Client& client, const Options& o, ros2::RosTime stamp,
           std::chrono::steady_clock::time_point start, ros2::Endpoint sent_on, std::size_t points);

int send_path(nav::Client& client, const firmware::FirmwareConfig& config, const Options& o) {
  auto path = nav::read_path_file(o.args[1].c_str());
  if (!path) return error(path.error());
  if (o.cruise_mps > 0.0) {
    if (path->timed) return usage_error("--cruise-mps goes with an untimed path (x, y)");
    if (std::fabs(o.cruise_mps - config.ros2.cruise_speed_mps) > 1e-9) {
      return error("--cruise-mps " + std::to_string(o.cruise_mps) +
                   ": the controller times an "
                   "untimed path at ros2.cruise_speed_mps = " +
                   std::to_string(config.ros2.cruise_speed_mps) + " of " + o.config +
                   " (nav_msgs/msg/Path carries no speed); change it there, or send a timed path");
    }
  }
  const ros2::PathMode mode = o.append ? ros2::PathMode::append : ros2::PathMode::replace;
  const double timeout_s = o.timeout_s > 0 ? o.timeout_s : 5.0;
  const ros2::RosTime stamp = ros2::ros_now();
  const auto start = std::chrono::steady_clock::now();
  if (auto sent = client.send_path(*path, stamp, millis(timeout_s), mode); !sent) {
    std::fprintf(stderr, "tclf-nav: %s\n", sent.error().c_str());
    return 4;
  }
  return answer(client, o, stamp, start, nav::Client::path_endpoint(*path, mode),
                path->points.size());
}

int cancel(nav::Client& client, const Options& o) {
  const double timeout_s = o.timeout_s > 0 ? o.timeout_s : 5.0;
  const ros2::RosTime stamp = ros2::ros_now();
  const auto start = std::chrono::steady_clock::now();
  if (auto sent = client.send_cancel(stamp, millis(timeout_s)); !sent) {
    std::fprintf(stderr, "tclf-nav: %s\n", sent.error().c_str());
    return 4;
  }
  return answer(client, o, stamp, start, nav::Client::kCancelEndpoint, 0);
}

int answer(nav::Client& client, const Options& o, ros2::RosTime stamp,
           std::chrono::steady_clock::time_point start, ros2::Endpoint sent_on,
           std::size_t points) {
  const double timeout_s = o.timeout_s > 0 ? o.timeout_s : 5.0;
  const auto left = millis(timeout_s) - std::chrono::duration_cast<nav::Millis>(
                                            std::chrono::steady_clock::now() - start);
  const auto result = client.wait_result(stamp, std::max(left, nav::Millis(100)));
  if (!result) {
    std::fprintf(stderr, "tclf-nav: no answer on %s within %.1f s\n",
                 client.dds_topic(ros2::Endpoint::results).c_str(), timeout_s);
    return 4;
  }
  if (o.json) {
    std::printf("%s\n", nav::result_json(*result).c_str());
  } else if (result->accepted && points == 0) {
    std::printf("accepted: cancel (request %u on %s): %s\n", result->request_seq,
                client.dds_topic(sent_on).c_str(), result->message.c_str());
  } else if (result->accepted) {
    std::printf("accepted: trajectory %u (request %u, %zu points on %s)%s%s\n",
                result->trajectory_id, result->request_seq, points,
                client.dds_topic(sent_on).c_str(), result->message.empty() ? "" : ": ",
                result->message.c_str());
  } else {
    std::printf("refused: %s (%u): %s\n", result->reason.c_str(), unsigned{result->reason_code},
                result->message.c_str());
  }
  return result->accepted ? 0 : 3;
}

int pose(nav::Client& client, const Options& o) {
  nav::MapPose p;
  if (!cli::parse_number(o.args[1].c_str(), p.x_m, -1e6, 1e6) ||
      !cli::parse_number(o.args[2].c_str(), p.y_m, -1e6, 1e6) ||
      !cli::parse_number(o.args[3].c_str(), p.theta_rad, -100.0, 100.0)) {
    return usage_error("pose X Y THETA takes three numbers (m, m, rad)");
  }
  p.var_xy_m2 = o.cov_xy;
  p.var_theta_rad2 = o.cov_theta;
  auto sent = client.send_pose(p, millis(o.timeout_s > 0 ? o.timeout_s : 5.0));
  if (!sent) {
    std::fprintf(stderr, "tclf-nav: %s\n", sent.error().c_str());
    return 4;
  }
  std::printf("%s\n", sent->c_str());
  return 0;
}

int watch(nav::Client& client, const Options& o) {
  const double timeout_s = o.timeout_s > 0 ? o.timeout_s : 1e9;
  const std::size_t lines =
      client.watch(static_cast<std::size_t>(o.count), millis(timeout_s), [](const std::string& l) {
        std::printf("%s\n", l.c_str());
        return std::fflush(stdout) == 0;  // a closed pipe (| head) ends the watch
      });
  return o.count > 0 && lines < static_cast<std::size_t>(o.count) ? 4 : 0;
}

std::string dds_topic(const firmware::Ros2Config& config, ros2::Endpoint endpoint) {
  firmware::Ros2Topic topic{};
  return ros2::endpoint_dds_topic(config, endpoint, topic) ? std::string(topic.data()) : "";
}

int topics(const firmware::FirmwareConfig& config) {
  for (const ros2::EndpointInfo& e : ros2::kEndpoints) {
    const ros2::Qos& q = e.qos;
    std::printf(
        "{\"endpoint\":\"%s\",\"controller\":\"%s\",\"used\":%s,\"topic\":%s,"
        "\"type\":\"%s\",\"reliability\":\"%s\",\"durability\":\"%s\",\"depth\":%d}\n",
        ros2::to_string(e.endpoint), e.writer ? "writes" : "reads",
        ros2::endpoint_enabled(config.ros2, e.endpoint) ? "true" : "false",
        nav::json_string(dds_topic(config.ros2, e.endpoint)).c_str(), e.ros_type,
        ros2::to_string(q.reliability), ros2::to_string(q.durability), q.depth);
  }
  return 0;
}

// 0, or the usage error of a command line's command and its arguments.
int check_command(const Options& o) {
  if (o.args.empty()) {
    return usage_error("a command is needed: send-path, cancel, pose, watch, topics or batch");
  }
  const std::string& command = o.args[0];
  const std::size_t want = command == "send-path" ? 2 : command == "pose" ? 4 : 1;
  if (command != "send-path" && command != "pose" && command != "watch" && command != "topics" &&
      command != "cancel" && command != "batch") {
    return usage_error("unknown command " + command +
                       ": send-path, cancel, pose, watch, topics or batch");
  }
  if (o.args.size() != want) {
    return usage_error(command == "send-path" ? "send-path takes one PATHFILE"
                       : command == "pose"    ? "pose takes X Y THETA"
                                              : command + " takes no arguments");
  }
  if (o.count > 0 && command != "watch") return usage_error("--count goes with watch");
  if (o.append && command != "send-path") return usage_error("--append goes with send-path");
  return 0;
}

int dispatch(nav::Client& client, const firmware::FirmwareConfig& config, const Options& o) {
  const std::string& command = o.args[0];
  if (command == "topics") return topics(config);
  if (command == "send-path") return send_path(client, config, o);
  if (command == "cancel") return cancel(client, o);
  if (command == "pose") return pose(client, o);
  return watch(client, o);
}

// One command line a stdin line (the options and command of a single call, without --config),
// on one participant: its output, then "tclf-nav: exit N". Discovery happens once, and a
// script (the HIL runner in a guest, where starting a program stalls the guest) starts one
// process. Ends at the end of stdin, exit 0.
int batch(nav::Client& client, const firmware::FirmwareConfig& config, const char* config_path) {
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), stdin) != nullptr) {
    std::vector<std::string> words;
    std::string word;
    for (const char* c = buf.data(); *c != '\0'; ++c) {
      if (*c == ' ' || *c == '\t' || *c == '\n' || *c == '\r') {
        if (!word.empty()) words.push_back(std::move(word));
        word.clear();
      } else {
        word += *c;
      }
    }
    if (!word.empty()) words.push_back(std::move(word));
    if (words.empty()) continue;
    std::vector<char*> argv{const_cast<char*>(kProgram.name)};
    for (std::string& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    Options o;
    optind = 1;
    int rc = parse_options(static_cast<int>(argv.size()) - 1, argv.data(), o);
    if (rc == 0) rc = check_command(o);
    if (rc == 0 && o.args[0] == "batch") rc = usage_error("batch inside batch");
    if (rc == 0) {
      o.config = config_path;
      rc = dispatch(client, config, o);
    } else if (rc < 0) {
      rc = 0;  // --help, --version
    }
    std::fflush(stderr);
    std::printf("tclf-nav: exit %d\n", rc);
    std::fflush(stdout);
  }
  return 0;
}

int run(const Options& o) {
  if (const int rc = check_command(o); rc != 0) return rc;
  const std::string& command = o.args[0];
  auto config = firmware::load_config(o.config);
  if (!config) return error(std::string(o.config) + ": " + std::string(config.error().message()));
  if (config->ros2.mode != firmware::Ros2Mode::on) {
    std::fprintf(stderr,
                 "tclf-nav: note: %s has [ros2] mode = \"off\": a controller started "
                 "with it does not join DDS\n",
                 o.config);
  }
  if (command == "topics") return topics(*config);
  auto client = nav::Client::open(config->ros2);
  if (!client) return error(client.error());
  if (command == "batch") return batch(**client, *config, o.config);
  return dispatch(**client, *config, o);
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int rc = parse_options(argc, argv, o); rc != 0) return rc < 0 ? 0 : rc;
  if (o.config == nullptr) return usage_error("--config FILE is needed (the controller's config)");
  return run(o);
}
