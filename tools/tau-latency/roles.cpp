#include "roles.hpp"

#include <time.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>
#include <random>
#include <string>
#include <thread>

#include "tau-cell/endpoint.hpp"
#include "tau.h"
#include "tau/dds/entities.hpp"

namespace tau::latency {
namespace {

constexpr int kDiscoveryTimeoutMs = 30'000;
constexpr int kReplyTimeoutMs = 10'000;
constexpr int kEchoTimeoutMs = 1000;
constexpr int kPongIdleMs = 60'000;
constexpr int kEndKind = -1;  ///< the ping side's last sample: the pong process ends

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// A pause of a uniformly random length in [min_ns, max_ns]: a command or ping lands at any
// phase of the loop's cycle, not right after a state sample (which the loop's cycle paces).
void random_pause(std::mt19937_64& rng, std::int64_t min_ns, std::int64_t max_ns) {
  std::uniform_int_distribution<std::int64_t> d(min_ns, max_ns);
  std::this_thread::sleep_for(std::chrono::nanoseconds(d(rng)));
}

// Waits for a state in HOLDING that has seen command `seq`: the robot is at rest after it.
bool wait_at_rest(cell::CellEndpoint& ep, std::uint64_t seq) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(kReplyTimeoutMs);
  while (std::chrono::steady_clock::now() < deadline) {
    const std::optional<tau_msg_RobotState> s = ep.next_state(100);
    if (s && s->mode == tau_msg_MODE_HOLDING && s->last_command_seq >= seq) return true;
    if (s && s->mode == tau_msg_MODE_FAULT) {
      std::cerr << "tau-latency client: the robot is in fault: " << s->fault_text << "\n";
      return false;
    }
  }
  std::cerr << "tau-latency client: the robot did not come to rest after command " << seq
            << " within " << kReplyTimeoutMs << " ms\n";
  return false;
}

std::optional<std::uint64_t> command(cell::CellEndpoint& ep, std::int32_t kind) {
  tau_msg_Command c{};
  c.kind = kind;
  const std::uint64_t seq = ep.send(c);
  const std::optional<tau_msg_CommandReply> r = ep.wait_reply(seq, kReplyTimeoutMs);
  if (!r || !r->accepted) {
    std::cerr << "tau-latency client: command kind " << kind << " "
              << (r ? std::string("rejected: ") + r->reason : std::string("not answered")) << "\n";
    return std::nullopt;
  }
  return seq;
}

}  // namespace

int run_client(const ClientOptions& o) {
  cell::CellEndpoint ep(o.dds);
  if (!ep.wait_for_robot(kDiscoveryTimeoutMs)) {
    std::cerr << "tau-latency client: no robot on domain " << o.dds.domain_id << "\n";
    return 1;
  }
  const std::optional<std::uint64_t> enabled = command(ep, tau_msg_COMMAND_ENABLE);
  if (!enabled || !wait_at_rest(ep, *enabled)) return 1;
  std::mt19937_64 rng(static_cast<std::uint64_t>(monotonic_ns()));
  std::uint64_t last = *enabled;
  for (int i = 0; i < o.count; ++i) {
    if (!wait_at_rest(ep, last)) return 1;
    // At least two periods: the drives have seen two RPDO1s at rest; at a random phase.
    random_pause(rng, o.rest_periods * o.period_ns, (o.rest_periods + 2) * o.period_ns);
    tau_msg_Command c{};
    c.kind = tau_msg_COMMAND_JOG;
    c.target[0] = (i % 2 == 0 ? 1.0 : -1.0) * o.jog_speed_m_s;
    c.timeout_s = o.jog_timeout_s;
    const std::int64_t write_ns = monotonic_ns();
    last = ep.send(c);
    const std::optional<tau_msg_CommandReply> r = ep.wait_reply(last, kReplyTimeoutMs);
    std::printf("command %lld %d\n", static_cast<long long>(write_ns), r && r->accepted ? 1 : 0);
    if (r && !r->accepted) std::cerr << "tau-latency client: JOG rejected: " << r->reason << "\n";
  }
  std::fflush(stdout);
  return command(ep, tau_msg_COMMAND_DISABLE) ? 0 : 1;
}

namespace {

// One participant with a ping and a pong topic of tau_msg_Command, and the command topic's QoS
// (tools/tau-cell/endpoint.cpp, controller/dds/robot_endpoint.cpp) on both.
struct PingPong {
  explicit PingPong(const dds::BridgeConfig& config, bool pinger) : participant(config) {
    const dds_entity_t p = participant.handle();
    const std::string prefix = config.topic_prefix;
    const dds_entity_t ping =
        dds::check(dds_create_topic(p, &tau_msg_Command_desc, (prefix + "/latency_ping").c_str(),
                                    nullptr, nullptr),
                   "dds_create_topic latency_ping");
    const dds_entity_t pong =
        dds::check(dds_create_topic(p, &tau_msg_Command_desc, (prefix + "/latency_pong").c_str(),
                                    nullptr, nullptr),
                   "dds_create_topic latency_pong");
    writer = dds::make_writer(p, pinger ? ping : pong,
                              dds::Qos().reliable().keep_all(config.command_buffer).not_durable(),
                              "dds_create_writer latency");
    reader = dds::make_reader(p, pinger ? pong : ping,
                              dds::Qos().reliable().keep_all(config.command_buffer).not_durable(),
                              "dds_create_reader latency");
    waitset = dds::make_waitset(p, reader);
  }
  bool matched() const {
    dds_publication_matched_status_t pub{};
    dds_subscription_matched_status_t sub{};
    dds::check_rc(dds_get_publication_matched_status(writer, &pub), "matched status");
    dds::check_rc(dds_get_subscription_matched_status(reader, &sub), "matched status");
    return pub.current_count > 0 && sub.current_count > 0;
  }
  dds::Participant participant;
  dds_entity_t writer = 0;
  dds_entity_t reader = 0;
  dds_entity_t waitset = 0;
};

}  // namespace

int run_pong(const dds::BridgeConfig& config) {
  PingPong pp(config, false);
  auto last_ping = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - last_ping < std::chrono::milliseconds(kPongIdleMs)) {
    if (!dds::wait_for_data(pp.waitset, 100)) continue;
    tau_msg_Command c{};
    while (dds::take_one(pp.reader, c)) {
      if (c.kind == kEndKind) return 0;
      dds::check_rc(dds_write(pp.writer, &c), "dds_write latency_pong");
      last_ping = std::chrono::steady_clock::now();
    }
  }
  std::cerr << "tau-latency pong: no ping for " << kPongIdleMs / 1000 << " s\n";
  return 1;
}

PingResult run_ping(const dds::BridgeConfig& config, int count, std::int64_t period_ns) {
  PingPong pp(config, true);
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(kDiscoveryTimeoutMs);
  while (!pp.matched()) {
    if (std::chrono::steady_clock::now() > deadline) {
      throw dds::DdsError("no pong process matched the latency topics within 30 s");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  PingResult result;
  std::mt19937_64 rng(static_cast<std::uint64_t>(monotonic_ns()));
  for (int i = 0; i < count; ++i) {
    random_pause(rng, 0, 2 * period_ns);
    tau_msg_Command ping{};
    ping.seq = static_cast<std::uint64_t>(i) + 1;
    const std::int64_t t0 = monotonic_ns();
    dds::check_rc(dds_write(pp.writer, &ping), "dds_write latency_ping");
    const std::optional<tau_msg_Command> echo = dds::take_until<tau_msg_Command>(
        pp.reader, pp.waitset, kEchoTimeoutMs,
        [&](const tau_msg_Command& c) { return c.seq == ping.seq; });
    if (echo) {
      result.round_trip_ns.push_back(monotonic_ns() - t0);
    } else {
      ++result.lost;
    }
  }
  tau_msg_Command end{};
  end.kind = kEndKind;
  dds::check_rc(dds_write(pp.writer, &end), "dds_write latency_ping");
  // The reliable writer's last sample must leave before the participant goes.
  (void)dds_wait_for_acks(pp.writer, DDS_SECS(2));
  return result;
}

}  // namespace tau::latency
