// SocketCanBus against a real vcan0 (CTest label vcan). Run under tools/with-vcan (user-mode Linux
// where the host kernel has no CAN); without vcan0 every test skips, which tools/ci/vcan.sh
// treats as a failure. The tests change vcan0 with ip/tc (needs root) and restore it afterwards.
#include <gtest/gtest.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "start_loop.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/socketcan_bus.hpp"
#include "tclf/protocol/protocol.hpp"

namespace tclf::hal {
namespace {

constexpr TimeNs kMs = 1'000'000;
constexpr const char* kInterface = "vcan0";

int sh(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

bool have_vcan0() {
  if (if_nametoindex(kInterface) == 0) {
    return false;
  }
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) {
    return false;
  }
  ::close(fd);
  return true;
}

CanFrame counter_frame(std::uint32_t id, std::uint32_t counter) {
  CanFrame frame;
  frame.id = id;
  frame.dlc = 4;
  for (std::size_t i = 0; i < 4; ++i) {
    frame.data[i] = static_cast<std::uint8_t>(counter >> (8 * i));
  }
  return frame;
}

std::uint32_t counter_of(const CanFrame& frame) {
  std::uint32_t counter = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    counter |= static_cast<std::uint32_t>(frame.data[i]) << (8 * i);
  }
  return counter;
}

SocketCanConfig vcan_config() {
  SocketCanConfig config;
  EXPECT_TRUE(config.set_interface(kInterface));
  config.reopen_backoff_min_ns = 5 * kMs;
  config.reopen_backoff_max_ns = 100 * kMs;
  return config;
}

// Everything that is queued, until nothing comes for timeout_ns.
std::vector<CanFrame> drain(SocketCanBus& bus, TimeNs timeout_ns = 50 * kMs) {
  std::vector<CanFrame> frames;
  CanFrame frame;
  while (bus.receive(frame, timeout_ns).ok()) {
    frames.push_back(frame);
  }
  return frames;
}

class SocketCanVcan : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!have_vcan0()) {
      GTEST_SKIP() << "no vcan0 (or no CAN in this kernel): run under tools/with-vcan";
    }
    if (geteuid() != 0) {
      GTEST_SKIP() << "these tests change vcan0 with ip/tc: run as root (tools/with-vcan does)";
    }
    touches_vcan0_ = true;
  }
  void TearDown() override {
    if (!touches_vcan0_) {
      return;
    }
    // Leave vcan0 as the next test (and the next suite) expects it, whatever happened here.
    // One shell: every process start costs ~0.3 s in user-mode Linux.
    (void)sh(
        "ip link show vcan0 >/dev/null 2>&1 || ip link add dev vcan0 type vcan; "
        "tc qdisc del dev vcan0 root >/dev/null 2>&1; "
        "ip link set vcan0 txqueuelen 1000; ip link set up vcan0");
  }

  bool touches_vcan0_ = false;

  // Call service() on each bus until none is down (or 5 s pass); true when all are up.
  static bool service_until_up(std::initializer_list<SocketCanBus*> buses) {
    MonotonicClock clock;
    const TimeNs give_up = clock.now_ns() + 5'000 * kMs;
    while (clock.now_ns() < give_up) {
      bool all_up = true;
      for (SocketCanBus* bus : buses) {
        bus->service(clock.now_ns());
        all_up = all_up && bus->stats().bus_state != BusState::down;
      }
      if (all_up) {
        return true;
      }
      clock.sleep_until_ns(clock.now_ns() + 1 * kMs);
    }
    return false;
  }
};

TEST_F(SocketCanVcan, SendsAndReceivesWithMonotonicTimestamps) {
  auto a = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(a.has_value()) << a.error().message();
  auto b = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(b.has_value()) << b.error().message();
  EXPECT_EQ(a->stats().bus_state, BusState::error_active);

  const TimeNs before_ns = monotonic_now_ns();
  ASSERT_TRUE(a->send(counter_frame(0x123, 42)).ok());
  const TimeNs after_ns = monotonic_now_ns();
  CanFrame frame;
  ASSERT_TRUE(b->receive(frame, 1'000 * kMs).ok());
  EXPECT_EQ(frame.id, 0x123U);
  EXPECT_EQ(counter_of(frame), 42U);
  // The kernel stamped it between send and return, on the monotonic clock (5 ms for the offset
  // between the realtime and monotonic clocks, which jitters in user-mode Linux).
  EXPECT_GE(frame.rx_time_ns, before_ns - 5 * kMs);
  EXPECT_LE(frame.rx_time_ns, after_ns + 5 * kMs);

  // The stamp is the arrival time, not the read time: read it 200 ms later.
  CanFrame extended = counter_frame(0x1234567, 7);
  extended.extended = true;
  ASSERT_TRUE(a->send(extended).ok());
  const TimeNs sent_ns = monotonic_now_ns();
  MonotonicClock().sleep_until_ns(sent_ns + 200 * kMs);
  ASSERT_TRUE(b->receive(frame, 1'000 * kMs).ok());
  EXPECT_TRUE(frame.extended);
  EXPECT_EQ(frame.id, 0x1234567U);
  EXPECT_LT(frame.rx_time_ns, sent_ns + 100 * kMs);

  CanFrame rtr;
  rtr.id = 0x55;
  rtr.rtr = true;
  ASSERT_TRUE(a->send(rtr).ok());
  ASSERT_TRUE(b->receive(frame, 1'000 * kMs).ok());
  EXPECT_TRUE(frame.rtr);

  EXPECT_EQ(a->stats().frames_out, 3U);
  EXPECT_EQ(b->stats().frames_in, 3U);
  EXPECT_EQ(b->receive(frame, 0).status, IoStatus::would_block);
}

TEST_F(SocketCanVcan, FiltersFromTheConfig) {
  auto a = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(a.has_value()) << a.error().message();
  SocketCanConfig filtered = vcan_config();
  ASSERT_TRUE(filtered.add_filter({0x100, 0x7F0, false}));
  ASSERT_TRUE(filtered.add_filter({0x18FF0000, 0x1FFF0000, true}));
  auto b = SocketCanBus::open(filtered);
  ASSERT_TRUE(b.has_value()) << b.error().message();

  ASSERT_TRUE(a->send(counter_frame(0x105, 1)).ok());
  ASSERT_TRUE(a->send(counter_frame(0x205, 2)).ok());
  CanFrame ext_same_bits = counter_frame(0x105, 3);  // same bits, extended: filtered out
  ext_same_bits.extended = true;
  ASSERT_TRUE(a->send(ext_same_bits).ok());
  CanFrame ext_match = counter_frame(0x18FF1234, 4);
  ext_match.extended = true;
  ASSERT_TRUE(a->send(ext_match).ok());

  const auto frames = drain(*b);
  ASSERT_EQ(frames.size(), 2U);
  EXPECT_EQ(counter_of(frames[0]), 1U);
  EXPECT_EQ(counter_of(frames[1]), 4U);
}

TEST_F(SocketCanVcan, ErrorFramesOnTheWireSetTheBusState) {
  // vcan carries error frames sent by a raw socket to receivers with CAN_RAW_ERR_FILTER set
  // (verified here): the injector plays the CAN controller driver.
  auto b = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(b.has_value()) << b.error().message();
  auto a = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(a.has_value()) << a.error().message();
  const int injector = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(injector, 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex(kInterface));
  ASSERT_EQ(bind(injector, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
  auto inject = [&](std::uint32_t class_bits, std::uint8_t crtl) {
    can_frame raw{};
    raw.can_id = CAN_ERR_FLAG | class_bits;
    raw.len = CAN_ERR_DLC;
    raw.data[1] = crtl;
    ASSERT_EQ(::write(injector, &raw, CAN_MTU), static_cast<ssize_t>(CAN_MTU));
  };
  CanFrame frame;

  inject(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_WARNING);
  EXPECT_EQ(b->receive(frame, 50 * kMs).status, IoStatus::would_block);  // consumed, not returned
  EXPECT_EQ(b->stats().bus_state, BusState::error_warning);
  inject(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE);
  EXPECT_EQ(b->receive(frame, 50 * kMs).status, IoStatus::would_block);
  EXPECT_EQ(b->stats().bus_state, BusState::error_passive);
  inject(CAN_ERR_BUSOFF, 0);
  EXPECT_EQ(b->receive(frame, 50 * kMs).status, IoStatus::would_block);
  EXPECT_EQ(b->stats().bus_state, BusState::bus_off);
  inject(CAN_ERR_RESTARTED, 0);
  ASSERT_TRUE(a->send(counter_frame(0x10, 5)).ok());
  ASSERT_TRUE(b->receive(frame, 1'000 * kMs).ok());  // data behind an error frame still comes
  EXPECT_EQ(counter_of(frame), 5U);
  EXPECT_EQ(b->stats().bus_state, BusState::error_active);
  EXPECT_EQ(b->stats().error_frames, 4U);
  ::close(injector);
}

TEST_F(SocketCanVcan, ReceiveOverflowIsCountedFromSoRxqOvfl) {
  auto a = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(a.has_value()) << a.error().message();
  SocketCanConfig small = vcan_config();
  small.receive_buffer_bytes = 4096;  // a few frames' worth of skbs
  auto b = SocketCanBus::open(small);
  ASSERT_TRUE(b.has_value()) << b.error().message();
  constexpr std::uint32_t kFrames = 500;
  for (std::uint32_t i = 0; i < kFrames; ++i) {
    ASSERT_TRUE(a->send(counter_frame(0x77, i)).ok());
  }
  auto frames = drain(*b);
  // The kernel stamps each queued frame with the drop count at that moment, so the drops show
  // with the first frame that arrives after them.
  ASSERT_TRUE(a->send(counter_frame(0x77, kFrames)).ok());
  const auto last = drain(*b);
  ASSERT_EQ(last.size(), 1U);
  EXPECT_GT(b->stats().rx_overflow_drops, 0U);
  EXPECT_EQ(frames.size() + last.size() + b->stats().rx_overflow_drops, kFrames + 1);
}

// Traffic from a to b, 1 ms apart; `disrupt` runs at frame 50 and `restore` at frame 100.
void run_traffic_through_outage(SocketCanBus& a, SocketCanBus& b, const std::string& disrupt,
                                const std::string& restore) {
  MonotonicClock clock;
  std::vector<std::uint32_t> received;
  bool saw_down = false;
  for (std::uint32_t i = 0; i < 200; ++i) {
    if (i == 50) {
      ASSERT_EQ(sh(disrupt), 0) << disrupt;
    }
    if (i == 100) {
      ASSERT_EQ(sh(restore), 0) << restore;
    }
    (void)a.send(counter_frame(0x300, i));
    CanFrame frame;
    while (b.receive(frame, 0).ok()) {
      received.push_back(counter_of(frame));
    }
    saw_down =
        saw_down || a.stats().bus_state == BusState::down || b.stats().bus_state == BusState::down;
    a.service(clock.now_ns());
    b.service(clock.now_ns());
    clock.sleep_until_ns(clock.now_ns() + 1 * kMs);
  }
  for (const auto& frame : drain(b)) {
    received.push_back(counter_of(frame));
  }
  EXPECT_TRUE(saw_down);
  EXPECT_EQ(a.stats().bus_state, BusState::error_active);
  EXPECT_EQ(b.stats().bus_state, BusState::error_active);
  EXPECT_GE(a.stats().reopen_count, 1U);
  EXPECT_GE(b.stats().reopen_count, 1U);
  ASSERT_FALSE(received.empty());
  for (std::size_t k = 1; k < received.size(); ++k) {
    EXPECT_LT(received[k - 1], received[k]);
  }
  EXPECT_LT(received.front(), 50U);  // before the outage
  EXPECT_EQ(received.back(), 199U);  // traffic resumed after it, without a restart
}

TEST_F(SocketCanVcan, InterfaceDownThenUpReopensWithoutRestart) {
  auto a = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(a.has_value()) << a.error().message();
  auto b = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(b.has_value()) << b.error().message();
  run_traffic_through_outage(*a, *b, "ip link set vcan0 down", "ip link set vcan0 up");
}

TEST_F(SocketCanVcan, InterfaceDeletedThenReAddedReopens) {
  auto a = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(a.has_value()) << a.error().message();
  auto b = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(b.has_value()) << b.error().message();
  run_traffic_through_outage(*a, *b, "ip link del vcan0",
                             "ip link add dev vcan0 type vcan && ip link set up vcan0");
}

TEST_F(SocketCanVcan, DownDuringOpenIsNotAnErrorAndComesUp) {
  ASSERT_EQ(sh("ip link set vcan0 down"), 0);
  auto a = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(a.has_value()) << a.error().message();
  EXPECT_EQ(a->stats().bus_state, BusState::down);
  EXPECT_EQ(a->send(counter_frame(0x1, 0)).errno_value, ENETDOWN);
  a->service(monotonic_now_ns());
  EXPECT_EQ(a->stats().bus_state, BusState::down);
  ASSERT_EQ(sh("ip link set vcan0 up"), 0);
  EXPECT_TRUE(service_until_up({&*a}));
  EXPECT_EQ(a->stats().reopen_count, 1U);
  EXPECT_TRUE(a->send(counter_frame(0x1, 1)).ok());
}

TEST_F(SocketCanVcan, FullTxQueueIsCountedAndTheLatestSetpointWins) {
  // vcan has no queue of its own (qdisc noqueue), so txqueuelen 1 alone never refuses a frame;
  // a token bucket with a one-frame limit makes the kernel drop -> ENOBUFS, as a busy bus does.
  ASSERT_EQ(sh("ip link set vcan0 txqueuelen 1"), 0);
  ASSERT_EQ(sh("tc qdisc replace dev vcan0 root tbf rate 100kbit burst 32 limit 32"), 0)
      << "needs sch_tbf (tools/uml/init.sh loads it)";
  SocketCanConfig config = vcan_config();
  ASSERT_TRUE(config.add_cyclic_id({0x300, false}));
  auto a = SocketCanBus::open(config);
  ASSERT_TRUE(a.has_value()) << a.error().message();
  auto b = SocketCanBus::open(vcan_config());
  ASSERT_TRUE(b.has_value()) << b.error().message();

  constexpr std::uint32_t kBurst = 200;
  std::uint32_t refused = 0;
  for (std::uint32_t i = 0; i < kBurst; ++i) {
    const IoResult result = a->send(counter_frame(0x300, i));
    ASSERT_NE(result.status, IoStatus::error) << result.message;
    refused += result.status == IoStatus::would_block ? 1U : 0U;
  }
  EXPECT_GT(refused, 0U);
  EXPECT_GE(a->stats().tx_queue_full, refused);
  // At most the newest refused setpoint is held (none if the last send of the burst got through).
  EXPECT_LE(a->cyclic_slots().held_count(), 1U);
  EXPECT_GT(a->cyclic_slots().superseded(), 0U);

  // The held (newest) setpoint goes out on a later service().
  MonotonicClock clock;
  const TimeNs give_up = clock.now_ns() + 2'000 * kMs;
  while (a->cyclic_slots().held_count() > 0 && clock.now_ns() < give_up) {
    clock.sleep_until_ns(clock.now_ns() + 5 * kMs);
    a->service(clock.now_ns());
  }
  EXPECT_EQ(a->cyclic_slots().held_count(), 0U);
  const auto frames = drain(*b, 200 * kMs);
  ASSERT_FALSE(frames.empty());
  EXPECT_LT(frames.size(), kBurst);
  for (std::size_t k = 1; k < frames.size(); ++k) {
    EXPECT_LT(counter_of(frames[k - 1]), counter_of(frames[k]))
        << "a stale setpoint arrived after a newer one";
  }
  EXPECT_EQ(counter_of(frames.back()), kBurst - 1);  // the latest always arrives
}

// A second raw socket on vcan0: every frame on the wire, in order. It stays bound across a link
// down/up (the kernel unbinds only on ip link del); the loss shows as one ENETDOWN read.
class WireCapture {
 public:
  WireCapture() {
    fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK, CAN_RAW);
    const int buffer_bytes = 1 << 20;
    (void)setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &buffer_bytes, sizeof(buffer_bytes));
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(if_nametoindex(kInterface));
    bound_ = fd_ >= 0 && bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0;
  }
  WireCapture(const WireCapture&) = delete;
  WireCapture& operator=(const WireCapture&) = delete;
  ~WireCapture() { ::close(fd_); }
  [[nodiscard]] bool bound() const { return bound_; }

  void drain(std::vector<can_frame>& out) const {
    for (int errors = 0; errors < 8;) {
      can_frame frame{};
      const ssize_t n = ::read(fd_, &frame, sizeof(frame));
      if (n == static_cast<ssize_t>(CAN_MTU)) {
        out.push_back(frame);
      } else if (n < 0 && errno == ENETDOWN) {
        ++errors;  // reported once per loss; the queued frames follow
      } else {
        return;
      }
    }
  }

 private:
  int fd_ = -1;
  bool bound_ = false;
};

// tclf-controller's loop on vcan0 through `ip link set vcan0 down; sleep 1; up`, the wire
// captured by a second socket. Each of the four E2E streams the controller sends goes on +1
// from its last frame on the wire: a frame refused while the link is down uses no counter, so a
// DBC receiver never drops the first frame after the loss as a repeat, nor sees a jump.
TEST_F(SocketCanVcan, LoopAliveCountersGoOnAcrossALinkDownUp) {
  namespace protocol = tclf::protocol;
  using protocol::MessageKind;
  const WireCapture wire;
  ASSERT_TRUE(wire.bound());
  SocketCanConfig can = vcan_config();
  ASSERT_TRUE(
      can.add_cyclic_id({protocol::message_info(MessageKind::drive_command).can_id, false}));
  auto bus = SocketCanBus::open(can);
  ASSERT_TRUE(bus.has_value()) << bus.error().message();
  firmware::FirmwareConfig config;
  config.trajectory.type = firmware::TrajectoryType::circle;
  config.trajectory.radius_m = 2.0;
  config.trajectory.angular_rate_radps = 0.25;
  MonotonicClock clock;
  auto loop = test::start_loop(config, *bus, clock);
  ASSERT_TRUE(loop.has_value()) << loop.error().message();

  std::vector<can_frame> frames;
  const auto run_for = [&](TimeNs duration_ns) {
    const TimeNs end_ns = clock.now_ns() + duration_ns;
    while (clock.now_ns() < end_ns) {
      (void)loop->cycle();
      wire.drain(frames);
      clock.sleep_until_ns(clock.now_ns() + 10 * kMs);
    }
  };
  run_for(500 * kMs);
  const std::size_t before_loss = frames.size();
  ASSERT_EQ(sh("ip link set vcan0 down"), 0);
  run_for(1'000 * kMs);
  ASSERT_EQ(sh("ip link set vcan0 up"), 0);
  run_for(1'500 * kMs);
  EXPECT_EQ(bus->stats().bus_state, BusState::error_active);
  EXPECT_EQ(bus->stats().reopen_count, 1U);
  ASSERT_GT(before_loss, 0U);

  for (const MessageKind kind : {MessageKind::drive_command, MessageKind::controller_status,
                                 MessageKind::telemetry_error, MessageKind::telemetry_lyapunov}) {
    const std::uint32_t id = protocol::message_info(kind).can_id;
    std::vector<std::uint8_t> counters;
    std::size_t after_loss = 0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      if ((frames[k].can_id & CAN_SFF_MASK) != id) {
        continue;
      }
      counters.push_back(frames[k].data[1] & 0x0FU);
      after_loss += k >= before_loss ? 1U : 0U;
    }
    EXPECT_GT(after_loss, 0U) << protocol::to_string(kind) << ": nothing after the loss";
    for (std::size_t k = 1; k < counters.size(); ++k) {
      EXPECT_EQ(protocol::alive_counter_delta(counters[k], counters[k - 1]), 1)
          << protocol::to_string(kind) << " frame " << k << ": counter " << int{counters[k - 1]}
          << " then " << int{counters[k]};
    }
  }
}

TEST_F(SocketCanVcan, MissingInterfaceNamesTheFix) {
  SocketCanConfig config;
  ASSERT_TRUE(config.set_interface("vcan9"));
  const auto bus = SocketCanBus::open(config);
  ASSERT_FALSE(bus.has_value());
  EXPECT_EQ(bus.error().result.errno_value, ENODEV);
  const std::string message(bus.error().message());
  EXPECT_NE(message.find("vcan9"), std::string::npos) << message;
  EXPECT_NE(message.find("ip link show"), std::string::npos) << message;
}

}  // namespace
}  // namespace tclf::hal
