#include "tclf/firmware/service_notify.hpp"

#include <pthread.h>
#include <systemd/sd-daemon.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>

namespace tclf::firmware {

ServiceNotifier::ServiceNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  enabled_ = socket != nullptr && *socket != '\0';
  // > 0: WATCHDOG_USEC is set and WATCHDOG_PID, if set, is this process (sd_watchdog_enabled(3)).
  std::uint64_t usec = 0;
  if (enabled_ && sd_watchdog_enabled(0, &usec) > 0) watchdog_usec_ = usec;
}

bool ServiceNotifier::send(const char* state) const { return enabled_ && sd_notify(0, state) > 0; }

void ServiceWatchdog::start() {
  if (!notifier_.enabled() || thread_.joinable()) return;
  stop_.store(false);
  thread_ = std::thread([this] { run(); });
  (void)pthread_setname_np(thread_.native_handle(), "tclf-watchdog");
}

// The thread is gone after the join: its flags are this thread's to read. A loop that ended
// without stop_requested (a stop from inside) still says STOPPING=1 before the process exits.
void ServiceWatchdog::stop() {
  stop_.store(true);
  if (!thread_.joinable()) return;
  thread_.join();
  if (!stopping_) stopping_ = notifier_.send("STOPPING=1");
}

// Checks every WATCHDOG_USEC/4 (20 ms without a watchdog, for READY=1): systemd's own advice is
// to pet at half the interval; a quarter leaves room for this thread being late. Without a
// watchdog, a loop with no cycle on time for 500 ms is reported late in STATUS= only.
void ServiceWatchdog::run() {
  const std::uint64_t watchdog_us = notifier_.watchdog_usec();
  const auto step = std::chrono::microseconds(
      watchdog_us > 0 ? std::max<std::uint64_t>(watchdog_us / 4, 1000) : 20'000);
  const hal::TimeNs fresh_ns =
      watchdog_us > 0 ? static_cast<hal::TimeNs>(watchdog_us) * 1000 / 2 : 500'000'000;
  while (!stop_.load()) {
    check(fresh_ns);
    std::this_thread::sleep_for(step);
  }
}

void ServiceWatchdog::check(hal::TimeNs fresh_ns) {
  if (!stopping_ && stop_requested_ != nullptr && stop_requested_->load()) {
    stopping_ = notifier_.send("STOPPING=1\nSTATUS=Stopping: ramping to rest, then exit");
  }
  const hal::TimeNs last = heartbeat_.last_on_time_ns();
  if (last < 0) return;  // no cycle on time yet: neither ready nor alive
  if (!ready_.load()) {
    if (!notifier_.send("READY=1\nSTATUS=Running: the control cycles meet their deadlines")) return;
    ready_.store(true);
  }
  const hal::TimeNs age_ns = clock_.now_ns() - last;
  const bool late = age_ns > fresh_ns;
  if (late != late_ && !stopping_) {
    char status[160];
    const auto overruns = static_cast<unsigned long long>(heartbeat_.overruns());
    if (late) {
      std::snprintf(status, sizeof status,
                    "STATUS=Late: no control cycle on time for %lld ms (%llu overruns), "
                    "watchdog not petted",
                    static_cast<long long>(age_ns / 1'000'000), overruns);
    } else {
      std::snprintf(status, sizeof status,
                    "STATUS=Running: the control cycles meet their deadlines again (%llu overruns)",
                    overruns);
    }
    (void)notifier_.send(status);
  }
  late_ = late;
  if (!late && notifier_.watchdog_usec() > 0 && notifier_.send("WATCHDOG=1")) pets_.fetch_add(1);
}

}  // namespace tclf::firmware
