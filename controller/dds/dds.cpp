#include "tau/dds/dds.hpp"

#include <dds/dds.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <thread>

namespace tau::dds {
namespace {

int check(dds_entity_t e, const char* what) {
  if (e < 0) throw DdsError(std::string(what) + ": " + dds_strretcode(e));
  return e;
}
void check_rc(dds_return_t rc, const char* what) {
  if (rc < 0) throw DdsError(std::string(what) + ": " + dds_strretcode(rc));
}

// Commands are volatile: a controller that (re)starts must never act on an old command.
// Replies and state are transient-local: a cell client that has just joined still gets the
// reply written before the robot's writer had discovered its reader, and the latest state.
enum class Durability { kVolatile, kTransientLocal };

struct Qos {
  Qos(int depth, Durability durability) : q(dds_create_qos()) {
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
    dds_qset_durability(q, durability == Durability::kTransientLocal
                               ? DDS_DURABILITY_TRANSIENT_LOCAL
                               : DDS_DURABILITY_VOLATILE);
  }
  ~Qos() { dds_delete_qos(q); }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  dds_qos_t* q;
};

// A waitset that triggers when `reader` has data, made once per reader (both are deleted with
// the participant).
dds_entity_t make_waitset(dds_entity_t participant, dds_entity_t reader) {
  const dds_entity_t ws = check(dds_create_waitset(participant), "dds_create_waitset");
  const dds_entity_t rc = check(dds_create_readcondition(reader, DDS_ANY_STATE), "readcondition");
  check_rc(dds_waitset_attach(ws, rc, rc), "dds_waitset_attach");
  return ws;
}

// Waits on a reader's waitset until it has data or the timeout passes; true when data is there.
bool wait_for_data(dds_entity_t waitset, int timeout_ms) {
  dds_attach_t triggered = 0;
  const dds_return_t n = dds_waitset_wait(waitset, &triggered, 1, DDS_MSECS(std::max(0, timeout_ms)));
  check_rc(n, "dds_waitset_wait");
  return n > 0;
}

template <class T>
bool take_one(dds_entity_t reader, T& out) {
  void* samples[1] = {&out};
  dds_sample_info_t info{};
  const dds_return_t n = dds_take(reader, samples, &info, 1, 1);
  check_rc(n, "dds_take");
  return n == 1 && info.valid_data;
}

// Takes samples from `reader` until `accept` says yes or timeout_ms passes (waiting on the
// reader's data in between); samples it refuses are consumed.
template <class T, class Accept>
std::optional<T> take_until(dds_entity_t reader, dds_entity_t waitset, int timeout_ms,
                            Accept accept) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    T sample{};
    while (take_one(reader, sample)) {
      if (accept(sample)) return sample;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          deadline - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0 || !wait_for_data(waitset, static_cast<int>(left))) {
      return std::nullopt;
    }
  }
}

std::string topic_name(const BridgeConfig& c, const char* leaf) {
  return c.topic_prefix + "/" + leaf;
}

}  // namespace

void copy_bounded(char* field, std::size_t size, const std::string& text) noexcept {
  if (size == 0) return;
  const std::size_t n = std::min(size - 1, text.size());
  std::memcpy(field, text.data(), n);
  field[n] = '\0';
}

void validate(const BridgeConfig& config) {
  if (config.domain_id > 232) {
    throw DdsError("domain must be 0..232 (Cyclone DDS), not " + std::to_string(config.domain_id));
  }
  if (config.topic_prefix.empty() ||
      config.topic_prefix.find_first_of(" \t\n") != std::string::npos) {
    throw DdsError("topic prefix must be a non-empty name without spaces, not '" +
                   config.topic_prefix + "'");
  }
  if (config.history_depth < 1 || config.history_depth > 1024) {
    throw DdsError("history depth must be 1..1024");
  }
}

Participant::Participant(const BridgeConfig& config) : config_(config) {
  validate(config);
  participant_ = check(dds_create_participant(config.domain_id, nullptr, nullptr),
                       "dds_create_participant (check CYCLONEDDS_URI and the domain id)");
  command_topic_ = check(dds_create_topic(participant_, &tau_msg_Command_desc,
                                          topic_name(config, "command").c_str(), nullptr, nullptr),
                         "dds_create_topic command");
  reply_topic_ = check(dds_create_topic(participant_, &tau_msg_CommandReply_desc,
                                        topic_name(config, "command_reply").c_str(), nullptr,
                                        nullptr),
                       "dds_create_topic command_reply");
  state_topic_ = check(dds_create_topic(participant_, &tau_msg_RobotState_desc,
                                        topic_name(config, "state").c_str(), nullptr, nullptr),
                       "dds_create_topic state");
}

Participant::~Participant() {
  if (participant_ > 0) dds_delete(participant_);
}

// ---- robot side ------------------------------------------------------------------------------

RobotEndpoint::RobotEndpoint(const BridgeConfig& config) : participant_(config) {
  const Qos commands(config.history_depth, Durability::kVolatile);
  const Qos replies(config.history_depth, Durability::kTransientLocal);
  const Qos state(1, Durability::kTransientLocal);
  command_reader_ = check(dds_create_reader(participant_.handle(), participant_.command_topic(),
                                            commands.q, nullptr),
                          "dds_create_reader command");
  reply_writer_ = check(dds_create_writer(participant_.handle(), participant_.reply_topic(),
                                          replies.q, nullptr),
                        "dds_create_writer command_reply");
  state_writer_ = check(dds_create_writer(participant_.handle(), participant_.state_topic(),
                                          state.q, nullptr),
                        "dds_create_writer state");
  command_waitset_ = make_waitset(participant_.handle(), command_reader_);
}

RobotEndpoint::~RobotEndpoint() = default;

std::optional<tau_msg_Command> RobotEndpoint::take_command(int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_Command>(command_reader_, command_waitset_, timeout_ms,
                                     [&](const tau_msg_Command& c) {
                                       if (c.robot_id == id) return true;
                                       ++foreign_;
                                       return false;
                                     });
}

void RobotEndpoint::reply(std::uint64_t seq, bool accepted, const std::string& reason) {
  tau_msg_CommandReply r{};
  r.robot_id = participant_.config().robot_id;
  r.seq = seq;
  r.accepted = accepted;
  copy_bounded(r.reason, sizeof r.reason, reason);
  check_rc(dds_write(reply_writer_, &r), "dds_write command_reply");
}

void RobotEndpoint::publish_state(tau_msg_RobotState state) {
  state.robot_id = participant_.config().robot_id;
  check_rc(dds_write(state_writer_, &state), "dds_write state");
}

int RobotEndpoint::matched_state_readers() const {
  dds_publication_matched_status_t st{};
  check_rc(dds_get_publication_matched_status(state_writer_, &st), "matched status");
  return static_cast<int>(st.current_count);
}

// ---- cell side -------------------------------------------------------------------------------

CellEndpoint::CellEndpoint(const BridgeConfig& config) : participant_(config) {
  const Qos commands(config.history_depth, Durability::kVolatile);
  const Qos replies(config.history_depth, Durability::kTransientLocal);
  const Qos state(1, Durability::kTransientLocal);
  command_writer_ = check(dds_create_writer(participant_.handle(), participant_.command_topic(),
                                            commands.q, nullptr),
                          "dds_create_writer command");
  reply_reader_ = check(dds_create_reader(participant_.handle(), participant_.reply_topic(),
                                          replies.q, nullptr),
                        "dds_create_reader command_reply");
  state_reader_ = check(dds_create_reader(participant_.handle(), participant_.state_topic(),
                                          state.q, nullptr),
                        "dds_create_reader state");
  reply_waitset_ = make_waitset(participant_.handle(), reply_reader_);
  state_waitset_ = make_waitset(participant_.handle(), state_reader_);
  // Sequence numbers start from the clock so a restarted cell client does not reuse old ones.
  next_seq_ = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::microseconds>(
          std::chrono::system_clock::now().time_since_epoch())
          .count());
}

CellEndpoint::~CellEndpoint() = default;

bool CellEndpoint::wait_for_robot(int timeout_ms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    dds_publication_matched_status_t pub{};
    dds_subscription_matched_status_t rep{};
    dds_subscription_matched_status_t sta{};
    check_rc(dds_get_publication_matched_status(command_writer_, &pub), "matched status");
    check_rc(dds_get_subscription_matched_status(reply_reader_, &rep), "matched status");
    check_rc(dds_get_subscription_matched_status(state_reader_, &sta), "matched status");
    if (pub.current_count > 0 && rep.current_count > 0 && sta.current_count > 0) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

std::uint64_t CellEndpoint::send(tau_msg_Command command) {
  command.robot_id = participant_.config().robot_id;
  command.seq = next_seq_++;
  check_rc(dds_write(command_writer_, &command), "dds_write command");
  return command.seq;
}

std::optional<tau_msg_CommandReply> CellEndpoint::wait_reply(std::uint64_t seq, int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_CommandReply>(
      reply_reader_, reply_waitset_, timeout_ms,
      [&](const tau_msg_CommandReply& r) { return r.robot_id == id && r.seq == seq; });
}

std::optional<tau_msg_RobotState> CellEndpoint::next_state(int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_RobotState>(state_reader_, state_waitset_, timeout_ms,
                                        [&](const tau_msg_RobotState& s) { return s.robot_id == id; });
}

}  // namespace tau::dds
