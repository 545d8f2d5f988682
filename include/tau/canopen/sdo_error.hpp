#pragma once
// A failed SDO transfer as data (after lely-core's SdoError(netid, id, idx, subidx, ec)): which
// drive, which object, what went wrong, and the abort code. SdoClient::error() makes it
// (real-time safe); the master throws it off the RT path as SdoFailure, a std::runtime_error
// whose what() is the same line users have always seen ("drive node 2: SDO write 0x60C2:01 = 20
// aborted with 0x06090031 (...)"), so callers and tests compare fields instead of text.
#include <cstdint>
#include <iosfwd>
#include <stdexcept>
#include <string>

namespace tau::canopen {

struct SdoError {
  enum class Kind : std::uint8_t {
    kAbort,     ///< the server aborted; abort_code is its code
    kProtocol,  ///< we aborted: the server broke the protocol (toggle, sizes); abort_code is ours
    kTimeout,   ///< no answer within the timeout, every try; abort_code 0x05040000 (sent)
    kReadBack,  ///< the read came through with another value: value, expected, mask
  };
  std::uint8_t node = 0;  ///< node-ID of the server (the drive)
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  bool read = false;  ///< an upload; false: a download
  Kind kind = Kind::kAbort;
  std::uint32_t abort_code = 0;  ///< kAbort, kProtocol, kTimeout; 0 for kReadBack
  std::uint32_t value = 0;       ///< kReadBack: what was read; else 0
  std::uint32_t expected = 0;    ///< kReadBack: what it should have been (under `mask`); else 0
  std::uint32_t mask = 0;        ///< kReadBack: the bits compared; else 0

  friend bool operator==(const SdoError&, const SdoError&) = default;
};

/// "abort", "protocol", "timeout", "read-back".
[[nodiscard]] const char* to_string(SdoError::Kind kind) noexcept;
/// The fields on one line, for test failures and logs ("node 2 write 0x60C2:01 abort
/// 0x06090031"); the user-facing text is SdoClient::error_text().
std::ostream& operator<<(std::ostream& os, const SdoError& error);

/// The exception the master throws for a failed SDO transfer (start-up configuration, the
/// off-cycle sdo_read/sdo_write calls); what() is the message text, error() the fields.
class SdoFailure : public std::runtime_error {
 public:
  SdoFailure(const SdoError& error, const std::string& message)
      : std::runtime_error(message), error_(error) {}
  [[nodiscard]] const SdoError& error() const noexcept { return error_; }

 private:
  SdoError error_;
};

}  // namespace tau::canopen
