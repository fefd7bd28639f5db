#include "tclf/firmware/runner.hpp"

#include <fcntl.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace tclf::firmware {

PeriodicRunner::PeriodicRunner(hal::Clock& clock, std::int64_t period_ns)
    : clock_(&clock), period_ns_(period_ns > 0 ? period_ns : 1) {}

void PeriodicRunner::start() { deadline_ns_ = clock_->now_ns() + period_ns_; }

void PeriodicRunner::wait() {
  // Nothing between the sleep and the clock read: that gap is the wake-up latency measured.
  clock_->sleep_until_ns(deadline_ns_);
  const hal::TimeNs woke_ns = clock_->now_ns();
  timing_ = CycleTiming{};
  timing_.index = cycles_;
  timing_.deadline_ns = deadline_ns_;
  timing_.woke_ns = woke_ns;
}

void PeriodicRunner::finish(CycleObserver* observer) {
  timing_.end_ns = clock_->now_ns();
  ++cycles_;
  deadline_ns_ += period_ns_;
  if (timing_.end_ns > deadline_ns_) {
    // Overran into the next period: drop every deadline at or before the end, so the next cycle
    // starts on the period grid, after a real sleep, instead of a burst of late cycles.
    timing_.overran = true;
    ++overruns_;
    ++overruns_in_row_;
    while (deadline_ns_ <= timing_.end_ns) {
      deadline_ns_ += period_ns_;
      ++timing_.skipped_periods;
    }
    skipped_periods_ += timing_.skipped_periods;
  } else {
    overruns_in_row_ = 0;
  }
  timing_.overruns_in_row = overruns_in_row_;
  if (observer != nullptr) observer->on_cycle(timing_);
}

namespace {

// The failed call and its errno, read before anything else can change it.
std::string errno_text(const std::string& call, int error) {
  return call + ": " + std::strerror(error);
}

// Touch the stack the loop will use, so that no first-touch page fault lands in a cycle (with
// MCL_FUTURE the pages then stay resident).
[[gnu::noinline]] void prefault_stack() {
  constexpr std::size_t kBytes = 512 * 1024;
  unsigned char stack[kBytes];
  std::memset(stack, 0, kBytes);
  asm volatile("" : : "r"(stack) : "memory");  // keep the writes
}

using StepResult = RealTimeSetup::StepResult;

// Each step of RealTimeSetup::apply: what it asked for, whether it was granted, and the detail a
// person can act on when it was not.
StepResult lock_memory_step(bool requested) {
  StepResult lock;
  lock.requested = requested;
  if (!lock.requested) return lock;
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    prefault_stack();
    lock.ok = true;
    lock.detail = "ok: mlockall(MCL_CURRENT | MCL_FUTURE), 512 KiB of stack prefaulted";
  } else {
    lock.detail = "not permitted: " + errno_text("mlockall", errno) +
                  "; page faults may delay the loop (grant CAP_IPC_LOCK or "
                  "LimitMEMLOCK=infinity)";
  }
  return lock;
}

StepResult timer_slack_step(std::uint64_t timer_slack_ns) {
  StepResult slack;
  slack.requested = timer_slack_ns > 0;
  if (!slack.requested) return slack;
  if (::prctl(PR_SET_TIMERSLACK, static_cast<unsigned long>(timer_slack_ns), 0, 0, 0) == 0) {
    slack.ok = true;
    slack.detail = "ok: timer slack " + std::to_string(timer_slack_ns) + " ns";
  } else {
    slack.detail = "failed: " + errno_text("prctl(PR_SET_TIMERSLACK)", errno) +
                   "; sleeps may end up to 50 µs late without SCHED_FIFO";
  }
  return slack;
}

StepResult affinity_step(std::int32_t cpu) {
  StepResult pin;
  pin.requested = cpu >= 0;
  if (!pin.requested) return pin;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(static_cast<std::size_t>(cpu), &set);
  if (::sched_setaffinity(0, sizeof set, &set) == 0) {
    pin.ok = true;
    pin.detail = "ok: pinned to CPU " + std::to_string(cpu);
  } else {
    pin.detail = "failed: " + errno_text("sched_setaffinity", errno) + " for CPU " +
                 std::to_string(cpu) + "; running on any CPU ([loop] cpu)";
  }
  return pin;
}

// Documentation/power/pm_qos_interface: the request holds while the file stays open; fd gets it.
StepResult pm_qos_step(std::int32_t latency_us, int& fd_out) {
  StepResult qos;
  qos.requested = latency_us >= 0;
  if (!qos.requested) return qos;
  const int fd = ::open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
  const std::int32_t value = latency_us;
  if (fd < 0) {
    qos.detail = "not permitted: " + errno_text("open /dev/cpu_dma_latency", errno) +
                 "; idle CPUs may sleep deeply and wake late (run as root or grant write "
                 "access to /dev/cpu_dma_latency)";
  } else if (::write(fd, &value, sizeof value) != static_cast<ssize_t>(sizeof value)) {
    qos.detail = "failed: " + errno_text("write /dev/cpu_dma_latency", errno);
    (void)::close(fd);
  } else {
    fd_out = fd;
    qos.ok = true;
    qos.detail = "ok: /dev/cpu_dma_latency " + std::to_string(value) + " µs held";
  }
  return qos;
}

StepResult fifo_step(std::int32_t rt_priority) {
  StepResult rt;
  rt.requested = rt_priority > 0;
  if (!rt.requested) return rt;
  sched_param param{};
  param.sched_priority = rt_priority;
  if (::sched_setscheduler(0, SCHED_FIFO, &param) == 0) {
    rt.ok = true;
    rt.detail = "ok: SCHED_FIFO priority " + std::to_string(rt_priority);
  } else {
    const int error = errno;
    rt.detail =
        "not permitted: " +
        errno_text("sched_setscheduler(SCHED_FIFO, " + std::to_string(rt_priority) + ")", error) +
        "; running with normal scheduling (run as root, grant CAP_SYS_NICE or raise "
        "RLIMIT_RTPRIO)";
  }
  return rt;
}

}  // namespace

RealTimeSetup RealTimeSetup::apply(const RealTimeRequest& request) {
  RealTimeSetup setup;
  setup.steps_[lock_memory] = lock_memory_step(request.lock_memory);
  setup.steps_[timer_slack] = timer_slack_step(request.timer_slack_ns);
  setup.steps_[affinity] = affinity_step(request.cpu);
  setup.steps_[pm_qos] = pm_qos_step(request.pm_qos_latency_us, setup.pm_qos_fd_);
  setup.steps_[fifo] = fifo_step(request.rt_priority);
  return setup;
}

RealTimeSetup::RealTimeSetup(RealTimeSetup&& other) noexcept
    : steps_(std::move(other.steps_)), pm_qos_fd_(std::exchange(other.pm_qos_fd_, -1)) {}

RealTimeSetup& RealTimeSetup::operator=(RealTimeSetup&& other) noexcept {
  if (this != &other) {
    if (pm_qos_fd_ >= 0) ::close(pm_qos_fd_);
    steps_ = std::move(other.steps_);
    pm_qos_fd_ = std::exchange(other.pm_qos_fd_, -1);
  }
  return *this;
}

RealTimeSetup::~RealTimeSetup() {
  if (pm_qos_fd_ >= 0) ::close(pm_qos_fd_);
}

const char* RealTimeSetup::name(Step step) {
  switch (step) {
    case lock_memory:
      return "memory lock";
    case timer_slack:
      return "timer slack";
    case affinity:
      return "CPU affinity";
    case pm_qos:
      return "PM QoS";
    case fifo:
      return "SCHED_FIFO";
    case kSteps:
      break;
  }
  return "?";
}

void keep_helpers_off_cpu(std::int32_t cpu) {
  if (cpu < 0) return;
  cpu_set_t set;
  if (::sched_getaffinity(0, sizeof set, &set) != 0) return;
  CPU_CLR(static_cast<std::size_t>(cpu), &set);
  if (CPU_COUNT(&set) > 0) (void)::sched_setaffinity(0, sizeof set, &set);
}

}  // namespace tclf::firmware
