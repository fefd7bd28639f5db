#pragma once
// From the firmware to the transport's thread, never the other way into the loop: the control
// loop posts its latest odometry and diagnostics (wait-free, no allocation, no system call), and
// whoever decides a request posts its result. The transport's thread takes them when it
// publishes. Nothing here calls DDS.
#include <array>
#include <atomic>
#include <boost/lockfree/queue.hpp>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "tclf/ros2/messages.hpp"

namespace tclf::ros2 {

// Latest-value hand-over between one writer and one reader: three slots, the writer fills its
// own and swaps it with the middle one; the reader swaps the middle one with its own when the
// writer has put a new value there. Neither side waits, and each slot is touched by one side at
// a time (no torn reads, no data race).
template <class T>
class LatestValue {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  // Writer side (e.g. the control loop).
  void post(const T& value) noexcept {
    slots_[back_] = value;
    const std::uint8_t previous =
        middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel);
    back_ = previous & kIndex;
  }
  // Reader side: true and the newest value when one was posted since the last take.
  bool take(T& out) noexcept {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    const std::uint8_t previous = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = previous & kIndex;
    out = slots_[front_];
    return true;
  }

 private:
  static constexpr std::uint8_t kIndex = 0x03;
  static constexpr std::uint8_t kFresh = 0x04;
  std::array<T, 3> slots_{};
  std::uint8_t back_ = 0;                // writer's slot
  std::uint8_t front_ = 1;               // reader's slot
  std::atomic<std::uint8_t> middle_{2};  // the slot in between, and whether it is fresh
};

inline constexpr std::size_t kResultQueueCapacity = 32;

class Outbox {
 public:
  // Control-loop side: wait-free, allocation-free.
  void post_odometry(const OdometrySample& sample) noexcept { odometry_.post(sample); }
  void post_diagnostics(const ControllerDiagnostics& report) noexcept { diagnostics_.post(report); }
  // Any thread (lock-free, several producers allowed). False, and counted, when the queue is full.
  bool post_result(const RequestResult& result) noexcept {
    if (results_.push(result)) return true;
    results_dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }

  // Transport side.
  bool take_odometry(OdometrySample& out) noexcept { return odometry_.take(out); }
  bool take_diagnostics(ControllerDiagnostics& out) noexcept { return diagnostics_.take(out); }
  bool take_result(RequestResult& out) noexcept { return results_.pop(out); }
  [[nodiscard]] std::uint64_t results_dropped() const noexcept {
    return results_dropped_.load(std::memory_order_relaxed);
  }

 private:
  LatestValue<OdometrySample> odometry_;
  LatestValue<ControllerDiagnostics> diagnostics_;
  boost::lockfree::queue<RequestResult, boost::lockfree::capacity<kResultQueueCapacity>> results_;
  std::atomic<std::uint64_t> results_dropped_{0};
};

}  // namespace tclf::ros2
