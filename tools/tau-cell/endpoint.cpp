// The cell controller's side of the cell interface (tau-cell, the tests' clients).
#include "tau-cell/endpoint.hpp"

#include <dds/dds.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include "tau/dds/entities.hpp"

namespace tau::cell {

using dds::check;
using dds::check_rc;
using dds::make_reader;
using dds::make_waitset;
using dds::make_writer;
using dds::Qos;

namespace {

// Sequence numbers start from the clock so a restarted cell client does not reuse old ones.
std::uint64_t now_us() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                        std::chrono::system_clock::now().time_since_epoch())
                                        .count());
}

std::uint32_t pick_client_id(std::uint64_t now) {
  const auto mixed = (static_cast<std::uint64_t>(::getpid()) << 20) ^ now;
  const auto id = static_cast<std::uint32_t>(mixed ^ (mixed >> 32));
  return id == 0 ? 1 : id;
}

}  // namespace

CellEndpoint::CellEndpoint(const dds::BridgeConfig& config, dds::Role role)
    : participant_(config, role), monitor_(role == dds::Role::kMonitor) {
  const dds_entity_t p = participant_.handle();
  next_seq_ = now_us();
  client_id_ = config.client_id != 0 ? config.client_id : pick_client_id(next_seq_);
  if (!monitor_) {
    // The filter before the reader (the topic entity is this participant's own).
    check_rc(
        dds_set_topic_filter_and_arg(participant_.reply_topic(), &CellEndpoint::own_reply, this),
        "dds_set_topic_filter_and_arg command_reply");
    // Readers first, so the robot discovers where to send replies before our first command;
    // in this client's partition only, where the robot writes its replies and no others.
    dds_qos_t* sq = dds::partition_qos(dds::reply_partition(config.robot_id, client_id_));
    const dds_entity_t subscriber = dds_create_subscriber(p, sq, nullptr);
    dds_delete_qos(sq);
    check(subscriber, "dds_create_subscriber command_reply (partition of this client)");
    reply_.reader = make_reader(subscriber, participant_.reply_topic(),
                                Qos().reliable().keep_all(dds::kReplyBuffer).not_durable(),
                                "dds_create_reader command_reply");
  }
  state_.reader =
      make_reader(p, participant_.state_topic(), Qos().reliable().keep_last(1).transient_local(),
                  "dds_create_reader state");
  event_.reader = make_reader(
      p, participant_.event_topic(),
      Qos().reliable().keep_last(dds::kEventReaderDepth).transient_local(dds::kEventDepth),
      "dds_create_reader event");
  status_.reader =
      make_reader(p, participant_.status_topic(), Qos().reliable().keep_last(1).transient_local(),
                  "dds_create_reader status");
  diagnostics_.reader =
      make_reader(p, participant_.diagnostics_topic(),
                  Qos().reliable().keep_last(1).transient_local(), "dds_create_reader diagnostics");
  if (!monitor_) {
    make_writers(config);
    reply_.waitset = make_waitset(p, reply_.reader);
  }
  for (Subscription* s : {&state_, &event_, &status_, &diagnostics_}) {
    s->waitset = make_waitset(p, s->reader);
  }
}

void CellEndpoint::make_writers(const dds::BridgeConfig& config) {
  const dds_entity_t p = participant_.handle();
  command_writer_ = make_writer(p, participant_.command_topic(),
                                Qos().reliable().keep_all(config.command_buffer).not_durable(),
                                "dds_create_writer command");
  setpoint_writer_ = make_writer(p, participant_.setpoint_topic(),
                                 Qos().reliable().keep_last(dds::kSetpointDepth).not_durable(),
                                 "dds_create_writer setpoint");
  heartbeat_writer_ =
      make_writer(p, participant_.heartbeat_topic(), Qos().best_effort().keep_last(1).not_durable(),
                  "dds_create_writer heartbeat");
}

CellEndpoint::~CellEndpoint() = default;

bool CellEndpoint::own_reply(const void* sample, void* self) {
  const auto& r = *static_cast<const tau_msg_CommandReply*>(sample);
  const auto& cell = *static_cast<const CellEndpoint*>(self);
  return r.robot_id == cell.participant_.config().robot_id && r.client_id == cell.client_id_;
}

bool CellEndpoint::wait_for_robot(int timeout_ms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    // Not the reply reader: the robot makes this client's reply writer when it first hears
    // from it, and waits for that match itself before the first reply.
    dds_publication_matched_status_t pub{};
    dds_subscription_matched_status_t sta{};
    check_rc(dds_get_subscription_matched_status(state_.reader, &sta), "matched status");
    if (!monitor_) {
      check_rc(dds_get_publication_matched_status(command_writer_, &pub), "matched status");
    }
    if (sta.current_count > 0 && (monitor_ || pub.current_count > 0)) {
      return true;
    }
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

void CellEndpoint::check_sends(const char* what) const {
  if (monitor_) throw dds::DdsError(std::string("a monitor sends nothing (") + what + ")");
}

std::uint64_t CellEndpoint::send(tau_msg_Command command, bool keep_seq) {
  check_sends("command");
  command.robot_id = participant_.config().robot_id;
  command.client_id = client_id_;
  command.protocol_version = tau_msg_PROTOCOL_VERSION;
  if (!keep_seq) command.seq = next_seq_++;
  check_rc(dds_write(command_writer_, &command), "dds_write command");
  return command.seq;
}

std::optional<tau_msg_CommandReply> CellEndpoint::wait_reply(std::uint64_t seq, int timeout_ms) {
  check_sends("it has no replies to wait for");
  const std::uint32_t id = participant_.config().robot_id;
  return dds::take_until<tau_msg_CommandReply>(
      reply_.reader, reply_.waitset, timeout_ms, [&](const tau_msg_CommandReply& r) {
        return r.robot_id == id && r.client_id == client_id_ && r.seq == seq;
      });
}

std::optional<tau_msg_CommandReply> CellEndpoint::next_reply(int timeout_ms) {
  check_sends("it has no replies to wait for");
  const std::uint32_t id = participant_.config().robot_id;
  return dds::take_until<tau_msg_CommandReply>(
      reply_.reader, reply_.waitset, timeout_ms,
      [&](const tau_msg_CommandReply& r) { return r.robot_id == id && r.client_id == client_id_; });
}

void CellEndpoint::send_setpoint(double t_s, const double (&target_m)[3]) {
  check_sends("setpoint");
  tau_msg_Setpoint s{};
  s.robot_id = participant_.config().robot_id;
  s.client_id = client_id_;
  s.seq = ++setpoint_seq_;
  s.t_s = t_s;
  for (int i = 0; i < 3; ++i) s.target_m[i] = target_m[i];
  check_rc(dds_write(setpoint_writer_, &s), "dds_write setpoint");
}

void CellEndpoint::heartbeat() {
  if (monitor_) return;  // nothing to keep alive: a monitor owns no motion
  tau_msg_CellHeartbeat h{};
  h.robot_id = participant_.config().robot_id;
  h.client_id = client_id_;
  h.count = ++heartbeats_;
  check_rc(dds_write(heartbeat_writer_, &h), "dds_write heartbeat");
}

template <class T>
std::optional<T> CellEndpoint::next_of(const Subscription& sub, int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return dds::take_until<T>(sub.reader, sub.waitset, timeout_ms,
                            [&](const T& sample) { return sample.robot_id == id; });
}

std::optional<tau_msg_RobotState> CellEndpoint::next_state(int timeout_ms) {
  return next_of<tau_msg_RobotState>(state_, timeout_ms);
}

std::optional<tau_msg_Event> CellEndpoint::next_event(int timeout_ms) {
  return next_of<tau_msg_Event>(event_, timeout_ms);
}

std::optional<tau_msg_Status> CellEndpoint::next_status(int timeout_ms) {
  return next_of<tau_msg_Status>(status_, timeout_ms);
}

std::optional<tau_msg_Diagnostics> CellEndpoint::next_diagnostics(int timeout_ms) {
  return next_of<tau_msg_Diagnostics>(diagnostics_, timeout_ms);
}

}  // namespace tau::cell
