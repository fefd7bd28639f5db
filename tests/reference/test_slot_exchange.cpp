// SlotExchange (slot_exchange.hpp) under a writer thread that publishes as fast as it can: the
// reader never sees a torn slot (every word of a slot carries the same stamp), stamps only
// increase, and the reader's own slots are never written.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "tclf/firmware/reference/reference_channel.hpp"
#include "tclf/firmware/reference/slot_exchange.hpp"
#include "test_scale.hpp"

namespace tclf::firmware {
namespace {

// 32 KB per slot: a copy takes long enough for a missing hand-off to show as a torn read.
struct Pattern {
  std::array<std::uint64_t, 4096> words{};
};

template <std::size_t R>
void expect_no_torn_read(int takes_wanted) {
  auto exchange = std::make_unique<SlotExchange<Pattern, R>>();
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    for (std::uint64_t stamp = 1; !stop.load(std::memory_order_relaxed); ++stamp) {
      Pattern& p = exchange->back();
      for (std::uint64_t& w : p.words) w = stamp;
      exchange->publish();
      // On one CPU the reader runs only when the writer gives the CPU up (and vice versa
      // below): without the yields each take waited out a whole time slice.
      std::this_thread::yield();
    }
  });
  using Index = typename SlotExchange<Pattern, R>::Index;
  std::array<Index, R> held{};
  for (std::size_t k = 0; k < R; ++k) held[k] = SlotExchange<Pattern, R>::reader_slot(k);
  std::uint64_t last = 0;
  int takes = 0;
  int torn = 0;
  for (std::size_t k = 0; takes < takes_wanted; k = (k + 1) % R) {
    const auto taken = exchange->take(held[k]);
    if (!taken) {
      std::this_thread::yield();
      continue;
    }
    held[k] = *taken;
    const Pattern& p = exchange->slot(held[k]);
    const std::uint64_t stamp = p.words[0];
    for (const std::uint64_t w : p.words) torn += w != stamp ? 1 : 0;
    // Read the slot twice: the writer must not write it while the reader holds it.
    for (const std::uint64_t w : p.words) torn += w != stamp ? 1 : 0;
    EXPECT_GT(stamp, last) << "an older publication after a newer one";
    last = stamp;
    ++takes;
  }
  stop.store(true);
  writer.join();
  EXPECT_EQ(torn, 0) << "words of a slot from different publications";
}

TEST(SlotExchange, TripleBufferNeverTearsUnderAConcurrentWriter) {
  expect_no_torn_read<1>(tclf::test::scaled(5'000, 500));
}

TEST(SlotExchange, TheReferencesTwoReaderSlotsAreNeverWrittenWhileHeld) {
  expect_no_torn_read<2>(tclf::test::scaled(5'000, 500));
}

TEST(SlotExchange, NothingToTakeUntilPublishedAndTheNewestWins) {
  SlotExchange<int> exchange;
  const auto reader = SlotExchange<int>::reader_slot(0);
  EXPECT_FALSE(exchange.take(reader));
  EXPECT_FALSE(exchange.pending());
  exchange.back() = 1;
  exchange.publish();
  exchange.back() = 2;
  exchange.publish();  // replaces 1, not yet taken
  EXPECT_TRUE(exchange.pending());
  const auto taken = exchange.take(reader);
  ASSERT_TRUE(taken);
  EXPECT_EQ(exchange.slot(*taken), 2);
  EXPECT_FALSE(exchange.pending());
  EXPECT_FALSE(exchange.take(*taken));
}

TEST(SlotExchange, TheChannelIsLockFreeAndItsSlotsAreValues) {
  EXPECT_TRUE(std::atomic<std::uint64_t>::is_always_lock_free);
  static_assert(std::is_trivially_copyable_v<ReferenceSlot>);
  static_assert(std::is_trivially_copyable_v<LoopSnapshot>);
  // Four reference slots of about 73 KB each: never on a thread's stack.
  EXPECT_GT(sizeof(ReferenceChannel), 4 * sizeof(RuntimeTrajectory));
}

}  // namespace
}  // namespace tclf::firmware
