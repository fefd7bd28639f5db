// tclf_ros2_test_node: the ROS 2 transport alone, as the firmware will run it, for the tests that
// need it in a process of its own (the RTPS capture, tclf-nav's round trip) and for measuring
// it. It posts odometry every loop period and a controller report every second, answers every
// path with an accepted result, and after --seconds prints its counters, CPU time and RSS.
//   tclf_ros2_test_node --domain 7 --seconds 5 [--correction tf|pose|none] [--namespace /c]
//                       [--loop-period-ms 10] [--quiet-loop]
// Always under CYCLONEDDS_URI (tests/ros2/cyclonedds-loopback.xml in the tests).
#include <getopt.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "tclf/ros2/participant.hpp"

namespace {

using namespace tclf::ros2;

// Answers each path at once, as the firmware's reference interface will (accepted, a new id).
class AnsweringSink : public ReferenceSink {
 public:
  explicit AnsweringSink(Outbox& outbox) : outbox_(outbox) {}
  void on_path(const PathRequest& p) override {
    ++paths;
    RequestResult r;
    r.request_stamp = p.stamp;
    r.request_seq = p.request_seq;
    r.trajectory_id = ++next_id_;
    r.kind = p.kind;
    r.accepted = true;
    copy_text(r.reason, "ok");
    std::snprintf(r.message.data(), r.message.size(), "%zu poses", p.count);
    outbox_.post_result(r);
  }
  void on_correction(const PoseCorrection&) override { ++corrections; }
  std::atomic<std::uint64_t> paths{0};
  std::atomic<std::uint64_t> corrections{0};

 private:
  Outbox& outbox_;
  std::uint32_t next_id_ = 0;
};

long rss_kib() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  long pages = 0, resident = 0;
  if (f != nullptr) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

double cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

void print_input(const char* name, const InputStats& s) {
  std::printf("%s received=%" PRIu64 " accepted=%" PRIu64 " rate_limited=%" PRIu64
              " too_many_points=%" PRIu64 " non_finite=%" PRIu64 " unknown_frame=%" PRIu64
              " malformed=%" PRIu64 " dds_malformed=%" PRIu64 " dds_oversize=%" PRIu64 "\n",
              name, s.received, s.accepted, s.rate_limited, s.too_many_points, s.non_finite,
              s.unknown_frame, s.malformed, s.dds_malformed, s.dds_oversize);
}

int usage(std::FILE* out, int code) {
  std::fprintf(out,
               "usage: tclf_ros2_test_node --domain N --seconds S [--correction tf|pose|none]\n"
               "       [--namespace NS] [--loop-period-ms MS] [--quiet-loop]\n");
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  tclf::firmware::Ros2Config config;
  config.mode = tclf::firmware::Ros2Mode::on;
  double seconds = 5.0;
  int loop_period_ms = 10;
  bool quiet_loop = false;
  const option options[] = {{"domain", required_argument, nullptr, 'd'},
                            {"seconds", required_argument, nullptr, 's'},
                            {"correction", required_argument, nullptr, 'c'},
                            {"namespace", required_argument, nullptr, 'n'},
                            {"loop-period-ms", required_argument, nullptr, 'p'},
                            {"quiet-loop", no_argument, nullptr, 'q'},
                            {"help", no_argument, nullptr, 'h'},
                            {nullptr, 0, nullptr, 0}};
  for (int c; (c = getopt_long(argc, argv, "", options, nullptr)) != -1;) {
    switch (c) {
      case 'd':
        config.domain_id = std::atoi(optarg);
        break;
      case 's':
        seconds = std::atof(optarg);
        break;
      case 'c':
        config.correction_source =
            std::strcmp(optarg, "pose") == 0   ? tclf::firmware::Ros2CorrectionSource::pose
            : std::strcmp(optarg, "none") == 0 ? tclf::firmware::Ros2CorrectionSource::none
                                               : tclf::firmware::Ros2CorrectionSource::tf;
        break;
      case 'n':
        if (std::strlen(optarg) >= config.node_namespace.size()) return usage(stderr, 2);
        std::strcpy(config.node_namespace.data(), optarg);
        break;
      case 'p':
        loop_period_ms = std::atoi(optarg);
        break;
      case 'q':
        quiet_loop = true;
        break;
      case 'h':
        return usage(stdout, 0);
      default:
        return usage(stderr, 2);
    }
  }
  Outbox outbox;
  AnsweringSink sink(outbox);
  auto participant = Ros2Participant::create(config, sink, outbox);
  if (!participant) {
    std::fprintf(stderr, "tclf_ros2_test_node: %s\n", participant.error().text.data());
    return 1;
  }
  if (auto started = (*participant)->start(); !started) return 1;
  std::printf("ready domain=%d\n", config.domain_id);
  std::fflush(stdout);
  const double cpu0 = cpu_s();
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  std::uint64_t cycle = 0;
  for (auto next = std::chrono::steady_clock::now(); next < end;
       next += std::chrono::milliseconds(loop_period_ms)) {
    std::this_thread::sleep_until(next);
    if (quiet_loop) continue;
    // At ros2.odom_period_ms, as LoopFeed posts (the one schedule the participant follows).
    if (static_cast<std::int64_t>(cycle++) * loop_period_ms % config.odom_period_ms == 0) {
      OdometrySample o;
      o.stamp = ros_now();
      o.x_m = 0.001 * static_cast<double>(cycle);
      outbox.post_odometry(o);
    }
    if (cycle % static_cast<std::uint64_t>(1000 / loop_period_ms) == 1) {
      ControllerDiagnostics d;
      copy_text(d.state, "IDLE");
      copy_text(d.certificate, "uncertified");
      copy_text(d.drive_profile, "tclf");
      copy_text(d.drive_status, "ready");
      d.loop.period_ns = loop_period_ms * 1'000'000LL;
      d.loop.cycles = cycle;
      outbox.post_diagnostics(d);
    }
  }
  const double cpu = cpu_s() - cpu0;
  (*participant)->stop();
  const Ros2Stats s = (*participant)->stats();
  print_input("timed_path", s.timed_path);
  print_input("untimed_path", s.untimed_path);
  print_input("correction", s.correction);
  std::printf("published odom=%" PRIu64 " tf=%" PRIu64 " diagnostics=%" PRIu64 " results=%" PRIu64
              " failed=%" PRIu64 "\n",
              s.odom.published, s.tf.published, s.diagnostics.published, s.results.published,
              s.odom.failed + s.tf.failed + s.diagnostics.failed + s.results.failed);
  std::printf("sink paths=%" PRIu64 " corrections=%" PRIu64 "\n", sink.paths.load(),
              sink.corrections.load());
  std::printf("process cpu_s=%.3f over %.1f s (%.2f %% of one core) rss_kib=%ld wakeups=%" PRIu64
              "\n",
              cpu, seconds, 100.0 * cpu / seconds, rss_kib(), s.wakeups);
  return 0;
}
