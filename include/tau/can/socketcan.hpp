#pragma once
// SocketCAN raw endpoint, the way candump.c uses it: a non-blocking CAN_RAW socket bound to one
// interface, CAN_RAW_FILTER for the identifiers we want, CAN_RAW_ERR_FILTER for error frames,
// SO_RXQ_OVFL for the kernel's per-socket drop counter and SO_TIMESTAMPNS receive timestamps
// through recvmsg(). Loopback stays on by default: on vcan it is how other local sockets (the
// fake drive, candump) see our frames (reference §4.5).
//
// Construction and destruction are off the real-time path (may throw std::system_error).
// send() and receive() are noexcept, never block and never allocate: a full TX queue
// (ENOBUFS/EAGAIN) drops the frame and counts it, the caller decides when repeated drops
// become a fault (consecutive_tx_drops()).
#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace tau::can {

/// Filter that matches exactly one 11-bit identifier (no EFF, no RTR); the kernel fast path.
[[nodiscard]] constexpr can_filter exact_sff(canid_t id) noexcept {
  return can_filter{id, CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_SFF_MASK};
}

/// Error classes subscribed by default: everything that says something about the link, except
/// lost arbitration (normal on a busy bus, ros_canopen PR #266) and bus errors (they flood).
inline constexpr can_err_mask_t kDefaultErrorMask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL |
                                                    CAN_ERR_PROT | CAN_ERR_TRX | CAN_ERR_ACK |
                                                    CAN_ERR_BUSOFF | CAN_ERR_RESTARTED |
                                                    CAN_ERR_CNT;

struct EndpointConfig {
  std::string interface = "vcan0";
  /// Identifiers to receive. Empty = receive every data frame (the kernel default).
  std::vector<can_filter> filters;
  can_err_mask_t error_mask = kDefaultErrorMask;  ///< 0 = no error frames
  bool loopback = true;          ///< CAN_RAW_LOOPBACK; keep on for vcan
  bool receive_own = false;      ///< CAN_RAW_RECV_OWN_MSGS
  int receive_buffer_bytes = 0;  ///< SO_RCVBUF; 0 = kernel default
  int send_buffer_bytes = 0;     ///< SO_SNDBUF; 0 = kernel default
};

/// CAN controller error state (ISO 11898: 0-95 active, 96-127 warning, 128-255 passive).
enum class ControllerState : std::uint8_t { kErrorActive, kErrorWarning, kErrorPassive, kBusOff };
[[nodiscard]] std::string_view to_string(ControllerState state) noexcept;

/// Decoded content of one error frame (CAN_ERR_FLAG set; linux/can/error.h).
struct ErrorFrame {
  std::uint32_t classes = 0;  ///< CAN_ERR_* class bits from can_id
  bool tx_timeout = false;
  bool lost_arbitration = false;
  bool controller = false;      ///< CAN_ERR_CRTL: see rx/tx_* below
  bool rx_overflow = false;
  bool tx_overflow = false;
  bool warning = false;         ///< RX or TX error warning
  bool passive = false;         ///< RX or TX error passive
  bool back_to_active = false;  ///< CAN_ERR_CRTL_ACTIVE
  bool protocol = false;
  bool transceiver = false;
  bool no_ack = false;
  bool bus_off = false;
  bool bus_error = false;
  bool restarted = false;
  bool counters_valid = false;  ///< CAN_ERR_CNT
  std::uint8_t tx_error_count = 0;
  std::uint8_t rx_error_count = 0;
};

/// Decodes an error frame. False if `frame` is not one (CAN_ERR_FLAG clear or DLC != 8).
[[nodiscard]] bool decode_error_frame(const can_frame& frame, ErrorFrame& out) noexcept;
/// Next controller state after an error frame (bus-off > passive > warning; "restarted" and
/// "back to error active" return to active; counters refine it when valid).
[[nodiscard]] ControllerState next_state(ControllerState current, const ErrorFrame& error) noexcept;
/// One-line description of an error frame, into a caller buffer; returns the used length.
std::size_t describe(const ErrorFrame& error, char* buffer, std::size_t size) noexcept;

struct RxFrame {
  can_frame frame{};
  std::int64_t timestamp_ns = 0;  ///< kernel receive time, CLOCK_REALTIME (0 if not delivered)
};

enum class RxStatus : std::uint8_t {
  kNone,    ///< nothing to read (EAGAIN)
  kData,    ///< a data frame is in `out`
  kError,   ///< an error frame is in `out`; decoded into last_error(), state() updated
  kFailed,  ///< a read error other than EAGAIN (counted)
};

enum class TxStatus : std::uint8_t {
  kSent,
  kDropped,  ///< TX queue full (ENOBUFS/EAGAIN): not sent, counted
  kFailed,   ///< any other error (e.g. ENETDOWN): not sent, counted
};

struct EndpointStats {
  std::uint64_t rx_frames = 0;        ///< data frames received
  std::uint64_t rx_error_frames = 0;  ///< error frames received
  std::uint64_t rx_failures = 0;      ///< recvmsg failures other than EAGAIN, short reads
  std::uint32_t rx_kernel_drops = 0;  ///< SO_RXQ_OVFL: frames the kernel dropped for this socket
  std::uint64_t tx_frames = 0;
  std::uint64_t tx_dropped = 0;          ///< ENOBUFS/EAGAIN
  std::uint64_t tx_failures = 0;         ///< other send errors
  std::uint32_t tx_consecutive_drops = 0;  ///< drops+failures since the last successful send
  int last_errno = 0;
};

class Endpoint {
 public:
  /// Opens and binds the socket; throws std::system_error naming the interface and the step.
  explicit Endpoint(const EndpointConfig& config);
  ~Endpoint();
  Endpoint(Endpoint&& other) noexcept;
  Endpoint& operator=(Endpoint&& other) noexcept;
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;

  /// Sends one classic CAN frame. Real-time safe.
  TxStatus send(const can_frame& frame) noexcept;
  /// Reads one frame if available. Real-time safe.
  RxStatus receive(RxFrame& out) noexcept;

  /// Most frames one send_batch()/receive_batch() system call moves (sendmmsg/recvmmsg).
  static constexpr std::size_t kBatch = 64;
  /// Sends `frames` in order with sendmmsg(), kBatch per system call; a frame the kernel
  /// refuses is dropped and counted exactly as send() would, the rest still go. Returns the
  /// number sent. Real-time safe. Where every system call is expensive (User-Mode Linux: each
  /// one is a ptrace round trip on the host) this is what keeps a burst of replies together.
  std::size_t send_batch(std::span<const can_frame> frames) noexcept;
  /// Reads up to out.size() data frames with recvmmsg(), kBatch per system call, with their
  /// kernel timestamps; error frames on the way are decoded into state()/last_error() as by
  /// receive() and not returned. Returns the number of data frames in `out` (0 = none waiting).
  /// Real-time safe.
  std::size_t receive_batch(std::span<RxFrame> out) noexcept;
  /// Waits up to timeout_ms for a readable socket (poll). Not for the real-time path.
  bool wait_readable(int timeout_ms) const noexcept;

  [[nodiscard]] int fd() const noexcept { return fd_; }
  [[nodiscard]] const std::string& interface() const noexcept { return interface_; }
  [[nodiscard]] const EndpointStats& stats() const noexcept { return stats_; }
  [[nodiscard]] ControllerState state() const noexcept { return state_; }
  [[nodiscard]] const ErrorFrame& last_error() const noexcept { return last_error_; }
  [[nodiscard]] std::uint32_t consecutive_tx_drops() const noexcept {
    return stats_.tx_consecutive_drops;
  }

 private:
  /// Timestamp, drop counter and error-frame handling of one received message.
  RxStatus accept(msghdr& msg, RxFrame& out) noexcept;

  int fd_ = -1;
  std::string interface_;
  EndpointStats stats_{};
  ControllerState state_ = ControllerState::kErrorActive;
  ErrorFrame last_error_{};
};

}  // namespace tau::can
