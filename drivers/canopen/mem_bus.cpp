#include "tau/canopen/mem_bus.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <stdexcept>
#include <system_error>
#include <utility>

namespace tau::canopen {

namespace {

int make_eventfd(const std::string& name) {
  const int fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (fd < 0) {
    throw std::system_error(errno, std::generic_category(),
                            "in-memory CAN bus '" + name + "': eventfd");
  }
  return fd;
}

void signal(int fd) noexcept {
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(fd, &one, sizeof one);  // EAGAIN only at 2^64-1
}

void drain(int fd) noexcept {
  std::uint64_t value = 0;
  [[maybe_unused]] const ssize_t n = ::read(fd, &value, sizeof value);
}

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::int64_t realtime_ns() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

FrameRing::FrameRing(std::size_t capacity)
    : slots_(std::make_unique<can::RxFrame[]>(std::bit_ceil(std::max<std::size_t>(capacity, 2)))),
      mask_(std::bit_ceil(std::max<std::size_t>(capacity, 2)) - 1) {}

bool FrameRing::push(const can::RxFrame& frame) noexcept {
  const std::size_t tail = tail_.load(std::memory_order_relaxed);
  if (tail - head_.load(std::memory_order_acquire) > mask_) return false;  // full
  slots_[tail & mask_] = frame;
  tail_.store(tail + 1, std::memory_order_release);
  return true;
}

bool FrameRing::pop(can::RxFrame& out) noexcept {
  const std::size_t head = head_.load(std::memory_order_relaxed);
  if (head == tail_.load(std::memory_order_acquire)) return false;  // empty
  out = slots_[head & mask_];
  head_.store(head + 1, std::memory_order_release);
  return true;
}

std::size_t FrameRing::size() const noexcept {
  return tail_.load(std::memory_order_acquire) - head_.load(std::memory_order_acquire);
}

MemBus::MemBus(std::string name, std::size_t capacity_per_direction)
    : to_drives_(capacity_per_direction),
      to_master_(capacity_per_direction),
      name_(std::move(name)) {
  if (name_.empty()) throw std::invalid_argument("in-memory CAN bus: empty name (e.g. mem:cell)");
  to_drives_fd_ = make_eventfd(name_);
  try {
    to_master_fd_ = make_eventfd(name_);
  } catch (...) {
    ::close(to_drives_fd_);
    throw;
  }
}

MemBus::~MemBus() {
  ::close(to_drives_fd_);
  ::close(to_master_fd_);
}

std::size_t MemBus::drive_receive_batch(std::span<can::RxFrame> out) noexcept {
  // Drain first: a frame pushed after the pops below signals again, so no wake-up is lost.
  drain(to_drives_fd_);
  std::size_t n = 0;
  while (n < out.size() && to_drives_.pop(out[n])) ++n;
  return n;
}

std::size_t MemBus::drive_send_batch(std::span<const can_frame> frames) noexcept {
  if (frames.empty()) return 0;
  can::RxFrame rx{};
  rx.timestamp_ns = realtime_ns();
  std::size_t n = 0;
  for (const can_frame& f : frames) {
    rx.frame = f;
    if (to_master_.push(rx)) {
      ++n;
    } else {
      rx_overflows_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  if (n > 0) signal(to_master_fd_);
  return n;
}

// The wake-up is a store-buffer handshake: the master queues, then reads drives_asleep_; the
// drives' thread sets drives_asleep_, then reads the ring. With a full fence between each pair
// at least one of them sees the other's store: the frame is taken before the sleep, or the
// master wakes the sleeper. Only the first frame after a prepare writes the eventfd.
bool MemBus::drive_prepare_wait() noexcept {
  drives_asleep_.store(true, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_seq_cst);
  if (to_drives_.size() == 0) return true;
  drives_asleep_.store(false, std::memory_order_relaxed);
  return false;
}

bool MemBus::master_push(const can_frame& frame) noexcept {
  can::RxFrame rx{};
  rx.frame = frame;
  rx.timestamp_ns = monotonic_ns();  // when it was sent (tau::fake::pump()'s frame_times)
  if (!to_drives_.push(rx)) return false;
  std::atomic_thread_fence(std::memory_order_seq_cst);
  if (drives_asleep_.load(std::memory_order_relaxed) &&
      drives_asleep_.exchange(false, std::memory_order_relaxed)) {
    signal(to_drives_fd_);
  }
  return true;
}

bool MemBus::master_wait(int timeout_ms) noexcept {
  drain(to_master_fd_);  // then a frame pushed after the check below signals again
  if (to_master_.size() > 0) return true;
  pollfd p{to_master_fd_, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) > 0 || to_master_.size() > 0;
}

MemChannel::MemChannel(std::shared_ptr<MemBus> bus) : bus_(std::move(bus)) {
  if (!bus_) throw std::invalid_argument("MemChannel: no bus");
}

can::TxStatus MemChannel::send(const can_frame& frame) noexcept {
  if (bus_->master_push(frame)) {
    ++stats_.tx_frames;
    stats_.tx_consecutive_drops = 0;
    return can::TxStatus::kSent;
  }
  ++stats_.tx_dropped;
  ++stats_.tx_consecutive_drops;
  stats_.last_errno = ENOBUFS;
  return can::TxStatus::kDropped;
}

can::RxStatus MemChannel::receive(can::RxFrame& out) noexcept {
  stats_.rx_kernel_drops = bus_->rx_overflows();
  if (!bus_->master_pop(out)) return can::RxStatus::kNone;
  ++stats_.rx_frames;
  return can::RxStatus::kData;
}

}  // namespace tau::canopen
