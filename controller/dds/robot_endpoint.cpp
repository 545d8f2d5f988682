// The robot's side of the cell interface (the controller's middleware thread).
#include <dds/dds.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <thread>

#include "tau/dds/entities.hpp"
#include "tau/dds/dds.hpp"

namespace tau::dds {

RobotEndpoint::RobotEndpoint(const BridgeConfig& config) : participant_(config) {
  const dds_entity_t p = participant_.handle();
  command_reader_ = make_reader(p, participant_.command_topic(),
                                Qos().reliable().keep_all(config.command_buffer).not_durable(),
                                "dds_create_reader command");
  setpoint_reader_ = make_reader(p, participant_.setpoint_topic(),
                                 Qos().reliable().keep_last(kSetpointDepth).not_durable(),
                                 "dds_create_reader setpoint");
  heartbeat_reader_ =
      make_reader(p, participant_.heartbeat_topic(), Qos().best_effort().keep_last(1).not_durable(),
                  "dds_create_reader heartbeat");
  state_writer_ =
      make_writer(p, participant_.state_topic(),
                  Qos().reliable().keep_last(1).transient_local().offer(kStateDeadlineMs),
                  "dds_create_writer state");
  event_writer_ = make_writer(
      p, participant_.event_topic(),
      Qos().reliable(kNoBlocking).keep_all(kEventBuffer).transient_local(kEventDepth).offer(0),
      "dds_create_writer event");
  status_writer_ =
      make_writer(p, participant_.status_topic(),
                  Qos().reliable().keep_last(1).transient_local().offer(0),
                  "dds_create_writer status");
  diagnostics_writer_ = make_writer(p, participant_.diagnostics_topic(),
                                    Qos().reliable().keep_last(1).transient_local().offer(0),
                                    "dds_create_writer diagnostics");
  waitset_ = check(dds_create_waitset(p), "dds_create_waitset");
  for (const dds_entity_t reader : {command_reader_, setpoint_reader_, heartbeat_reader_}) {
    const dds_entity_t rc = check(dds_create_readcondition(reader, DDS_ANY_STATE), "readcondition");
    check_rc(dds_waitset_attach(waitset_, rc, rc), "dds_waitset_attach");
  }
}

RobotEndpoint::~RobotEndpoint() = default;

bool RobotEndpoint::wait(int timeout_ms) {
  return wait_for_data(waitset_, timeout_ms);
}

bool RobotEndpoint::take_command(ReceivedCommand& out) {
  const std::uint32_t id = participant_.config().robot_id;
  dds_instance_handle_t writer = 0;
  while (take_one(command_reader_, out.command, &writer)) {
    if (out.command.robot_id == id) {
      out.writer = writer;
      return true;
    }
    ++foreign_;
  }
  return false;
}

bool RobotEndpoint::take_setpoint(tau_msg_Setpoint& out) {
  const std::uint32_t id = participant_.config().robot_id;
  while (take_one(setpoint_reader_, out)) {
    if (out.robot_id == id) return true;
    ++foreign_;
  }
  return false;
}

bool RobotEndpoint::take_heartbeat(tau_msg_CellHeartbeat& out) {
  const std::uint32_t id = participant_.config().robot_id;
  while (take_one(heartbeat_reader_, out)) {
    if (out.robot_id == id) return true;
    ++foreign_;
  }
  return false;
}

RobotEndpoint::ReplyRoute& RobotEndpoint::route(std::uint32_t client_id) {
  ++use_counter_;
  for (ReplyRoute& r : routes_) {
    if (r.client_id == client_id) {
      r.used = use_counter_;
      return r;
    }
  }
  if (routes_.size() >= kMaxReplyRoutes) {
    // The client heard from longest ago gives up its writer (deleting it lingers until its
    // replies are acknowledged, Cyclone's writer linger duration).
    const auto oldest = std::min_element(routes_.begin(), routes_.end(),
        [](const ReplyRoute& a, const ReplyRoute& b) { return a.used < b.used; });
    dds_delete(oldest->publisher);
    routes_.erase(oldest);
  }
  ReplyRoute r;
  r.client_id = client_id;
  r.used = use_counter_;
  r.created_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                     std::chrono::steady_clock::now().time_since_epoch())
                     .count();
  dds_qos_t* pq = partition_qos(reply_partition(participant_.config().robot_id, client_id));
  r.publisher = dds_create_publisher(participant_.handle(), pq, nullptr);
  dds_delete_qos(pq);
  check(r.publisher, "dds_create_publisher command_reply (partition of the client)");
  Qos qos;
  qos.reliable(kNoBlocking).keep_all(kReplyBuffer).not_durable().offer(0);
  r.writer = dds_create_writer(r.publisher, participant_.reply_topic(), qos.q, nullptr);
  if (r.writer < 0) {
    dds_delete(r.publisher);
    check(r.writer, "dds_create_writer command_reply");
  }
  routes_.push_back(std::move(r));
  return routes_.back();
}

bool RobotEndpoint::wait_reply_route(std::uint32_t client_id, std::uint64_t writer,
                                     int timeout_ms) {
  ReplyRoute& rt = route(client_id);
  auto& routed = rt.routed_writers;
  if (std::find(routed.begin(), routed.end(), writer) != routed.end()) return true;
  const auto remember = [&routed](std::uint64_t w) {
    if (routed.size() >= 16) routed.erase(routed.begin());
    routed.push_back(w);
  };
  dds_builtintopic_endpoint_t* pub = dds_get_matched_publication_data(command_reader_, writer);
  if (pub == nullptr) return false;  // the writer is gone
  const dds_guid_t participant = pub->participant_key;
  dds_builtintopic_free_endpoint(pub);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    dds_instance_handle_t readers[64];
    const dds_return_t n = dds_get_matched_subscriptions(rt.writer, readers, 64);
    check_rc(n, "dds_get_matched_subscriptions");
    for (dds_return_t i = 0; i < std::min<dds_return_t>(n, 64); ++i) {
      dds_builtintopic_endpoint_t* sub = dds_get_matched_subscription_data(rt.writer, readers[i]);
      if (sub == nullptr) continue;
      const bool same = same_guid(sub->participant_key, participant);
      dds_builtintopic_free_endpoint(sub);
      if (same) {
        remember(writer);
        rt.matched = true;
        return true;
      }
    }
    if (std::chrono::steady_clock::now() >= deadline) {
      remember(writer);  // a sender without a reply reader costs one wait, not one per command
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

bool RobotEndpoint::reply(std::uint32_t client_id, std::uint64_t seq, bool accepted, bool busy,
                          const std::string& reason) {
  tau_msg_CommandReply r{};
  r.robot_id = participant_.config().robot_id;
  r.client_id = client_id;
  r.seq = seq;
  r.accepted = accepted;
  r.busy = busy;
  copy_bounded(r.reason, sizeof r.reason, reason);
  ReplyRoute& rt = route(client_id);
  if (!rt.matched) {
    dds_publication_matched_status_t st{};
    check_rc(dds_get_publication_matched_status(rt.writer, &st), "matched status command_reply");
    const std::int64_t now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                                    std::chrono::steady_clock::now().time_since_epoch())
                                    .count();
    if (st.current_count > 0) {
      rt.matched = true;
    } else if (now_ms - rt.created_ms < kReplyRouteWaitMs) {
      return false;  // not discovered yet: later
    }
  }
  const dds_return_t rc = dds_write(rt.writer, &r);
  // Timeout: the writer's history is over its high-water mark; out of resources: it holds
  // kReplyBuffer unacknowledged replies. Either way: later.
  if (rc == DDS_RETCODE_TIMEOUT || rc == DDS_RETCODE_OUT_OF_RESOURCES) return false;
  check_rc(rc, "dds_write command_reply");
  return true;
}

void RobotEndpoint::publish_state(tau_msg_RobotState state) {
  state.robot_id = participant_.config().robot_id;
  state.protocol_version = tau_msg_PROTOCOL_VERSION;
  check_rc(dds_write(state_writer_, &state), "dds_write state");
}

bool RobotEndpoint::publish_event(tau_msg_Event event) {
  event.robot_id = participant_.config().robot_id;
  const dds_return_t rc = dds_write(event_writer_, &event);
  if (rc == DDS_RETCODE_TIMEOUT || rc == DDS_RETCODE_OUT_OF_RESOURCES) return false;
  check_rc(rc, "dds_write event");
  return true;
}

void RobotEndpoint::publish_status(tau_msg_Status status) {
  status.robot_id = participant_.config().robot_id;
  check_rc(dds_write(status_writer_, &status), "dds_write status");
}

void RobotEndpoint::publish_diagnostics(tau_msg_Diagnostics diagnostics) {
  diagnostics.robot_id = participant_.config().robot_id;
  check_rc(dds_write(diagnostics_writer_, &diagnostics), "dds_write diagnostics");
}

int RobotEndpoint::matched_state_readers() const {
  dds_publication_matched_status_t st{};
  check_rc(dds_get_publication_matched_status(state_writer_, &st), "matched status");
  return static_cast<int>(st.current_count);
}

}  // namespace tau::dds
