#include "tau/service/flight_recorder.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace tau::service {

namespace {

std::int32_t clamp_ns(std::int64_t ns) noexcept {
  constexpr std::int64_t kMax = std::numeric_limits<std::int32_t>::max();
  if (ns > kMax) return static_cast<std::int32_t>(kMax);
  if (ns < -kMax) return static_cast<std::int32_t>(-kMax);
  return static_cast<std::int32_t>(ns);
}

}  // namespace

FlightRecord make_flight_record(std::int64_t deadline_ns, const loop::CycleStats& timing,
                                const loop::Controller& controller,
                                const canopen::DriveStates& drives) noexcept {
  FlightRecord r;
  r.time_ns = deadline_ns;
  r.cycle = controller.cycles();
  r.latency_ns = clamp_ns(timing.last_latency_ns);
  r.compute_ns = timing.cycles > 1 ? clamp_ns(timing.last_compute_ns) : 0;
  r.fault_code = controller.fault_code();
  r.mode = static_cast<std::uint8_t>(controller.mode());
  r.stop_category = static_cast<std::int8_t>(controller.stop_category());
  r.bus_state = static_cast<std::uint8_t>(drives.bus.controller);
  r.bus_fault = drives.bus.fault ? 1 : 0;
  const loop::Vec3* tcp = controller.tcp_setpoint();
  const loop::Vec3& theta = controller.joint_setpoint();
  for (int k = 0; k < 3; ++k) {
    r.tcp_command_m[k] = tcp != nullptr ? (*tcp)[k] : std::numeric_limits<double>::quiet_NaN();
    r.joint_command_rad[k] = theta[k];
  }
  for (std::size_t i = 0; i < 3 && i < drives.count; ++i) {
    const canopen::DriveState& d = drives.drives[i];
    r.joint_actual_rad[i] =
        d.position_valid ? d.position_rad : std::numeric_limits<double>::quiet_NaN();
    r.target_counts[i] = d.target_sent_counts;
    r.actual_counts[i] = d.position_actual_counts;
    r.controlword[i] = d.controlword_sent;
    r.statusword[i] = d.statusword;
    r.drive_faults[i] = d.faults;
  }
  r.error_frames = static_cast<std::uint32_t>(drives.bus.error_frames);
  r.tx_dropped = static_cast<std::uint32_t>(drives.bus.tx_dropped);
  r.tx_failures = static_cast<std::uint32_t>(drives.bus.tx_failures);
  r.rx_kernel_drops = drives.bus.rx_kernel_drops;
  return r;
}

FlightRecorder::FlightRecorder(std::size_t capacity, std::size_t after_fault,
                               std::size_t side_capacity)
    : after_fault_(after_fault) {
  if (capacity < 2) throw std::invalid_argument("flight recorder: at least 2 cycles");
  // value-initialised: every page is written here, not first in the loop
  ring_.resize(capacity);
  side_.resize(side_capacity);
}

void FlightRecorder::append(const FlightRecord& r) noexcept {
  ring_[written_ % ring_.size()] = r;
  ++written_;
}

void FlightRecorder::keep_aside(const FlightRecord& r) noexcept {
  if (side_count_ == side_.size()) {
    lost_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  side_[(side_head_ + side_count_) % side_.size()] = r;
  ++side_count_;
}

void FlightRecorder::record(const FlightRecord& r) noexcept {
  last_ = r;
  std::uint8_t phase = phase_.load(std::memory_order_acquire);
  if (phase == kReleased) {
    phase_.store(kRecording, std::memory_order_relaxed);
    phase = kRecording;
  }
  if (phase == kFrozen) {
    keep_aside(r);
  } else if (side_count_ == 0) {
    append(r);
  } else {
    // What came while the ring was frozen goes in first, a few cycles' worth per cycle (a
    // bounded copy), and this cycle behind it.
    for (std::size_t k = 0; k < kDrainPerCycle && side_count_ > 0; ++k) {
      append(side_[side_head_]);
      side_head_ = (side_head_ + 1) % side_.size();
      --side_count_;
    }
    if (side_count_ == 0) {
      append(r);
    } else {
      keep_aside(r);
    }
  }
  if (fault_countdown_ > 0) --fault_countdown_;
  // A recording is frozen only with the ring complete up to this cycle.
  if (phase != kRecording || side_count_ != 0) return;
  if (fault_countdown_ == 0) {
    fault_countdown_ = -1;
    freeze(pending_fault_);
    return;
  }
  if (request_.load(std::memory_order_acquire) == kAsked) {
    FlightTrigger why;
    why.kind = FlightTrigger::Kind::kRequest;
    why.client_id = request_client_;
    why.seq = request_seq_;
    why.trigger_ns = r.time_ns;
    why.trigger_cycle = r.cycle;
    request_.store(kTaken, std::memory_order_relaxed);
    freeze(why);
  }
}

void FlightRecorder::on_fault(std::uint32_t code) noexcept {
  if (fault_countdown_ >= 0) return;  // the window of an earlier fault covers this one
  pending_fault_ = FlightTrigger{};
  pending_fault_.kind = FlightTrigger::Kind::kFault;
  pending_fault_.fault_code = code;
  pending_fault_.trigger_ns = last_.time_ns;
  pending_fault_.trigger_cycle = last_.cycle;
  fault_countdown_ = static_cast<std::int64_t>(after_fault_);
  if (fault_countdown_ == 0 && side_count_ == 0 &&
      phase_.load(std::memory_order_relaxed) == kRecording) {
    fault_countdown_ = -1;
    freeze(pending_fault_);
  }
}

void FlightRecorder::finish() noexcept {
  if (fault_countdown_ < 0) return;
  std::uint8_t phase = phase_.load(std::memory_order_acquire);
  if (phase == kReleased) {
    phase_.store(kRecording, std::memory_order_relaxed);
    phase = kRecording;
  }
  if (phase != kRecording) return;  // the dumper has not taken the one before: it stays
  for (; side_count_ > 0; --side_count_) {
    append(side_[side_head_]);
    side_head_ = (side_head_ + 1) % side_.size();
  }
  fault_countdown_ = -1;
  freeze(pending_fault_);
}

void FlightRecorder::freeze(const FlightTrigger& why) noexcept {
  frozen_why_ = why;
  frozen_why_.lost = lost_.load(std::memory_order_relaxed);
  frozen_written_ = written_;
  phase_.store(kFrozen, std::memory_order_release);
}

bool FlightRecorder::request(std::uint32_t client_id, std::uint64_t seq) noexcept {
  std::uint8_t expected = kIdle;
  // Claim the slot first (kTaken keeps the loop away), fill it, then hand it to the loop.
  if (!request_.compare_exchange_strong(expected, kTaken, std::memory_order_acquire)) {
    return false;
  }
  request_client_ = client_id;
  request_seq_ = seq;
  request_.store(kAsked, std::memory_order_release);
  return true;
}

void FlightRecorder::request_done() noexcept {
  request_.store(kIdle, std::memory_order_release);
}

bool FlightRecorder::take(std::vector<FlightRecord>& out, FlightTrigger& why) {
  if (phase_.load(std::memory_order_acquire) != kFrozen) return false;
  const std::size_t n = ring_.size();
  const std::size_t count = frozen_written_ < n ? static_cast<std::size_t>(frozen_written_) : n;
  out.resize(count);
  const std::size_t first = static_cast<std::size_t>((frozen_written_ - count) % n);
  const std::size_t head = std::min(count, n - first);
  std::memcpy(out.data(), ring_.data() + first, head * sizeof(FlightRecord));
  std::memcpy(out.data() + head, ring_.data(), (count - head) * sizeof(FlightRecord));
  why = frozen_why_;
  phase_.store(kReleased, std::memory_order_release);
  return true;
}

}  // namespace tau::service
