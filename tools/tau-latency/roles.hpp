#pragma once
// tau-latency's DDS sides, each run in a process of its own (tau-latency --role ...), so DDS
// carries every sample over the network stack as between a cell and its robot (Cyclone
// delivers locally, without the network, between entities of one process):
//   client  the cell: enables the robot, writes JOGs that alternate in direction, each after
//           the robot came to rest, and prints one line per command: "command WRITE_NS 0|1"
//           (CLOCK_MONOTONIC just before dds_write; 1 = the reply accepted it)
//   pong    echoes every tau_msg_Command on <prefix>/latency_ping to <prefix>/latency_pong
//   ping    (in tau-latency's own process) times round trips against a pong process
#include <cstdint>
#include <vector>

#include "tau/dds/dds.hpp"

namespace tau::latency {

struct ClientOptions {
  dds::BridgeConfig dds;
  int count = 1000;                    ///< JOG commands
  std::int64_t period_ns = 1'000'000;  ///< the loop's period: the random pause's unit [ns]
  double jog_speed_m_s = 0.02;         ///< along world x, alternating in sign
  double jog_timeout_s = 0.01;         ///< the jog stops by itself after this
  int rest_periods = 2;  ///< at rest, a random pause of rest_periods .. +2 periods before a JOG
};

/// The cell's side; returns the exit status (0: every command answered, 1: a failure, said on
/// stderr).
int run_client(const ClientOptions& options);

/// Echoes pings until the ping side sends its end (kind −1) or 60 s pass without one; returns
/// the exit status.
int run_pong(const dds::BridgeConfig& dds);

struct PingResult {
  std::vector<std::int64_t> round_trip_ns;  ///< one per answered ping [ns]
  int lost = 0;                             ///< pings without an echo within 1 s
};

/// `count` pings, one at a time, each after a random pause of 0..2 periods; throws
/// dds::DdsError when no pong process matches within 30 s.
PingResult run_ping(const dds::BridgeConfig& dds, int count, std::int64_t period_ns);

}  // namespace tau::latency
