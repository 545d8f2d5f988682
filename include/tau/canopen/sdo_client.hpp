#pragma once
// Expedited SDO client for one drive: at most one transfer in flight. begin() arms it, pump()
// sends the request (again after each timeout, up to the retries, then gives up with an abort
// to the server), on_response() matches the server's answer. No I/O and no clock of its own:
// the frames to send come back to the caller, the time comes in. Real-time safe, except
// error_text() (off the RT path).
#include <linux/can.h>

#include <cstdint>
#include <string>

#include "tau/canopen/frames.hpp"

namespace tau::canopen {

enum class SdoResult : std::uint8_t { kIdle, kPending, kDone, kAborted, kTimedOut, kMismatch };

struct SdoTransfer {
  SdoResult result = SdoResult::kIdle;
  bool sent = false;
  bool read = false;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 0;
  std::uint32_t value = 0;      ///< written value, or the value read
  std::uint32_t abort_code = 0;
  std::int64_t deadline_ns = 0;
  std::uint8_t retries_left = 0;
};

class SdoClient {
 public:
  SdoClient() = default;
  SdoClient(std::uint8_t node_id, std::uint32_t timeout_ms, std::uint8_t retries) noexcept
      : node_id_(node_id), timeout_ms_(timeout_ms), retries_(retries) {}

  /// Arms a read of index:subindex, or a write of `value` in `size` bytes (1..4).
  void begin(bool read, std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
             std::uint8_t size) noexcept;
  /// Forgets the transfer (a late answer to it is then ignored).
  void reset() noexcept { transfer_ = SdoTransfer{}; }
  /// Sends the request when due (first time, or after a timeout): true with the frame in `out`.
  [[nodiscard]] bool pump(std::int64_t now_ns, can_frame& out) noexcept;
  /// Matches a server answer; true when `out` holds a frame to send (abort of a segmented upload).
  [[nodiscard]] bool on_response(const Sdo& response, can_frame& out) noexcept;
  /// A read that came back with another value than expected (set by whoever compares it).
  void mark_mismatch() noexcept { transfer_.result = SdoResult::kMismatch; }
  /// Done with the result: back to idle.
  void acknowledge() noexcept { transfer_.result = SdoResult::kIdle; }

  [[nodiscard]] const SdoTransfer& transfer() const noexcept { return transfer_; }
  [[nodiscard]] SdoResult result() const noexcept { return transfer_.result; }
  [[nodiscard]] bool pending() const noexcept { return transfer_.result == SdoResult::kPending; }
  [[nodiscard]] bool failed() const noexcept {
    return transfer_.result == SdoResult::kAborted || transfer_.result == SdoResult::kTimedOut ||
           transfer_.result == SdoResult::kMismatch;
  }

  /// "drive node 2: SDO write 0x6060:00 = 8 aborted with 0x06090030 (...)" + " " + what. Off RT.
  [[nodiscard]] std::string error_text(const char* what) const;

 private:
  std::uint8_t node_id_ = 0;
  std::uint32_t timeout_ms_ = 200;
  std::uint8_t retries_ = 0;
  SdoTransfer transfer_{};
};

/// "drive node 2", the name used in every start-up error.
[[nodiscard]] std::string node_name(std::uint8_t node_id);

}  // namespace tau::canopen
