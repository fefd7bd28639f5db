#include "tclf/hal/socketcan_bus.hpp"

#include <fcntl.h>
#include <linux/can/raw.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <utility>

#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/timespec.hpp"

namespace tclf::hal {
namespace {

// Frames one receive() may skip (error frames, rejected reads) before it yields: a flood of error
// frames must not keep the control loop in here.
constexpr int kMaxSkippedPerReceive = 64;
constexpr int kMaxEintrRetries = 8;

TimeNs realtime_now_ns() {
  timespec ts{};
  if (clock_gettime(CLOCK_REALTIME, &ts) != 0) {
    return 0;
  }
  return to_ns(ts);
}

// (realtime now, monotonic now) read as close together as we can: the monotonic read bracketed by
// two realtime reads, the tightest of three tries, the realtime taken at the bracket's middle.
// A preemption between two plain reads would shift every converted stamp by its length.
void read_clock_pair(TimeNs& realtime_ns, TimeNs& monotonic_ns) {
  TimeNs best_width_ns = -1;
  for (int attempt = 0; attempt < 3; ++attempt) {
    const TimeNs real_before = realtime_now_ns();
    const TimeNs mono = monotonic_now_ns();
    const TimeNs real_after = realtime_now_ns();
    const TimeNs width_ns = real_after - real_before;
    if (best_width_ns < 0 || (width_ns >= 0 && width_ns < best_width_ns)) {
      best_width_ns = width_ns;
      realtime_ns = real_before + width_ns / 2;
      monotonic_ns = mono;
    }
    if (width_ns >= 0 && width_ns < 20'000) {
      return;  // 20 us: good enough, no need to try again
    }
  }
}

bool link_is_gone(int err) { return err == ENETDOWN || err == ENODEV || err == ENXIO; }
bool tx_is_full(int err) { return err == EAGAIN || err == EWOULDBLOCK || err == ENOBUFS; }

constexpr const char* kDownMessage =
    "CAN interface is down or gone (ENETDOWN/ENODEV); service() reopens it when it is back - "
    "check ip -details link show <interface>";

const char* errno_text(int err) {
  const char* text = strerrordesc_np(err);
  return text != nullptr ? text : "unknown error";
}

const char* errno_name(int err) {
  const char* name = strerrorname_np(err);
  return name != nullptr ? name : "?";
}

// Reads /sys/class/net/<interface>/<attribute> as a number (decimal or 0x hex). false when the
// interface (or sysfs) is not there. Used instead of if_nametoindex()/SIOCGIFFLAGS because those
// ioctls make the kernel, as root, run modprobe for a missing interface ("netdev-<name>"): that
// takes milliseconds on a target, seconds in user-mode Linux, and would stall service().
bool read_sysfs_number(const char* interface, const char* attribute, long& value) {
  std::array<char, 96> path{};
  std::snprintf(path.data(), path.size(), "/sys/class/net/%s/%s", interface, attribute);
  const int fd = ::open(path.data(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    return false;
  }
  std::array<char, 32> text{};
  const ssize_t n = ::read(fd, text.data(), text.size() - 1);
  ::close(fd);
  if (n <= 0) {
    return false;
  }
  char* end = nullptr;
  value = std::strtol(text.data(), &end, 0);
  return end != text.data();
}

bool have_sysfs_net() { return ::access("/sys/class/net", F_OK) == 0; }

// Interface index, 0 when there is no such interface.
unsigned interface_index(const char* interface) {
  if (std::strchr(interface, '/') != nullptr) {
    return 0;  // not an interface name (and not a path into sysfs)
  }
  if (!have_sysfs_net()) {
    return if_nametoindex(interface);  // no sysfs (some containers): the ioctl path
  }
  long index = 0;
  return read_sysfs_number(interface, "ifindex", index) && index > 0 ? static_cast<unsigned>(index)
                                                                     : 0U;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// SocketCanConfig

bool SocketCanConfig::set_interface(std::string_view name) {
  if (name.empty() || name.size() >= interface_name.size()) {
    return false;
  }
  interface_name.fill('\0');
  std::memcpy(interface_name.data(), name.data(), name.size());
  return true;
}

bool SocketCanConfig::add_filter(const CanFilter& filter) {
  if (filter_count >= filters.size()) {
    return false;
  }
  filters[filter_count++] = filter;
  return true;
}

bool SocketCanConfig::add_cyclic_id(const CyclicId& cyclic_id) {
  if (cyclic_id_count >= cyclic_ids.size()) {
    return false;
  }
  cyclic_ids[cyclic_id_count++] = cyclic_id;
  return true;
}

// ---------------------------------------------------------------------------------------------
// SocketCanBus: life cycle

SocketCanBus::SocketCanBus(const SocketCanConfig& config)
    : config_(config), reopen_backoff_ns_(config.reopen_backoff_min_ns) {
  for (std::size_t i = 0; i < config_.cyclic_id_count; ++i) {
    (void)slots_.add_id(config_.cyclic_ids[i]);
  }
}

SocketCanBus::SocketCanBus(SocketCanBus&& other) noexcept
    : config_(other.config_),
      fd_(std::exchange(other.fd_, -1)),
      stats_(other.stats_),
      slots_(other.slots_),
      last_rxq_ovfl_(other.last_rxq_ovfl_),
      reopen_backoff_ns_(other.reopen_backoff_ns_),
      next_reopen_ns_(other.next_reopen_ns_) {}

SocketCanBus& SocketCanBus::operator=(SocketCanBus&& other) noexcept {
  if (this != &other) {
    close_socket();
    config_ = other.config_;
    fd_ = std::exchange(other.fd_, -1);
    stats_ = other.stats_;
    slots_ = other.slots_;
    last_rxq_ovfl_ = other.last_rxq_ovfl_;
    reopen_backoff_ns_ = other.reopen_backoff_ns_;
    next_reopen_ns_ = other.next_reopen_ns_;
  }
  return *this;
}

SocketCanBus::~SocketCanBus() { close_socket(); }

std::expected<SocketCanBus, SocketCanError> SocketCanBus::open(const SocketCanConfig& config) {
  SocketCanError error;
  const std::size_t name_length = strnlen(config.interface_name.data(), IFNAMSIZ);
  if (name_length == 0 || name_length >= IFNAMSIZ || config.filter_count > kSocketCanMaxFilters ||
      config.cyclic_id_count > kMaxCyclicIds || config.reopen_backoff_min_ns <= 0 ||
      config.reopen_backoff_max_ns < config.reopen_backoff_min_ns) {
    error.result = IoResult::failure(EINVAL, "invalid SocketCanConfig");
    std::snprintf(error.text.data(), error.text.size(),
                  "invalid SocketCAN config: interface name must be 1..%d characters, at most %zu "
                  "filters and %zu cyclic IDs, 0 < reopen_backoff_min_ns <= reopen_backoff_max_ns",
                  IFNAMSIZ - 1, kSocketCanMaxFilters, kMaxCyclicIds);
    return std::unexpected(error);
  }
  SocketCanBus bus(config);
  if (!bus.open_socket(&error).ok()) {
    return std::unexpected(error);
  }
  return bus;
}

IoResult SocketCanBus::open_socket(SocketCanError* error) {
  close_socket();
  const char* name = config_.interface_name.data();
  auto fail = [&](int err, const char* what, const char* hint) {
    close_socket();
    const IoResult result = IoResult::failure(err, what);
    if (error != nullptr) {
      error->result = result;
      std::snprintf(error->text.data(), error->text.size(), "%s (%s) failed: %s (%s) - %s", what,
                    name, errno_text(err), errno_name(err), hint);
    }
    return result;
  };

  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    const int err = errno;
    return fail(err, "socket(PF_CAN, SOCK_RAW, CAN_RAW)",
                err == EAFNOSUPPORT || err == EPROTONOSUPPORT
                    ? "this kernel has no CAN: modprobe can-raw, or run under tools/with-vcan"
                    : "check the process limits (ulimit -n)");
  }
  fd_ = fd;

  const unsigned ifindex = interface_index(name);
  if (ifindex == 0) {
    return fail(ENODEV, "lookup of the CAN interface",
                "no interface of that name: check the name in the config; ip link show");
  }

  if (config_.filter_count > 0) {
    std::array<can_filter, kSocketCanMaxFilters> filters{};
    for (std::size_t i = 0; i < config_.filter_count; ++i) {
      const CanFilter& f = config_.filters[i];
      // CAN_EFF_FLAG in the mask keeps standard and extended identifiers apart.
      filters[i].can_id =
          f.extended ? ((f.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f.id & CAN_SFF_MASK);
      filters[i].can_mask = (f.mask & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK)) | CAN_EFF_FLAG;
    }
    if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                   static_cast<socklen_t>(config_.filter_count * sizeof(can_filter))) != 0) {
      return fail(errno, "setsockopt(CAN_RAW_FILTER)", "check the filters in the config");
    }
  }
  const can_err_mask_t err_mask = CAN_ERR_MASK;  // every error class: we decode what we need
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) {
    return fail(errno, "setsockopt(CAN_RAW_ERR_FILTER)", "is can-raw loaded? lsmod | grep can");
  }
  const int own = config_.receive_own_messages ? 1 : 0;
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof(own)) != 0) {
    return fail(errno, "setsockopt(CAN_RAW_RECV_OWN_MSGS)", "is can-raw loaded? lsmod | grep can");
  }
  const int on = 1;
  if (setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on)) != 0) {
    return fail(errno, "setsockopt(SO_TIMESTAMPNS)", "the kernel lacks socket timestamps");
  }
  if (setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof(on)) != 0) {
    return fail(errno, "setsockopt(SO_RXQ_OVFL)", "the kernel lacks SO_RXQ_OVFL (< 2.6.33)");
  }
  if (config_.receive_buffer_bytes > 0 &&
      setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &config_.receive_buffer_bytes, sizeof(int)) != 0) {
    return fail(errno, "setsockopt(SO_RCVBUF)", "check receive_buffer_bytes in the config");
  }
  if (config_.send_buffer_bytes > 0 &&
      setsockopt(fd_, SOL_SOCKET, SO_SNDBUF, &config_.send_buffer_bytes, sizeof(int)) != 0) {
    return fail(errno, "setsockopt(SO_SNDBUF)", "check send_buffer_bytes in the config");
  }

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  // sockaddr_can is the documented argument type of bind() on a CAN socket.
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    return fail(errno, "bind", "is the interface up? ip -details link show <interface>");
  }
  last_rxq_ovfl_ = 0;  // a new socket's drop count starts at zero
  stats_.bus_state = interface_is_up() ? BusState::error_active : BusState::down;
  return IoResult::success();
}

void SocketCanBus::close_socket() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

bool SocketCanBus::interface_is_up() const {
  long flags = 0;
  if (have_sysfs_net()) {
    return read_sysfs_number(config_.interface_name.data(), "flags", flags) &&
           (flags & IFF_UP) != 0;
  }
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, config_.interface_name.data(), IFNAMSIZ);
  if (ioctl(fd_, SIOCGIFFLAGS, &ifr) != 0) {
    return false;
  }
  return (ifr.ifr_flags & IFF_UP) != 0;
}

void SocketCanBus::enter_down() {
  close_socket();
  stats_.bus_state = BusState::down;
  slots_.clear();  // setpoints held now are stale when the interface is back
  reopen_backoff_ns_ = config_.reopen_backoff_min_ns;
  next_reopen_ns_ = 0;
}

// ---------------------------------------------------------------------------------------------
// SocketCanBus: I/O

IoStatus SocketCanBus::write_frame(const CanFrame& frame, IoResult& result) {
  if (fd_ < 0) {
    result = IoResult::failure(ENETDOWN, kDownMessage);
    return result.status;
  }
  const can_frame raw = to_raw(frame);
  for (int attempt = 0; attempt < kMaxEintrRetries; ++attempt) {
    const ssize_t n = ::write(fd_, &raw, CAN_MTU);
    if (n == static_cast<ssize_t>(CAN_MTU)) {
      ++stats_.frames_out;
      result = IoResult::success();
      return result.status;
    }
    if (n >= 0) {
      result = IoResult::failure(EIO, "short write to the CAN socket (kernel bug?)");
      return result.status;
    }
    const int err = errno;
    if (err == EINTR) {
      continue;
    }
    if (tx_is_full(err)) {
      ++stats_.tx_queue_full;
      result = IoResult::would_block();
      return result.status;
    }
    if (link_is_gone(err)) {
      enter_down();
      result = IoResult::failure(err, kDownMessage);
      return result.status;
    }
    result = IoResult::failure(err, "write to the CAN socket failed: see errno_value");
    return result.status;
  }
  result = IoResult::failure(EINTR, "write to the CAN socket interrupted by signals repeatedly");
  return result.status;
}

IoResult SocketCanBus::send(const CanFrame& frame) {
  if (fd_ < 0 || stats_.bus_state == BusState::down) {
    return IoResult::failure(ENETDOWN, kDownMessage);
  }
  if (!is_valid_classic_frame(frame)) {
    ++stats_.rejected_frames;
    return IoResult::failure(EINVAL,
                             "CAN frame rejected: DLC > 8 or identifier wider than 11/29 bits");
  }
  // The held frame of this ID is older than frame: drop it rather than send it first.
  slots_.supersede(frame);
  if (slots_.held_count() > 0) {
    IoResult ignored;
    slots_.retry([&](const CanFrame& held) { return write_frame(held, ignored); });
  }
  IoResult result;
  if (write_frame(frame, result) == IoStatus::would_block) {
    slots_.hold(frame);
  }
  return result;
}

IoResult SocketCanBus::receive(CanFrame& frame, TimeNs timeout_ns) {
  if (fd_ < 0 || stats_.bus_state == BusState::down) {
    return IoResult::failure(ENETDOWN, kDownMessage);
  }
  const TimeNs deadline_ns = timeout_ns > 0 ? monotonic_now_ns() + timeout_ns : 0;
  int skipped = 0;
  int interrupted = 0;
  while (skipped < kMaxSkippedPerReceive) {
    // Room for a CAN FD frame, so that one arriving on this classic socket is seen and rejected.
    canfd_frame buffer{};
    iovec iov{&buffer, sizeof(buffer)};
    alignas(cmsghdr)
        std::array<char, CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t))>
            control{};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.data();
    msg.msg_controllen = control.size();

    const ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR && ++interrupted < kMaxEintrRetries) {
        continue;
      }
      if (err == EAGAIN || err == EWOULDBLOCK) {
        const TimeNs remaining_ns = deadline_ns - monotonic_now_ns();
        if (timeout_ns <= 0 || remaining_ns <= 0) {
          return IoResult::would_block();
        }
        pollfd pfd{fd_, POLLIN, 0};
        const timespec timeout = to_timespec(remaining_ns);
        if (ppoll(&pfd, 1, &timeout, nullptr) < 0 && errno != EINTR) {
          return IoResult::failure(errno, "ppoll on the CAN socket failed: see errno_value");
        }
        continue;  // readable, timed out (next recvmsg says EAGAIN) or interrupted
      }
      if (link_is_gone(err)) {
        enter_down();
        return IoResult::failure(err, kDownMessage);
      }
      return IoResult::failure(err, "recvmsg on the CAN socket failed: see errno_value");
    }

    TimeNs real_now_ns = 0;
    TimeNs mono_now_ns = 0;
    read_clock_pair(real_now_ns, mono_now_ns);
    TimeNs rx_time_ns = mono_now_ns;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET) {
        continue;
      }
      if (c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec stamp{};
        std::memcpy(&stamp, CMSG_DATA(c), sizeof(stamp));
        rx_time_ns = realtime_to_monotonic_ns(to_ns(stamp), real_now_ns, mono_now_ns);
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t dropped = 0;
        std::memcpy(&dropped, CMSG_DATA(c), sizeof(dropped));
        // Unsigned difference: right across the counter's wrap.
        stats_.rx_overflow_drops += static_cast<std::uint32_t>(dropped - last_rxq_ovfl_);
        last_rxq_ovfl_ = dropped;
      }
    }

    can_frame raw{};
    std::memcpy(&raw, &buffer, sizeof(raw));
    switch (classify_read(static_cast<long>(n), raw)) {
      case ReadVerdict::data_frame:
        frame = from_raw(raw);
        frame.rx_time_ns = rx_time_ns;
        ++stats_.frames_in;
        return IoResult::success();
      case ReadVerdict::error_frame: {
        ++stats_.error_frames;
        std::array<std::uint8_t, 8> data{};
        std::memcpy(data.data(), raw.data, data.size());
        stats_.bus_state = bus_state_after_error_frame(raw.can_id, data, stats_.bus_state);
        break;
      }
      case ReadVerdict::rejected_length:
      case ReadVerdict::rejected_fd:
      case ReadVerdict::rejected_dlc:
        ++stats_.rejected_frames;
        break;
    }
    ++skipped;
  }
  return IoResult::would_block();
}

void SocketCanBus::service(TimeNs now_ns) {
  if (stats_.bus_state != BusState::down) {
    if (slots_.held_count() > 0) {
      IoResult ignored;
      slots_.retry([&](const CanFrame& held) { return write_frame(held, ignored); });
    }
    return;
  }
  if (now_ns < next_reopen_ns_) {
    return;
  }
  // Schedule the next attempt first: every failure below waits for it.
  next_reopen_ns_ = now_ns + reopen_backoff_ns_;
  reopen_backoff_ns_ = reopen_backoff_ns_ * 2 > config_.reopen_backoff_max_ns
                           ? config_.reopen_backoff_max_ns
                           : reopen_backoff_ns_ * 2;
  if (interface_index(config_.interface_name.data()) == 0) {
    return;  // still gone (ip link del)
  }
  if (!open_socket(nullptr).ok()) {
    return;
  }
  if (stats_.bus_state == BusState::down) {
    close_socket();  // exists but not up yet
    return;
  }
  ++stats_.reopen_count;
  reopen_backoff_ns_ = config_.reopen_backoff_min_ns;
  next_reopen_ns_ = 0;
}

}  // namespace tclf::hal
