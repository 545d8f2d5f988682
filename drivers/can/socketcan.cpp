#include "tau/can/socketcan.hpp"

#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <system_error>
#include <utility>

namespace tau::can {
namespace {

[[noreturn]] void fail(const std::string& interface, const char* step) {
  throw std::system_error(errno, std::generic_category(),
                          "CAN interface '" + interface + "': " + step);
}

void set_option(int fd, int level, int name, const void* value, socklen_t size,
                const std::string& interface, const char* step) {
  if (::setsockopt(fd, level, name, value, size) != 0) fail(interface, step);
}

}  // namespace

std::string_view to_string(ControllerState state) noexcept {
  switch (state) {
    case ControllerState::kErrorActive: return "error-active";
    case ControllerState::kErrorWarning: return "error-warning";
    case ControllerState::kErrorPassive: return "error-passive";
    case ControllerState::kBusOff: return "bus-off";
  }
  return "unknown";
}

bool decode_error_frame(const can_frame& frame, ErrorFrame& out) noexcept {
  if ((frame.can_id & CAN_ERR_FLAG) == 0 || frame.len != CAN_ERR_DLC) return false;
  out = ErrorFrame{};
  const std::uint32_t c = frame.can_id & CAN_ERR_MASK;
  out.classes = c;
  out.tx_timeout = (c & CAN_ERR_TX_TIMEOUT) != 0;
  out.lost_arbitration = (c & CAN_ERR_LOSTARB) != 0;
  out.controller = (c & CAN_ERR_CRTL) != 0;
  if (out.controller) {
    const std::uint8_t d = frame.data[1];
    out.rx_overflow = (d & CAN_ERR_CRTL_RX_OVERFLOW) != 0;
    out.tx_overflow = (d & CAN_ERR_CRTL_TX_OVERFLOW) != 0;
    out.warning = (d & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0;
    out.passive = (d & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0;
    out.back_to_active = (d & CAN_ERR_CRTL_ACTIVE) != 0;
  }
  out.protocol = (c & CAN_ERR_PROT) != 0;
  out.transceiver = (c & CAN_ERR_TRX) != 0;
  out.no_ack = (c & CAN_ERR_ACK) != 0;
  out.bus_off = (c & CAN_ERR_BUSOFF) != 0;
  out.bus_error = (c & CAN_ERR_BUSERROR) != 0;
  out.restarted = (c & CAN_ERR_RESTARTED) != 0;
  out.counters_valid = (c & CAN_ERR_CNT) != 0;
  if (out.counters_valid) {
    out.tx_error_count = frame.data[6];
    out.rx_error_count = frame.data[7];
  }
  return true;
}

ControllerState next_state(ControllerState current, const ErrorFrame& e) noexcept {
  if (e.bus_off) return ControllerState::kBusOff;
  if (e.passive) return ControllerState::kErrorPassive;
  if (e.warning) return ControllerState::kErrorWarning;
  if (e.restarted || e.back_to_active) return ControllerState::kErrorActive;
  if (e.counters_valid && current != ControllerState::kBusOff) {
    const unsigned worst = e.tx_error_count > e.rx_error_count ? e.tx_error_count : e.rx_error_count;
    if (worst >= 128) return ControllerState::kErrorPassive;
    if (worst >= 96) return ControllerState::kErrorWarning;
    return ControllerState::kErrorActive;
  }
  return current;
}

std::size_t describe(const ErrorFrame& e, char* buffer, std::size_t size) noexcept {
  if (size == 0) return 0;
  std::size_t used = 0;
  buffer[0] = '\0';
  auto add = [&](const char* text) {
    if (used + 1 >= size) return;
    const int n = std::snprintf(buffer + used, size - used, "%s%s", used == 0 ? "" : ", ", text);
    if (n > 0) {
      used += static_cast<std::size_t>(n) < size - used ? static_cast<std::size_t>(n) : size - used - 1;
    }
  };
  if (e.bus_off) add("bus-off");
  if (e.restarted) add("controller restarted");
  if (e.passive) add("error-passive");
  if (e.warning) add("error-warning");
  if (e.back_to_active) add("back to error-active");
  if (e.rx_overflow) add("RX overflow");
  if (e.tx_overflow) add("TX overflow");
  if (e.no_ack) add("no ACK");
  if (e.tx_timeout) add("TX timeout");
  if (e.protocol) add("protocol violation");
  if (e.transceiver) add("transceiver");
  if (e.bus_error) add("bus error");
  if (e.lost_arbitration) add("lost arbitration");
  if (e.counters_valid && used + 1 < size) {
    const int n = std::snprintf(buffer + used, size - used, "%sTEC %u REC %u", used == 0 ? "" : ", ",
                                e.tx_error_count, e.rx_error_count);
    if (n > 0) {
      used += static_cast<std::size_t>(n) < size - used ? static_cast<std::size_t>(n) : size - used - 1;
    }
  }
  if (used == 0) add("error frame");
  return used;
}

Endpoint::Endpoint(const EndpointConfig& config) : interface_(config.interface) {
  if (interface_.empty() || interface_.size() >= IFNAMSIZ) {
    throw std::system_error(std::make_error_code(std::errc::invalid_argument),
                            "CAN interface name '" + interface_ + "' is empty or too long");
  }
  if (config.filters.size() > CAN_RAW_FILTER_MAX) {
    throw std::system_error(std::make_error_code(std::errc::invalid_argument),
                            "CAN interface '" + interface_ + "': more than 512 receive filters");
  }
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) fail(interface_, "socket(PF_CAN, SOCK_RAW, CAN_RAW) (is the can-raw module loaded?)");
  try {
    const unsigned index = ::if_nametoindex(interface_.c_str());
    if (index == 0) fail(interface_, "no such interface (bring it up, e.g. under tools/vcan-run)");
    if (!config.filters.empty()) {
      set_option(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, config.filters.data(),
                 static_cast<socklen_t>(config.filters.size() * sizeof(can_filter)), interface_,
                 "setsockopt(CAN_RAW_FILTER)");
    }
    set_option(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &config.error_mask, sizeof config.error_mask,
               interface_, "setsockopt(CAN_RAW_ERR_FILTER)");
    const int loopback = config.loopback ? 1 : 0;
    set_option(fd_, SOL_CAN_RAW, CAN_RAW_LOOPBACK, &loopback, sizeof loopback, interface_,
               "setsockopt(CAN_RAW_LOOPBACK)");
    const int own = config.receive_own ? 1 : 0;
    set_option(fd_, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own, interface_,
               "setsockopt(CAN_RAW_RECV_OWN_MSGS)");
    const int on = 1;
    set_option(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on, interface_, "setsockopt(SO_RXQ_OVFL)");
    set_option(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on, interface_,
               "setsockopt(SO_TIMESTAMPNS)");
    if (config.receive_buffer_bytes > 0) {
      set_option(fd_, SOL_SOCKET, SO_RCVBUF, &config.receive_buffer_bytes,
                 sizeof config.receive_buffer_bytes, interface_, "setsockopt(SO_RCVBUF)");
    }
    if (config.send_buffer_bytes > 0) {
      set_option(fd_, SOL_SOCKET, SO_SNDBUF, &config.send_buffer_bytes,
                 sizeof config.send_buffer_bytes, interface_, "setsockopt(SO_SNDBUF)");
    }
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(index);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) fail(interface_, "bind");
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

Endpoint::~Endpoint() {
  if (fd_ >= 0) ::close(fd_);
}

Endpoint::Endpoint(Endpoint&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      interface_(std::move(other.interface_)),
      stats_(other.stats_),
      state_(other.state_),
      last_error_(other.last_error_) {}

Endpoint& Endpoint::operator=(Endpoint&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    interface_ = std::move(other.interface_);
    stats_ = other.stats_;
    state_ = other.state_;
    last_error_ = other.last_error_;
  }
  return *this;
}

TxStatus Endpoint::send(const can_frame& frame) noexcept {
  const ssize_t n = ::send(fd_, &frame, sizeof frame, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof frame)) {
    ++stats_.tx_frames;
    stats_.tx_consecutive_drops = 0;
    return TxStatus::kSent;
  }
  stats_.last_errno = n < 0 ? errno : EIO;
  ++stats_.tx_consecutive_drops;
  if (n < 0 && (errno == ENOBUFS || errno == EAGAIN || errno == EWOULDBLOCK)) {
    ++stats_.tx_dropped;
    return TxStatus::kDropped;
  }
  ++stats_.tx_failures;
  return TxStatus::kFailed;
}

namespace {

constexpr std::size_t kControlBytes = CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t));

}  // namespace

RxStatus Endpoint::receive(RxFrame& out) noexcept {
  alignas(cmsghdr) char control[kControlBytes];
  iovec iov{&out.frame, sizeof out.frame};
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
  if (n < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK) return RxStatus::kNone;
    stats_.last_errno = errno;
    ++stats_.rx_failures;
    return RxStatus::kFailed;
  }
  if (n != static_cast<ssize_t>(sizeof(can_frame))) {
    ++stats_.rx_failures;
    return RxStatus::kFailed;
  }
  return accept(msg, out);
}

RxStatus Endpoint::accept(msghdr& msg, RxFrame& out) noexcept {
  out.timestamp_ns = 0;
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
      out.timestamp_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
    } else if (c->cmsg_type == SO_RXQ_OVFL) {
      std::uint32_t dropped = 0;
      std::memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
      stats_.rx_kernel_drops = dropped;
    }
  }
  if ((out.frame.can_id & CAN_ERR_FLAG) != 0) {
    ++stats_.rx_error_frames;
    if (decode_error_frame(out.frame, last_error_)) state_ = next_state(state_, last_error_);
    return RxStatus::kError;
  }
  ++stats_.rx_frames;
  return RxStatus::kData;
}

std::size_t Endpoint::send_batch(std::span<const can_frame> frames) noexcept {
  std::size_t sent = 0;
  std::size_t at = 0;
  iovec iov[kBatch];
  mmsghdr msgs[kBatch];
  while (at < frames.size()) {
    const std::size_t n = std::min(frames.size() - at, kBatch);
    for (std::size_t i = 0; i < n; ++i) {
      iov[i] = iovec{const_cast<can_frame*>(&frames[at + i]), sizeof(can_frame)};
      msgs[i] = mmsghdr{};
      msgs[i].msg_hdr.msg_iov = &iov[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
    }
    const int r = ::sendmmsg(fd_, msgs, static_cast<unsigned>(n), MSG_DONTWAIT);
    if (r > 0) {
      const auto ok = static_cast<std::size_t>(r);
      stats_.tx_frames += ok;
      stats_.tx_consecutive_drops = 0;
      sent += ok;
      at += ok;
      continue;
    }
    // The frame at `at` was refused (r < 0; 0 cannot happen for n > 0): count it like send().
    const int err = r < 0 ? errno : EIO;
    stats_.last_errno = err;
    ++stats_.tx_consecutive_drops;
    if (err == ENOBUFS || err == EAGAIN || err == EWOULDBLOCK) {
      ++stats_.tx_dropped;
    } else {
      ++stats_.tx_failures;
    }
    ++at;
  }
  return sent;
}

std::size_t Endpoint::receive_batch(std::span<RxFrame> out) noexcept {
  std::size_t got = 0;
  iovec iov[kBatch];
  mmsghdr msgs[kBatch];
  alignas(cmsghdr) char control[kBatch][kControlBytes];
  RxFrame scratch[kBatch];
  while (got < out.size()) {
    const std::size_t n = std::min(out.size() - got, kBatch);
    for (std::size_t i = 0; i < n; ++i) {
      iov[i] = iovec{&scratch[i].frame, sizeof(can_frame)};
      msgs[i] = mmsghdr{};
      msgs[i].msg_hdr.msg_iov = &iov[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
      msgs[i].msg_hdr.msg_control = control[i];
      msgs[i].msg_hdr.msg_controllen = kControlBytes;
    }
    const int r = ::recvmmsg(fd_, msgs, static_cast<unsigned>(n), MSG_DONTWAIT, nullptr);
    if (r <= 0) {
      if (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
        stats_.last_errno = errno;
        ++stats_.rx_failures;
      }
      break;
    }
    for (int i = 0; i < r; ++i) {
      if (msgs[i].msg_len != sizeof(can_frame)) {
        ++stats_.rx_failures;
        continue;
      }
      if (accept(msgs[i].msg_hdr, scratch[i]) == RxStatus::kData) out[got++] = scratch[i];
    }
    if (static_cast<std::size_t>(r) < n) break;  // the queue is empty
  }
  return got;
}

bool Endpoint::wait_readable(int timeout_ms) const noexcept {
  pollfd p{fd_, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) == 1 && (p.revents & POLLIN) != 0;
}

}  // namespace tau::can
