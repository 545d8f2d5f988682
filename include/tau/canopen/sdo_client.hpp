#pragma once
// SDO client for one drive (expedited transfers, segmented uploads when the server answers
// with one, segmented downloads of more than 4 bytes; block transfers are not used): at most one transfer in flight. begin() arms it, pump()
// sends the request; after a timeout it aborts that request (so the server never sees two
// copies of one transfer) and sends it again, up to the retries, then gives up with an abort;
// on_response() matches the server's answer. No I/O and no clock of its own:
// the frames to send come back to the caller, the time comes in. A failed transfer is told as
// data by error() (sdo_error.hpp) and as text by error_text(). Real-time safe, except
// error_text() (off the RT path).
#include <linux/can.h>

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "tau/canopen/frames.hpp"
#include "tau/canopen/sdo_error.hpp"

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
  std::uint32_t expected = 0;   ///< kMismatch: what the read should have given (under `mask`)
  std::uint32_t mask = 0;       ///< kMismatch: the bits compared
  const char* what = "";        ///< kMismatch: what the object says (static text)
  std::uint32_t abort_code = 0;
  bool client_abort = false;    ///< kAborted by us: the server broke the protocol (toggle, size)
  std::int64_t deadline_ns = 0;
  std::uint8_t retries_left = 0;
  // A segmented upload (the server chose it: an object longer than 4 bytes, e.g. 0x1008), or a
  // segmented download (begin_bytes() of more than 4 bytes).
  bool segmented = false;            ///< in the segment phase
  bool toggle = false;               ///< toggle of the next segment (request or download segment)
  bool bytes = false;                ///< a download of data[0..length) (begin_bytes())
  std::uint32_t announced = 0;       ///< size the server announced (0 = not indicated)
  std::uint16_t length = 0;          ///< bytes received; a download: bytes to send
  std::uint16_t offset = 0;          ///< a segmented download: bytes sent so far
  std::array<char, 256> data{};      ///< the bytes of an upload, or of a download to send
};

class SdoClient {
 public:
  SdoClient() = default;
  SdoClient(std::uint8_t node_id, std::uint32_t timeout_ms, std::uint8_t retries) noexcept
      : node_id_(node_id), timeout_ms_(timeout_ms), retries_(retries) {}

  /// Arms a read of index:subindex, or a write of `value` in `size` bytes (1..4).
  void begin(bool read, std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
             std::uint8_t size) noexcept;
  /// Arms a write of `bytes` (1..256): expedited up to 4 bytes, else a segmented download
  /// (initiate with the size, then 7-byte segments with alternating toggles). False when
  /// `bytes` is empty or too long (nothing armed).
  [[nodiscard]] bool begin_bytes(std::uint16_t index, std::uint8_t subindex,
                                 std::string_view bytes) noexcept;
  /// Forgets the transfer (a late answer to it is then ignored).
  void reset() noexcept { transfer_ = SdoTransfer{}; }
  /// Sends the request when due (first time, or after a timeout): true with the frame in `out`.
  [[nodiscard]] bool pump(std::int64_t now_ns, can_frame& out) noexcept;
  /// Matches a server answer; true when `out` holds a frame to send (the first segment request
  /// of a segmented upload).
  [[nodiscard]] bool on_response(const Sdo& response, can_frame& out) noexcept;
  /// A segment of the segmented upload in progress; true when `out` holds a frame to send (the
  /// next segment request, or an abort: wrong toggle 0x05030000, more than the buffer or than
  /// announced 0x05040005, a last segment short of the announced size 0x06070010).
  [[nodiscard]] bool on_segment(const SdoSegment& segment, std::int64_t now_ns,
                                can_frame& out) noexcept;
  /// A download segment response; true when `out` holds a frame to send (the next segment, or
  /// an abort: wrong toggle 0x05030000).
  [[nodiscard]] bool on_download_segment_response(const SdoSegment& segment, std::int64_t now_ns,
                                                  can_frame& out) noexcept;
  /// The bytes an upload returned: a segmented upload's data, an expedited one's `size` bytes.
  [[nodiscard]] std::string_view data() const noexcept {
    return {transfer_.data.data(), transfer_.length};
  }
  /// A read that came back with another value than `expected` in the bits of `mask` (set by
  /// whoever compares it); `what` names the check in the error text (static).
  void mark_mismatch(std::uint32_t expected, std::uint32_t mask, const char* what) noexcept {
    transfer_.result = SdoResult::kMismatch;
    transfer_.expected = expected;
    transfer_.mask = mask;
    transfer_.what = what;
  }
  /// Done with the result: back to idle.
  void acknowledge() noexcept { transfer_.result = SdoResult::kIdle; }

  [[nodiscard]] const SdoTransfer& transfer() const noexcept { return transfer_; }
  [[nodiscard]] SdoResult result() const noexcept { return transfer_.result; }
  [[nodiscard]] bool pending() const noexcept { return transfer_.result == SdoResult::kPending; }
  [[nodiscard]] bool failed() const noexcept {
    return transfer_.result == SdoResult::kAborted || transfer_.result == SdoResult::kTimedOut ||
           transfer_.result == SdoResult::kMismatch;
  }

  /// The failed transfer as data (node, object, kind, abort code or read-back values); meant
  /// for a transfer that failed().
  [[nodiscard]] SdoError error() const noexcept;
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
