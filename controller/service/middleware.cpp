#include "tau/service/middleware.hpp"

#include <algorithm>
#include <bit>
#include <cstdio>
#include <iostream>
#include <numbers>
#include <optional>
#include <string_view>
#include <thread>

#include "tau/canopen/drive_state.hpp"
#include "tau/service/fault_code.hpp"
#include "tau/service/loop_thread.hpp"

namespace tau::service {
namespace {

using loop::CommandKind;
using loop::Mode;
using Clock = std::chrono::steady_clock;

// The loop's modes and event kinds are published as the IDL's MODE_* and EVENT_* by value.
static_assert(static_cast<int>(Mode::kDisabled) == tau_msg_MODE_DISABLED);
static_assert(static_cast<int>(Mode::kEnabling) == tau_msg_MODE_ENABLING);
static_assert(static_cast<int>(Mode::kHolding) == tau_msg_MODE_HOLDING);
static_assert(static_cast<int>(Mode::kMoving) == tau_msg_MODE_MOVING);
static_assert(static_cast<int>(Mode::kStopping) == tau_msg_MODE_STOPPING);
static_assert(static_cast<int>(Mode::kFault) == tau_msg_MODE_FAULT);
static_assert(static_cast<int>(Mode::kJogging) == tau_msg_MODE_JOGGING);
static_assert(static_cast<int>(Mode::kStreaming) == tau_msg_MODE_STREAMING);
static_assert(static_cast<int>(loop::EventKind::kMode) == tau_msg_EVENT_MODE);
static_assert(static_cast<int>(loop::EventKind::kFault) == tau_msg_EVENT_FAULT);
static_assert(static_cast<int>(loop::EventKind::kFaultCleared) == tau_msg_EVENT_FAULT_CLEARED);
static_assert(static_cast<int>(loop::EventKind::kRejected) == tau_msg_EVENT_REJECTED);
static_assert(static_cast<int>(loop::EventKind::kMoveDone) == tau_msg_EVENT_MOVE_DONE);
static_assert(static_cast<int>(loop::EventKind::kMoveCancelled) == tau_msg_EVENT_MOVE_CANCELLED);
static_assert(static_cast<int>(loop::EventKind::kLinkLost) == tau_msg_EVENT_LINK_LOST);
static_assert(static_cast<int>(loop::EventKind::kStreamEnded) == tau_msg_EVENT_STREAM_ENDED);
static_assert(static_cast<int>(loop::EventKind::kStop) == tau_msg_EVENT_STOP);
static_assert(loop::kNoStop == tau_msg_STOP_NONE);
static_assert(loop::kFaultOverrunBurst == tau_msg_FAULT_LOOP_OVERRUN_BURST);

// The fault codes' layout and values are the IDL's FAULT_* (the one definition; the Python
// tools read the same constants from the IDL).
static_assert(fault_code::kNodeShift == tau_msg_FAULT_NODE_SHIFT);
static_assert(fault_code::kCauseShift == tau_msg_FAULT_CAUSE_SHIFT);
static_assert(fault_code::kEmcyMask == tau_msg_FAULT_EMCY_MASK);
static_assert(fault_code::kBus == tau_msg_FAULT_BUS);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultDrive}) == tau_msg_FAULT_CAUSE_DRIVE);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultEmcy}) == tau_msg_FAULT_CAUSE_EMCY);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultHeartbeat}) ==
              tau_msg_FAULT_CAUSE_HEARTBEAT);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultSilent}) == tau_msg_FAULT_CAUSE_SILENT);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultFollowingError}) ==
              tau_msg_FAULT_CAUSE_FOLLOWING);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultNmtState}) == tau_msg_FAULT_CAUSE_NMT);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultRemoteReset}) ==
              tau_msg_FAULT_CAUSE_REMOTE_RESET);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultConfig}) == tau_msg_FAULT_CAUSE_CONFIG);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultBus}) == tau_msg_FAULT_CAUSE_BUS);
static_assert(std::countr_zero(std::uint32_t{canopen::kFaultNotFollowing}) ==
              tau_msg_FAULT_CAUSE_NOT_FOLLOWING);
static_assert(loop::kFaultEnableTimeout == tau_msg_FAULT_LOOP_ENABLE_TIMEOUT);
static_assert(loop::kFaultFollowingError == tau_msg_FAULT_LOOP_FOLLOWING_ERROR);
static_assert(loop::kFaultFeedbackLost == tau_msg_FAULT_LOOP_FEEDBACK_LOST);
static_assert(loop::kFaultIkFailed == tau_msg_FAULT_LOOP_IK_FAILED);
static_assert(loop::kFaultJointStep == tau_msg_FAULT_LOOP_JOINT_STEP);
static_assert(loop::kFaultDriveDisabled == tau_msg_FAULT_LOOP_DRIVE_DISABLED);
static_assert(loop::kFaultSafeTorqueOff == tau_msg_FAULT_LOOP_SAFE_TORQUE_OFF);

template <std::size_t N>
void copy3(double (&to)[N], const std::array<double, 3>& from) noexcept {
  static_assert(N == 3);
  for (std::size_t i = 0; i < 3; ++i) to[i] = from[i];
}

bool moves_robot(Mode mode) {
  return mode == Mode::kMoving || mode == Mode::kJogging || mode == Mode::kStreaming;
}

}  // namespace

loop::Command to_loop(const tau_msg_Command& m, bool& known) noexcept {
  loop::Command c;
  c.client_id = m.client_id;
  c.seq = m.seq;
  known = true;
  switch (m.kind) {
    case tau_msg_COMMAND_ENABLE:
      c.kind = CommandKind::kEnable;
      break;
    case tau_msg_COMMAND_DISABLE:
      c.kind = CommandKind::kDisable;
      break;
    case tau_msg_COMMAND_MOVE_TO:
      c.kind = CommandKind::kMoveTo;
      break;
    case tau_msg_COMMAND_STOP:
      c.kind = CommandKind::kStop;
      break;
    case tau_msg_COMMAND_FAULT_RESET:
      c.kind = CommandKind::kFaultReset;
      break;
    case tau_msg_COMMAND_MOVE_JOINTS:
      c.kind = CommandKind::kMoveJoints;
      break;
    case tau_msg_COMMAND_JOG:
      c.kind = CommandKind::kJog;
      break;
    case tau_msg_COMMAND_STREAM_START:
      c.kind = CommandKind::kStreamStart;
      break;
    case tau_msg_COMMAND_STREAM_STOP:
      c.kind = CommandKind::kStreamStop;
      break;
    case tau_msg_COMMAND_SET_OVERRIDE:
      c.kind = CommandKind::kSetOverride;
      break;
    case tau_msg_COMMAND_CANCEL:
      c.kind = CommandKind::kCancel;
      break;
    default:
      known = false;
  }
  c.target = {m.target[0], m.target[1], m.target[2]};
  c.max_speed = m.max_speed;
  c.max_accel = m.max_accel;
  c.timeout_s = m.timeout_s;
  c.fraction = m.fraction;
  c.ref_seq = m.ref_seq;
  return c;
}

std::string describe_fault(std::uint32_t code, const char* text) {
  const std::uint32_t node = fault_code::node_of(code);
  if (node != 0) return "node " + std::to_string(node) + ": " + text;
  return text;
}

std::string reply_text(const loop::Reply& r) {
  std::string text = r.reason;
  if (r.fault_text[0] != '\0') text += " (" + describe_fault(r.fault_code, r.fault_text) + ")";
  if (r.has_joints) {
    const auto& q = r.joint_actual_rad;
    char b[96];
    std::snprintf(b, sizeof b, " (joints %.1f, %.1f, %.1f deg)", q[0] * 180.0 / std::numbers::pi,
                  q[1] * 180.0 / std::numbers::pi, q[2] * 180.0 / std::numbers::pi);
    text += b;
  }
  return text;
}

tau_msg_RobotState to_dds(const loop::Snapshot& s, const LoopTiming& timing) {
  tau_msg_RobotState m{};
  m.cycle = s.cycle;
  m.stamp_ns = s.stamp_ns;
  m.mode = static_cast<std::int32_t>(s.mode);
  copy3(m.tcp_command_m, s.tcp_command_m);
  copy3(m.tcp_actual_m, s.tcp_actual_m);
  copy3(m.joint_command_rad, s.joint_command_rad);
  copy3(m.joint_actual_rad, s.joint_actual_rad);
  for (std::size_t i = 0; i < 3; ++i) m.drive_state[i] = s.statusword[i];
  m.fault_code = s.fault_code;
  dds::copy_bounded(m.fault_text, sizeof m.fault_text, describe_fault(s.fault_code, s.fault_text));
  m.overruns = timing.overruns;
  m.max_latency_ns = timing.max_latency_ns;
  m.last_command_seq = s.last_command_seq;
  m.motion_owner = s.motion_owner;
  m.active_seq = s.active_seq;
  m.queue_length = s.queue_length;
  m.speed_override = s.speed_override;
  m.replies_dropped = s.replies_dropped;
  m.stop_category = s.stop_category;
  return m;
}

ClientRecord* Middleware::client(std::uint32_t id, bool create) {
  ClientRecord* oldest = clients_.data();
  for (ClientRecord& c : clients_) {
    if (c.id == id) return &c;
    if (c.last_heard < oldest->last_heard) oldest = &c;
  }
  if (!create || id == 0) return nullptr;
  // A new client takes the slot heard from longest ago, never the one moving the robot nor one
  // whose replies or commands still wait here.
  const auto keep = [this](const ClientRecord& c) {
    return c.id != 0 &&
           (c.id == published_.motion_owner || !c.replies.empty() || !c.deferred.empty());
  };
  if (keep(*oldest)) {
    ClientRecord* free = nullptr;
    for (ClientRecord& c : clients_) {
      if (!keep(c) && (free == nullptr || c.last_heard < free->last_heard)) free = &c;
    }
    if (free == nullptr) return nullptr;  // 16 clients all waiting: not remembered
    oldest = free;
  }
  *oldest = ClientRecord{};
  oldest->id = id;
  oldest->last_heard = Clock::now();
  return oldest;
}

std::size_t Middleware::replies_waiting() const noexcept {
  std::size_t n = orphan_replies_.size();
  for (const ClientRecord& c : clients_) n += c.replies.size();
  return n;
}

void Middleware::publish_event(tau_msg_Event e) {
  e.number = ++events_.number;
  ++counters_.events;
  if (e.kind == tau_msg_EVENT_FAULT) status_.last_fault_event = e.number;
  // In order: behind those that wait, or now if DDS takes it.
  if (events_.pending.empty() && endpoint_.publish_event(e)) return;
  ++counters_.events_deferred;
  if (events_.pending.size() >= kMaxPendingEvents) {
    events_.pending.pop_front();
    ++counters_.events_dropped;
  }
  events_.pending.push_back(e);
}

void Middleware::send_reply(ClientRecord* c, std::uint32_t client_id, std::uint64_t seq,
                            bool accepted, bool busy, const std::string& reason) {
  std::deque<PendingReply>& waiting = c != nullptr ? c->replies : orphan_replies_;
  if (waiting.empty() && endpoint_.reply(client_id, seq, accepted, busy, reason)) return;
  ++counters_.replies_deferred;
  waiting.push_back(PendingReply{client_id, seq, accepted, busy, reason});
}

void Middleware::flush() {
  const auto drain = [this](std::deque<PendingReply>& q) {
    while (!q.empty()) {
      const PendingReply& r = q.front();
      if (!endpoint_.reply(r.client_id, r.seq, r.accepted, r.busy, r.reason)) return;
      q.pop_front();
    }
  };
  for (ClientRecord& c : clients_) drain(c.replies);
  drain(orphan_replies_);
  while (!events_.pending.empty() && endpoint_.publish_event(events_.pending.front())) {
    events_.pending.pop_front();
  }
}

void Middleware::reject(ClientRecord* c, std::uint32_t client_id, std::uint64_t seq, bool busy,
                        const std::string& reason) {
  ++counters_.rejected;
  if (c != nullptr) {
    ++c->rejected;
    if (busy) ++c->busy;
  }
  send_reply(c, client_id, seq, false, busy, reason);
  if (busy) return;  // no event per busy refusal: a flood would flood the events too
  tau_msg_Event e{};
  e.stamp_ns = published_.stamp_ns;
  e.kind = tau_msg_EVENT_REJECTED;
  e.mode = static_cast<std::int32_t>(published_.mode);
  e.client_id = client_id;
  e.seq = seq;
  dds::copy_bounded(e.text, sizeof e.text, reason);
  publish_event(e);
}

bool Middleware::room_for_command() const noexcept {
  const loop::CommandRing& ring = controller_.commands();
  return ring.size() < ring.capacity() - 1 && outstanding_ < kMaxInFlight;
}

void Middleware::take_commands(bool accepting) {
  // First the commands held for clients whose replies are now all out, in their order.
  for (ClientRecord& c : clients_) {
    while (c.replies.empty() && !c.deferred.empty() && room_for_command()) {
      const dds::ReceivedCommand in = c.deferred.front();
      c.deferred.pop_front();
      --deferred_;
      handle_command(in, accepting);
    }
  }
  // Take what DDS holds, whatever waits here: the command reader must not stay full while
  // this thread waits for acknowledgements, because Cyclone's receive thread stalls on a full
  // KEEP_ALL reader and then handles no acknowledgement either (the replies and events that
  // wait for them would never go out). Past kMaxHeld the reader fills and the cells' writers
  // wait (flow control).
  dds::ReceivedCommand in;
  while (inbox_.size() + deferred_ < kMaxHeld && endpoint_.take_command(in)) {
    inbox_.push_back(in);
  }
  // Then in their order: a command of a client whose replies wait is held with it
  // (back-pressure); the others go to the loop as fast as it takes them and its events can
  // follow (room_for_command), so a flood is answered command by command.
  while (!inbox_.empty()) {
    const dds::ReceivedCommand& next = inbox_.front();
    const std::uint32_t id = next.command.client_id;
    ClientRecord* c = id != 0 ? client(id, false) : nullptr;
    if (c != nullptr && (!c->replies.empty() || !c->deferred.empty())) {
      c->last_heard = Clock::now();
      c->deferred.push_back(next);
      ++deferred_;
      ++counters_.commands_deferred;
      inbox_.pop_front();
      continue;
    }
    if (!room_for_command()) break;
    const dds::ReceivedCommand taken = next;
    inbox_.pop_front();
    handle_command(taken, accepting);
  }
}

void Middleware::handle_command(const dds::ReceivedCommand& in, bool accepting) {
  const tau_msg_Command& m = in.command;
  ++counters_.commands;
  // Replies are volatile: this client's reply writer must have matched its reader before the
  // reply goes out. A short wait covers discovery in the usual case; a longer one is waited
  // for by the reply itself (it waits here, see send_reply), not by this thread.
  (void)endpoint_.wait_reply_route(m.client_id, in.writer, 50);
  if (m.protocol_version != tau_msg_PROTOCOL_VERSION) {
    reject(client(m.client_id, true), m.client_id, m.seq, false,
           "protocol version " + std::to_string(m.protocol_version) +
               " not supported (this "
               "controller speaks " +
               std::to_string(tau_msg_PROTOCOL_VERSION) + ")");
    return;
  }
  if (m.client_id == 0) {
    reject(nullptr, 0, m.seq, false, "client_id 0 is reserved: pick a non-zero client id");
    return;
  }
  ClientRecord* c = client(m.client_id, true);
  if (c != nullptr) {
    ++c->commands;
    c->last_heard = Clock::now();
  }
  bool known = m.kind == tau_msg_COMMAND_DUMP;
  const loop::Command cmd = known ? loop::Command{} : to_loop(m, known);
  if (!known) {
    reject(c, m.client_id, m.seq, false, "unknown command kind " + std::to_string(m.kind));
    return;
  }
  const std::uint64_t last_seq = c != nullptr ? c->last_seq : 0;
  if (m.seq <= last_seq) {
    reject(c, m.client_id, m.seq, false,
           "seq " + std::to_string(m.seq) + " repeats or precedes this client's last seq " +
               std::to_string(last_seq));
    return;
  }
  if (c != nullptr) c->last_seq = m.seq;
  if (m.kind == tau_msg_COMMAND_DUMP) {
    handle_dump(c, m, accepting);
  } else if (!accepting) {
    reject(c, m.client_id, m.seq, false, "controller is shutting down");
  } else if (!controller_.commands().try_push(cmd)) {
    reject(c, m.client_id, m.seq, true, "controller busy: command queue full, retry");
  } else {
    ++outstanding_;
  }
}

void Middleware::handle_dump(ClientRecord* c, const tau_msg_Command& m, bool accepting) {
  if (!accepting) {
    reject(c, m.client_id, m.seq, false, "controller is shutting down");
  } else if (recorder_ == nullptr) {
    reject(c, m.client_id, m.seq, false, "no flight recorder ([recorder] seconds = 0)");
  } else if (!recorder_->request(m.client_id, m.seq)) {
    reject(c, m.client_id, m.seq, true, "a recording is being written: retry");
  } else {
    send_reply(c, m.client_id, m.seq, true, false, "");
  }
}

void Middleware::publish_recordings() {
  FlightFile f;
  while (dumper_ != nullptr && dumper_->pop_finished(f)) {
    tau_msg_Event e{};
    e.stamp_ns = f.why.trigger_ns;
    e.kind = tau_msg_EVENT_RECORDING;
    e.mode = static_cast<std::int32_t>(published_.mode);
    e.stop_category = loop::kNoStop;
    const bool fault = f.why.kind == FlightTrigger::Kind::kFault;
    e.client_id = fault ? 0 : f.why.client_id;
    e.seq = fault ? 0 : f.why.seq;
    e.code = fault ? f.why.fault_code : 0;
    // The path; the file's name alone when the path does not fit (it is in [recorder] directory).
    std::string text = f.path.empty() ? "not written: " + f.error : f.path;
    if (!f.path.empty() && text.size() >= sizeof e.text) text = text.substr(text.rfind('/') + 1);
    dds::copy_bounded(e.text, sizeof e.text, text);
    std::cerr << "tau-controller: flight recording "
              << (f.path.empty() ? "not written: " + f.error : "written: " + f.path) << " ("
              << f.records << " cycles, "
              << (fault ? "fault" : "DUMP of client " + std::to_string(f.why.client_id)) << ")\n";
    publish_event(e);
  }
}

void Middleware::take_setpoints() {
  tau_msg_Setpoint m{};
  while (endpoint_.take_setpoint(m)) {
    ++counters_.setpoints;
    if (ClientRecord* c = client(m.client_id, false)) c->last_heard = Clock::now();
    loop::Setpoint s;
    s.client_id = m.client_id;
    s.t_s = m.t_s;
    s.target_m = {m.target_m[0], m.target_m[1], m.target_m[2]};
    if (!controller_.setpoints().try_push(s)) ++counters_.setpoints_dropped;
  }
}

void Middleware::take_heartbeats() {
  tau_msg_CellHeartbeat m{};
  while (endpoint_.take_heartbeat(m)) {
    ++counters_.heartbeats;
    if (ClientRecord* c = client(m.client_id, true)) c->last_heard = Clock::now();
  }
}

void Middleware::supervise_link() {
  if (config_.link_timeout_ms <= 0 || !published_any_) return;
  const loop::Snapshot& s = published_;
  if (!moves_robot(s.mode) || s.motion_owner == 0) return;
  if (link_lost_.client == s.motion_owner && link_lost_.seq == s.active_seq) return;  // told
  const ClientRecord* c = client(s.motion_owner, false);
  const auto quiet =
      c == nullptr
          ? std::chrono::milliseconds::max()
          : std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - c->last_heard);
  if (quiet.count() < config_.link_timeout_ms) return;
  loop::Command lost;
  lost.kind = CommandKind::kLinkLost;
  lost.client_id = s.motion_owner;
  if (controller_.commands().try_push(lost)) {
    link_lost_.client = s.motion_owner;
    link_lost_.seq = s.active_seq;
  }
}

void Middleware::drain_loop(const LoopTiming& timing) {
  // The newest snapshot first, then the replies and events: the loop pushed every event of
  // that snapshot's cycle before it, so all of them are drained below, and the status written
  // from it names the event of its fault.
  loop::Snapshot s;
  std::optional<loop::Snapshot> latest;
  while (controller_.snapshots().try_pop(s)) latest = s;
  loop::Reply r;
  while (controller_.replies().try_pop(r)) {
    if (outstanding_ > 0) --outstanding_;
    if (r.client_id == 0) continue;  // the controller's own commands
    ClientRecord* c = client(r.client_id, false);
    if (!r.accepted) {
      ++counters_.rejected;
      if (c != nullptr) ++c->rejected;
    }
    send_reply(c, r.client_id, r.seq, r.accepted, false, reply_text(r));
  }
  // Events the loop could not queue leave a gap in the numbers, so the cell sees the loss.
  const std::uint64_t lost = controller_.events().rejected();
  events_.number += lost - events_.loop_lost_seen;
  events_.loop_lost_seen = lost;
  loop::Event ev;
  while (controller_.events().try_pop(ev)) {
    tau_msg_Event e{};
    e.stamp_ns = ev.stamp_ns;
    e.kind = static_cast<std::int32_t>(ev.kind);
    e.mode = static_cast<std::int32_t>(ev.mode);
    e.client_id = ev.client_id;
    e.seq = ev.seq;
    e.code = ev.code;
    e.stop_category = ev.stop_category;
    dds::copy_bounded(e.text, sizeof e.text,
                      ev.kind == loop::EventKind::kFault ? describe_fault(ev.code, ev.text)
                                                         : std::string(ev.text));
    publish_event(e);
  }
  if (!latest) return;
  published_ = *latest;
  published_any_ = true;
  tau_msg_RobotState m = to_dds(*latest, timing);
  // The most recently heard clients first.
  std::array<const ClientRecord*, kMaxClients> order{};
  std::size_t n = 0;
  for (const ClientRecord& c : clients_) {
    if (c.id != 0) order[n++] = &c;
  }
  std::sort(
      order.begin(), order.begin() + static_cast<std::ptrdiff_t>(n),
      [](const ClientRecord* a, const ClientRecord* b) { return a->last_heard > b->last_heard; });
  const std::size_t shown = std::min<std::size_t>(n, std::size(m.clients));
  m.client_count = static_cast<std::uint16_t>(shown);
  for (std::size_t i = 0; i < shown; ++i) {
    m.clients[i].client_id = order[i]->id;
    m.clients[i].commands = order[i]->commands;
    m.clients[i].rejected = order[i]->rejected;
    m.clients[i].busy = order[i]->busy;
    // What the loop had taken by this sample's cycle, not what came in: a cell waits on it.
    m.clients[i].last_seq = loop::taken_seq(*latest, order[i]->id);
  }
  endpoint_.publish_state(m);
  publish_status();
}

void Middleware::publish_status() {
  const loop::Snapshot& s = published_;
  tau_msg_Status st{};
  st.stamp_ns = s.stamp_ns;
  st.mode = static_cast<std::int32_t>(s.mode);
  st.fault_code = s.fault_code;
  st.fault_node = static_cast<std::uint16_t>(fault_code::node_of(s.fault_code));
  dds::copy_bounded(st.fault_text, sizeof st.fault_text,
                    s.fault_code != 0 ? describe_fault(s.fault_code, s.fault_text) : "");
  st.fault_event = s.fault_code != 0 ? status_.last_fault_event : 0;
  st.motion_owner = s.motion_owner;
  st.active_seq = s.active_seq;
  st.stop_category = s.stop_category;
  const bool same =
      status_.any && st.mode == status_.last.mode && st.fault_code == status_.last.fault_code &&
      st.fault_event == status_.last.fault_event &&
      std::string_view(st.fault_text) == status_.last.fault_text &&
      st.motion_owner == status_.last.motion_owner && st.active_seq == status_.last.active_seq &&
      st.stop_category == status_.last.stop_category;
  if (same) return;
  st.last_event = events_.number;
  endpoint_.publish_status(st);
  status_.last = st;
  status_.any = true;
  ++counters_.statuses;
}

void Middleware::poll(int timeout_ms, bool accepting, const LoopTiming& timing) {
  const bool waiting =
      deferred_ > 0 || !inbox_.empty() || !events_.pending.empty() || replies_waiting() > 0;
  if (!room_for_command() || waiting) {
    // The loop has commands to work through, or DDS has replies and events to take: look
    // again within a cycle (commands wait in the reader meanwhile).
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  } else {
    // While the loop owes replies, look again within a cycle: a reply goes out ~1 ms after
    // the loop wrote it, not at the end of a long wait.
    (void)endpoint_.wait(outstanding_ > 0 ? std::min(timeout_ms, 1) : timeout_ms);
  }
  flush();
  take_heartbeats();
  take_setpoints();
  take_commands(accepting);
  supervise_link();
  drain_loop(timing);
  publish_recordings();
  flush();
}

void Middleware::publish_diagnostics(const LoopDiagnostics& loop) {
  static constexpr double kBitsPerFrame = 135.0;  // 8-byte frame, 29-bit stuffing worst case
  tau_msg_Diagnostics d{};
  d.stamp_ns = loop.stamp_ns;
  d.cycles = loop.cycles;
  d.latency_p50_ns = loop.latency.quantile_ns(0.5);
  d.latency_p99_ns = loop.latency.quantile_ns(0.99);
  d.latency_max_ns = loop.latency.max_ns();
  d.compute_p50_ns = loop.compute.quantile_ns(0.5);
  d.compute_p99_ns = loop.compute.quantile_ns(0.99);
  d.compute_max_ns = loop.compute.max_ns();
  d.overruns = loop.overruns;
  const canopen::BusState& b = loop.drives.bus;
  d.can_tx_frames = b.tx_frames;
  d.can_tx_dropped = b.tx_dropped;
  d.can_rx_frames = b.frames_received;
  d.can_rx_kernel_drops = b.rx_kernel_drops;
  d.can_error_frames = b.error_frames;
  d.can_malformed = b.malformed_frames;
  const std::uint64_t frames = b.tx_frames + b.frames_received;
  if (bitrate_ > 0 && loop.period_ns > 0 && frames_seen_ > 0) {
    d.bus_load_percent =
        100.0 * static_cast<double>(frames - frames_seen_) * kBitsPerFrame /
        (static_cast<double>(bitrate_) * static_cast<double>(loop.period_ns) * 1e-9);
  }
  frames_seen_ = frames;
  d.commands = counters_.commands;
  d.commands_rejected = counters_.rejected;
  d.foreign_commands = endpoint_.foreign_samples();
  d.setpoints = counters_.setpoints;
  d.heartbeats = counters_.heartbeats;
  d.events = counters_.events;
  for (std::size_t i = 0; i < loop.drives.count && i < std::size(d.drives); ++i) {
    const canopen::DriveState& s = loop.drives.drives[i];
    d.drives[i].node_id = s.node_id;
    d.drives[i].statusword = s.statusword;
    d.drives[i].faults = s.faults;
    d.drives[i].emcy_count = s.emcy_count;
    for (std::size_t k = 0; k < 4; ++k) d.drives[i].emcy_history[k] = loop.emcy_history[i][k];
  }
  endpoint_.publish_diagnostics(d);
}

}  // namespace tau::service
