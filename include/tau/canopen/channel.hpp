#pragma once
// The frame transport the CANopen master runs on: a SocketCAN endpoint in production and on
// vcan, an in-process fake in unit tests. send()/receive() are real-time safe (noexcept,
// non-blocking); wait_readable() is for the start-up phase only.
#include <linux/can.h>

#include "tau/can/socketcan.hpp"

namespace tau::canopen {

class Channel {
 public:
  virtual ~Channel() = default;
  virtual can::TxStatus send(const can_frame& frame) noexcept = 0;
  virtual can::RxStatus receive(can::RxFrame& out) noexcept = 0;
  /// Blocks up to timeout_ms until a frame may be readable. Not for the real-time path.
  virtual bool wait_readable(int timeout_ms) noexcept = 0;
  /// Kernel drop counter of the receive queue (SO_RXQ_OVFL), 0 where there is none.
  [[nodiscard]] virtual std::uint32_t rx_kernel_drops() const noexcept { return 0; }
};

/// Channel over a SocketCAN endpoint it owns.
class EndpointChannel final : public Channel {
 public:
  explicit EndpointChannel(const can::EndpointConfig& config) : endpoint_(config) {}
  can::TxStatus send(const can_frame& frame) noexcept override { return endpoint_.send(frame); }
  can::RxStatus receive(can::RxFrame& out) noexcept override { return endpoint_.receive(out); }
  bool wait_readable(int timeout_ms) noexcept override { return endpoint_.wait_readable(timeout_ms); }
  [[nodiscard]] std::uint32_t rx_kernel_drops() const noexcept override {
    return endpoint_.stats().rx_kernel_drops;
  }
  [[nodiscard]] can::Endpoint& endpoint() noexcept { return endpoint_; }

 private:
  can::Endpoint endpoint_;
};

}  // namespace tau::canopen
