#pragma once
// The frame transport the CANopen master runs on: a SocketCAN endpoint in production and on
// vcan, an in-process fake in unit tests. send()/receive() are real-time safe (noexcept,
// non-blocking); wait_readable() is for the start-up phase only.
//
// The channel is the one place that counts what happened on the link (frames sent, TX drops and
// failures, kernel RX drops) and follows the controller error state from the error frames it
// receives; the master reports those figures as they are.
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
  /// Link counters: TX sent/dropped/failed and consecutive drops, SO_RXQ_OVFL drops.
  [[nodiscard]] virtual const can::EndpointStats& stats() const noexcept = 0;
  /// CAN controller error state after the error frames received so far.
  [[nodiscard]] virtual can::ControllerState controller_state() const noexcept = 0;
};

/// Channel over a SocketCAN endpoint it owns.
class EndpointChannel final : public Channel {
 public:
  explicit EndpointChannel(const can::EndpointConfig& config) : endpoint_(config) {}
  can::TxStatus send(const can_frame& frame) noexcept override { return endpoint_.send(frame); }
  can::RxStatus receive(can::RxFrame& out) noexcept override { return endpoint_.receive(out); }
  bool wait_readable(int timeout_ms) noexcept override { return endpoint_.wait_readable(timeout_ms); }
  [[nodiscard]] const can::EndpointStats& stats() const noexcept override { return endpoint_.stats(); }
  [[nodiscard]] can::ControllerState controller_state() const noexcept override { return endpoint_.state(); }
  [[nodiscard]] can::Endpoint& endpoint() noexcept { return endpoint_; }

 private:
  can::Endpoint endpoint_;
};

}  // namespace tau::canopen
