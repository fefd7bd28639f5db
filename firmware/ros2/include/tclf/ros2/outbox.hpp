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

#include "tclf/firmware/reference/slot_exchange.hpp"
#include "tclf/ros2/messages.hpp"

namespace tclf::ros2 {

// The latest value of T from one writer to one reader: the firmware's SlotExchange (the triple
// buffer the loop's references and corrections use), one slot on the reader's side. Neither side
// waits; the reader sees whole values only, the newest one, once.
template <class T>
class LatestValue {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  // Writer side (e.g. the control loop).
  void post(const T& value) noexcept {
    exchange_.back() = value;
    exchange_.publish();
  }
  // Reader side: true and the newest value when one was posted since the last take.
  bool take(T& out) noexcept {
    const auto taken = exchange_.take(held_);
    if (!taken) return false;
    held_ = *taken;
    out = exchange_.slot(held_);
    return true;
  }

 private:
  using Exchange = firmware::SlotExchange<T, 1>;
  Exchange exchange_;
  typename Exchange::Index held_ = Exchange::reader_slot(0);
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
