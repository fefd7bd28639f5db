#pragma once
// systemd integration of tclf-controller (Type=notify, WatchdogSec=), through libsystemd's
// sd_notify(3) and sd_watchdog_enabled(3).
//
// DeadlineHeartbeat: a CycleObserver for ControlLoop::run(). On every cycle that met its deadline
// it stores the cycle's end time in an atomic, and counts the others: no system call, no lock, no
// heap (the real-time thread's only part in this).
// ServiceWatchdog: a normal-priority thread (start it before the loop goes SCHED_FIFO, so it
// inherits SCHED_OTHER) that sends READY=1 after the first cycle on time, then WATCHDOG=1 every
// WATCHDOG_USEC/4 while the last cycle on time is at most WATCHDOG_USEC/2 old; STATUS= when the
// loop falls behind or catches up, and STOPPING=1 when the stop is requested. A loop that hangs,
// starves or overruns every deadline stops the petting, and systemd kills and restarts the
// service after WatchdogSec=; the drives' own monitors of the controller bring the chair to a
// stop meanwhile.
#include <atomic>
#include <cstdint>
#include <thread>

#include "tclf/firmware/runner.hpp"
#include "tclf/hal/clock.hpp"

namespace tclf::firmware {

class DeadlineHeartbeat final : public CycleObserver {
 public:
  void on_cycle(const CycleTiming& timing) override {
    if (timing.overran) {
      overruns_.fetch_add(1, std::memory_order_relaxed);
    } else {
      last_on_time_ns_.store(timing.end_ns, std::memory_order_release);
    }
  }
  // End of the last cycle that met its deadline [ns, the loop's clock]; -1 before the first.
  [[nodiscard]] hal::TimeNs last_on_time_ns() const {
    return last_on_time_ns_.load(std::memory_order_acquire);
  }
  // Cycles that ended after their next deadline, since start.
  [[nodiscard]] std::uint64_t overruns() const { return overruns_.load(std::memory_order_relaxed); }

 private:
  std::atomic<hal::TimeNs> last_on_time_ns_{-1};
  std::atomic<std::uint64_t> overruns_{0};
  static_assert(std::atomic<hal::TimeNs>::is_always_lock_free);
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free);
};

// This process's link to its service manager: $NOTIFY_SOCKET (sd_notify(3) reads it on every
// send), and $WATCHDOG_USEC / $WATCHDOG_PID read once, at construction, by sd_watchdog_enabled(3).
// Without $NOTIFY_SOCKET every send is a no-op.
class ServiceNotifier {
 public:
  ServiceNotifier();

  [[nodiscard]] bool enabled() const { return enabled_; }
  // WatchdogSec= of the unit [µs] when it applies to this process; 0 = no watchdog.
  [[nodiscard]] std::uint64_t watchdog_usec() const { return watchdog_usec_; }
  // One datagram of newline-separated assignments ("READY=1", "WATCHDOG=1", "STOPPING=1",
  // "STATUS=..."); false if not sent.
  bool send(const char* state) const;

 private:
  bool enabled_ = false;
  std::uint64_t watchdog_usec_ = 0;
};

class ServiceWatchdog {
 public:
  // stop_requested (optional): the flag the loop's run() stops on; when it turns true the thread
  // sends STOPPING=1 and keeps petting through the controlled stop.
  ServiceWatchdog(const ServiceNotifier& notifier, const DeadlineHeartbeat& heartbeat,
                  const hal::Clock& clock, const std::atomic<bool>* stop_requested = nullptr)
      : notifier_(notifier),
        heartbeat_(heartbeat),
        clock_(clock),
        stop_requested_(stop_requested) {}
  ~ServiceWatchdog() { stop(); }
  ServiceWatchdog(const ServiceWatchdog&) = delete;
  ServiceWatchdog& operator=(const ServiceWatchdog&) = delete;

  // Starts the thread when the notifier is enabled (no-op otherwise).
  void start();
  void stop();
  [[nodiscard]] std::uint64_t pets() const { return pets_.load(); }
  [[nodiscard]] bool ready_sent() const { return ready_.load(); }

 private:
  void run();
  void check(hal::TimeNs fresh_ns);

  const ServiceNotifier& notifier_;
  const DeadlineHeartbeat& heartbeat_;
  const hal::Clock& clock_;
  const std::atomic<bool>* stop_requested_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> ready_{false};
  std::atomic<std::uint64_t> pets_{0};
  bool late_ = false;      // the thread's own: STATUS= says it once per change
  bool stopping_ = false;  // STOPPING=1 sent
  std::thread thread_;
};

}  // namespace tclf::firmware
