// tclf-controller as a systemd service: the sd_notify(3) datagrams the watchdog thread sends
// through libsystemd to $NOTIFY_SOCKET (READY=1 after the first cycle on time; WATCHDOG=1 only
// while cycles meet their deadlines; none before the first; STATUS= when the loop falls behind
// and catches up; STOPPING=1 once the stop is requested), the heartbeat's cycles allocate
// nothing, and the journal's "<N>" priority prefix only when stderr is $JOURNAL_STREAM.
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "tclf/firmware/service_log.hpp"
#include "tclf/firmware/service_notify.hpp"
#include "tclf/hal/monotonic_clock.hpp"

namespace tclf::firmware {
namespace {

using namespace std::chrono_literals;

// A datagram socket standing in for systemd's notify socket, at a fresh path, named by
// $NOTIFY_SOCKET while it lives (sd_notify(3) reads the variable on every send).
class FakeNotifySocket {
 public:
  FakeNotifySocket() {
    dir_ = "/tmp/tclf-notify.XXXXXX";
    EXPECT_NE(mkdtemp(dir_.data()), nullptr);
    path_ = dir_ + "/notify";
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    path_.copy(address.sun_path, sizeof address.sun_path - 1);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address), 0);
    ::setenv("NOTIFY_SOCKET", path_.c_str(), 1);
  }
  ~FakeNotifySocket() {
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    ::close(fd_);
    ::unlink(path_.c_str());
    ::rmdir(dir_.c_str());
  }
  FakeNotifySocket(const FakeNotifySocket&) = delete;
  FakeNotifySocket& operator=(const FakeNotifySocket&) = delete;

  // Every assignment ("READY=1", "STATUS=...") of the datagrams that arrive within `wait`, in
  // order; a datagram holds one or more, newline-separated.
  std::vector<std::string> receive(std::chrono::milliseconds wait) const {
    std::vector<std::string> got;
    const auto until = std::chrono::steady_clock::now() + wait;
    while (std::chrono::steady_clock::now() < until) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 5) == 1) {
        char buffer[512];
        const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
        std::istringstream datagram(std::string(buffer, static_cast<std::size_t>(n > 0 ? n : 0)));
        for (std::string line; std::getline(datagram, line);) got.push_back(line);
      }
    }
    return got;
  }

 private:
  std::string dir_, path_;
  int fd_ = -1;
};

int count(const std::vector<std::string>& messages, const std::string& what) {
  int n = 0;
  for (const auto& m : messages) n += m == what ? 1 : 0;
  return n;
}

int count_starting(const std::vector<std::string>& messages, const std::string& prefix) {
  int n = 0;
  for (const auto& m : messages) n += m.starts_with(prefix) ? 1 : 0;
  return n;
}

// The loop's part, as ControlLoop::run() calls it: one cycle every 10 ms, on time or late.
void cycles(DeadlineHeartbeat& heartbeat, const hal::Clock& clock, bool overran,
            std::chrono::milliseconds duration) {
  const auto until = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < until) {
    CycleTiming timing;
    timing.end_ns = clock.now_ns();
    timing.overran = overran;
    heartbeat.on_cycle(timing);
    std::this_thread::sleep_for(10ms);
  }
}

// WatchdogSec=200ms: the thread checks every 50 ms and pets while the last cycle on time is at
// most 100 ms old.
TEST(ServiceWatchdog, ReadyAfterTheFirstCycleOnTimeAndPetsOnlyWhileDeadlinesAreMet) {
  FakeNotifySocket systemd;
  ::setenv("WATCHDOG_USEC", "200000", 1);
  ::unsetenv("WATCHDOG_PID");
  const ServiceNotifier notifier;
  ASSERT_TRUE(notifier.enabled());
  ASSERT_EQ(notifier.watchdog_usec(), 200'000U);

  hal::MonotonicClock clock;
  DeadlineHeartbeat heartbeat;
  ServiceWatchdog watchdog(notifier, heartbeat, clock);
  watchdog.start();
  // No cycle yet (start-up): neither ready nor alive.
  EXPECT_TRUE(systemd.receive(200ms).empty());

  std::thread loop([&] { cycles(heartbeat, clock, false, 400ms); });
  const std::vector<std::string> running = systemd.receive(400ms);
  loop.join();
  ASSERT_FALSE(running.empty());
  EXPECT_EQ(running.front(), "READY=1");
  EXPECT_EQ(count(running, "READY=1"), 1);
  EXPECT_EQ(count_starting(running, "STATUS=Running"), 1);
  EXPECT_GE(count(running, "WATCHDOG=1"), 2);

  // Every deadline missed: after the last on-time cycle ages past WATCHDOG_USEC/2 (+ one check),
  // no more petting, so systemd would kill the service after WatchdogSec; STATUS= says why.
  std::thread late([&] { cycles(heartbeat, clock, true, 550ms); });
  const std::vector<std::string> falling_behind = systemd.receive(250ms);
  const std::vector<std::string> overrunning = systemd.receive(300ms);
  late.join();
  EXPECT_EQ(count(overrunning, "WATCHDOG=1"), 0);
  EXPECT_EQ(count_starting(falling_behind, "STATUS=Late: no control cycle on time for ") +
                count_starting(overrunning, "STATUS=Late: no control cycle on time for "),
            1);
  EXPECT_GT(heartbeat.overruns(), 0U);

  // Back on time: petting resumes.
  std::thread again([&] { cycles(heartbeat, clock, false, 300ms); });
  const std::vector<std::string> recovered = systemd.receive(300ms);
  again.join();
  EXPECT_GE(count(recovered, "WATCHDOG=1"), 1);
  EXPECT_EQ(count(recovered, "READY=1"), 0);
  EXPECT_EQ(count_starting(recovered,
                           "STATUS=Running: the control cycles meet their deadlines "
                           "again"),
            1);
  watchdog.stop();
}

// SIGTERM sets the loop's stop flag: STOPPING=1 once, and the petting goes on through the
// controlled stop (the loop still cycles on time while it ramps to rest).
TEST(ServiceWatchdog, StoppingOnceWhenTheStopIsRequested) {
  FakeNotifySocket systemd;
  ::setenv("WATCHDOG_USEC", "200000", 1);
  const ServiceNotifier notifier;
  hal::MonotonicClock clock;
  DeadlineHeartbeat heartbeat;
  std::atomic<bool> stop_requested{false};
  ServiceWatchdog watchdog(notifier, heartbeat, clock, &stop_requested);
  watchdog.start();
  std::thread loop([&] { cycles(heartbeat, clock, false, 400ms); });
  const std::vector<std::string> before = systemd.receive(150ms);
  stop_requested.store(true);
  const std::vector<std::string> stopping = systemd.receive(250ms);
  loop.join();
  watchdog.stop();
  const std::vector<std::string> after = systemd.receive(20ms);
  EXPECT_EQ(count(before, "STOPPING=1"), 0);
  EXPECT_EQ(count(stopping, "STOPPING=1"), 1);
  EXPECT_GE(count(stopping, "WATCHDOG=1"), 1);
  EXPECT_EQ(count(after, "STOPPING=1"), 0);
}

// A loop that returns without the flag (a stop from inside) still says STOPPING=1 at stop().
TEST(ServiceWatchdog, StoppingAtStopWithoutAFlag) {
  FakeNotifySocket systemd;
  const ServiceNotifier notifier;
  hal::MonotonicClock clock;
  DeadlineHeartbeat heartbeat;
  ServiceWatchdog watchdog(notifier, heartbeat, clock);
  watchdog.start();
  watchdog.stop();
  EXPECT_EQ(count(systemd.receive(20ms), "STOPPING=1"), 1);
}

TEST(ServiceWatchdog, WithoutNotifySocketNothingStarts) {
  ::unsetenv("NOTIFY_SOCKET");
  const ServiceNotifier notifier;
  EXPECT_FALSE(notifier.enabled());
  EXPECT_FALSE(notifier.send("READY=1"));
}

TEST(ServiceWatchdog, WatchdogForAnotherProcessIsIgnored) {
  FakeNotifySocket systemd;
  ::setenv("WATCHDOG_USEC", "1000000", 1);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid() + 1).c_str(), 1);
  const ServiceNotifier notifier;
  EXPECT_TRUE(notifier.enabled());
  EXPECT_EQ(notifier.watchdog_usec(), 0U);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  EXPECT_EQ(ServiceNotifier().watchdog_usec(), 1'000'000U);
}

TEST(DeadlineHeartbeat, CyclesAllocateNothing) {
  DeadlineHeartbeat heartbeat;
  CycleObserver& observer = heartbeat;
  tclf::test::AllocationCounter counter;
  for (int i = 0; i < 100'000; ++i) {
    CycleTiming timing;
    timing.end_ns = i;
    timing.overran = (i % 7) == 0;
    observer.on_cycle(timing);
  }
  EXPECT_EQ(counter.count(), 0U);
  EXPECT_EQ(heartbeat.last_on_time_ns(), 99'999 - (99'999 % 7 == 0 ? 1 : 0));
  EXPECT_EQ(heartbeat.overruns(), (99'999U / 7) + 1);
}

// log_line in a child whose stderr is `file`, with JOURNAL_STREAM naming it or not.
std::string logged(bool journal) {
  char path[] = "/tmp/tclf-journal.XXXXXX";
  const int fd = ::mkstemp(path);
  const pid_t child = ::fork();
  if (child == 0) {
    ::dup2(fd, 2);
    struct stat st {};
    ::fstat(2, &st);
    const std::string stream = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
    if (journal) {
      ::setenv("JOURNAL_STREAM", stream.c_str(), 1);
    } else {
      ::setenv("JOURNAL_STREAM", "1:2", 1);  // another file: a terminal or a pipe, not the journal
    }
    log_line(LogPriority::warning, "tclf-controller: warning: %s", "PM QoS");
    log_line(LogPriority::err, "tclf-controller: %d", 3);
    std::_Exit(0);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ::close(fd);
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  ::unlink(path);
  return text.str();
}

TEST(ServiceLog, PriorityPrefixesOnlyWhenStderrIsTheJournal) {
  EXPECT_EQ(logged(true), "<4>tclf-controller: warning: PM QoS\n<3>tclf-controller: 3\n");
  EXPECT_EQ(logged(false), "tclf-controller: warning: PM QoS\ntclf-controller: 3\n");
}

}  // namespace
}  // namespace tclf::firmware
