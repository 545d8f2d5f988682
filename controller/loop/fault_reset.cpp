#include "tau/loop/fault_reset.hpp"

#include <algorithm>

namespace tau::loop {

bool FaultReset::begin(const Command& cmd, std::int64_t now_ns) noexcept {
  if (pending_) return false;
  pending_ = true;
  edge_ = true;
  until_ns_ = now_ns + timeout_ns_;
  client_ = cmd.client_id;
  seq_ = cmd.seq;
  return true;
}

FaultReset::Outcome FaultReset::step(std::int64_t now_ns, const DriveFeedback& fb,
                                     DriveRequest& request) noexcept {
  request.fault_reset = edge_;  // one edge per FAULT_RESET command
  request.power_off = false;    // the reset walks the drives down itself
  const bool edge_sent = !edge_;
  edge_ = false;
  // A drive configured again by the reset (SDO, bounded by the master's SDO timeouts): the
  // outcome comes when that is done; the timeout runs from there.
  if (fb.recovering) until_ns_ = std::max(until_ns_, now_ns + timeout_ns_);
  if (edge_sent && !fb.fault) {
    pending_ = false;
    return Outcome::kCleared;
  }
  if (now_ns >= until_ns_) {
    pending_ = false;
    return Outcome::kFailed;
  }
  return Outcome::kRunning;
}

}  // namespace tau::loop
