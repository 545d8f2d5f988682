#pragma once
// A FAULT_RESET: one reset edge to the drives, then the outcome, known when the drives report
// no fault (cleared) or when the reset timeout has passed (refused). The timeout runs from the
// end of the drives' own part (DriveFeedback::recovering).
#include <cstdint>

#include "tau/loop/drive_bus.hpp"
#include "tau/loop/messages.hpp"

namespace tau::loop {

class FaultReset {
 public:
  enum class Outcome : std::uint8_t { kRunning, kCleared, kFailed };

  explicit FaultReset(double timeout_s) noexcept
      : timeout_ns_(static_cast<std::int64_t>(timeout_s * 1e9)) {}

  /// Starts the reset asked by `cmd` at `now_ns`; false when one already runs.
  bool begin(const Command& cmd, std::int64_t now_ns) noexcept;
  /// Every cycle in fault while pending(): sets the request's reset edge (one per command)
  /// and tells the outcome; after kCleared or kFailed nothing is pending.
  Outcome step(std::int64_t now_ns, const DriveFeedback& fb, DriveRequest& request) noexcept;
  /// The reset ends without an answer (the loop left fault otherwise).
  void cancel() noexcept { pending_ = false; }
  [[nodiscard]] bool pending() const noexcept { return pending_; }
  /// Who asked (client, seq), for the reply.
  [[nodiscard]] Command command() const noexcept {
    return Command{client_, seq_, CommandKind::kFaultReset};
  }

 private:
  std::int64_t timeout_ns_;
  std::int64_t until_ns_ = 0;
  std::uint64_t seq_ = 0;
  std::uint32_t client_ = 0;
  bool pending_ = false;
  bool edge_ = false;  ///< ask the bus for a reset this cycle
};

}  // namespace tau::loop
