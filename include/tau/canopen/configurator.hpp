#pragma once
// SDO configuration of one drive: the list of steps built from its DriveConfig and the
// MasterConfig: first the checks of what the node is, before anything is written (0x1000 a
// CiA 402 device, 0x6502 bit 7 cyclic synchronous position, 0x1018 vendor/product/revision
// where the configuration names them), then the power stage brought down by SDO (quick stop,
// wait, disable voltage, checked: a drive left in Operation enabled, e.g. while its PDOs were
// lost, refuses parameters and must not stay powered without a master), then the drive's own
// parameters (DriveConfig::parameters, in order), then modes, 0x60C2, 0x1006, following error, abort
// option, 0x1016, PDO mapping by the CiA 301 procedure, 0x1017; and the sequencer that runs the list through the drive's
// SdoClient, one request in flight, after NMT enter pre-operational. build_steps() is off the
// RT path; begin()/step() are real-time safe (start-up and reconfiguration from the cycle).
#include <linux/can.h>

#include <array>
#include <cstddef>
#include <cstdint>

#include "tau/canopen/config.hpp"
#include "tau/canopen/sdo_client.hpp"

namespace tau::canopen {

/// Where the sequencer's frames go (the master's counted transmit).
class FrameSink {
 public:
  virtual void transmit(const can_frame& frame) noexcept = 0;

 protected:
  ~FrameSink() = default;
};

struct SdoStep {
  bool read = false;  ///< read and compare with `value` (in the bits of `mask`) instead of writing
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 0;  ///< the object's size: a read answered without a size uses these bytes
  std::uint32_t value = 0;
  std::uint32_t mask = 0xFFFFFFFFU;
  const char* what = "";  ///< a read: what it checks, for the error (static text)
  /// A read: while it does not hold, ask again (every Configurator::kPollPeriodNs) for up to
  /// this long from the first request; 0 = one read.
  std::uint16_t poll_ms = 0;
  /// A polled read that still does not hold after poll_ms goes on to the next step (the steps
  /// after it decide) instead of failing.
  bool give_up_quietly = false;
};

struct SdoSteps {
  /// The master's own steps (at most 60: 5 checks, 4 power steps, 14 objects, 3 PDOs of 13) +
  /// the drive's own.
  static constexpr std::size_t kMax = 64 + kMaxParameterWrites;
  std::array<SdoStep, kMax> steps{};
  std::size_t count = 0;
};

/// The configuration of `drive` in order. `master` must have passed validate().
[[nodiscard]] SdoSteps build_steps(const DriveConfig& drive, const MasterConfig& master);

class Configurator {
 public:
  enum class Progress : std::uint8_t { kIdle, kBusy, kDone, kFailed };
  static constexpr std::int64_t kPollPeriodNs = 10'000'000;  ///< between the reads of a poll

  Configurator() = default;
  Configurator(std::uint8_t node_id, const SdoSteps& steps) noexcept : node_id_(node_id), steps_(steps) {}

  /// Starts the list from the top (again); forgets the SDO transfer in flight.
  void begin(SdoClient& sdo) noexcept;
  /// Sends what is due: NMT enter pre-operational first (a Stopped drive does not answer SDO),
  /// then one step at a time. kDone once, after the last step; kFailed on an abort, a timeout
  /// or a read-back mismatch (the transfer in `sdo` says which).
  Progress step(SdoClient& sdo, std::int64_t now_ns, FrameSink& sink) noexcept;

  [[nodiscard]] bool running() const noexcept { return running_; }

 private:
  std::uint8_t node_id_ = 0;
  SdoSteps steps_{};
  bool running_ = false;
  bool preop_pending_ = false;
  std::size_t next_ = 0;
  std::int64_t step_began_ns_ = 0;  ///< the first request of steps_[next_]
  bool step_begun_ = false;
  std::int64_t poll_at_ns_ = 0;  ///< a poll's next read, not before
};

}  // namespace tau::canopen
