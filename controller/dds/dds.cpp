#include "tau/dds/dds.hpp"

#include "tau/dds/security_check.hpp"

#include <dds/dds.h>
#include <dds/security/dds_security_api_defs.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <thread>

#ifndef TAU_DDS_SECURITY_PLUGIN_DIR
#error "TAU_DDS_SECURITY_PLUGIN_DIR must name the directory of libdds_security_auth.so"
#endif

namespace tau::dds {
namespace {

int check(dds_entity_t e, const char* what) {
  if (e < 0) throw DdsError(std::string(what) + ": " + dds_strretcode(e));
  return e;
}
void check_rc(dds_return_t rc, const char* what) {
  if (rc < 0) throw DdsError(std::string(what) + ": " + dds_strretcode(rc));
}

// The QoS of one reader or writer (see the table in dds.hpp and README "The cell interface").
struct Qos {
  Qos() : q(dds_create_qos()) {}
  ~Qos() { dds_delete_qos(q); }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  // `blocking_ms`: how long a write may wait for room in a KEEP_ALL history.
  Qos& reliable(int blocking_ms = 1000) {
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(blocking_ms));
    return *this;
  }
  Qos& best_effort() {
    dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
    return *this;
  }
  Qos& keep_last(int depth) {
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
    return *this;
  }
  // KEEP_ALL with at most `max_samples` held: a reliable writer blocks (up to its blocking
  // time) instead of a sample being dropped.
  Qos& keep_all(int max_samples) {
    dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
    dds_qset_resource_limits(q, max_samples, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
    return *this;
  }
  // A late joiner gets the last `depth` samples per instance: Cyclone takes that depth from
  // the durability service QoS (default 1), not from the history.
  Qos& transient_local(int depth = 1) {
    dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, depth, DDS_LENGTH_UNLIMITED,
                                DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
    return *this;
  }
  Qos& not_durable() {  // VOLATILE durability
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
    return *this;
  }
  // What a robot writer offers: readers may ask for any deadline/lease at or above these.
  Qos& offer(int deadline_ms) {
    if (deadline_ms > 0) dds_qset_deadline(q, DDS_MSECS(deadline_ms));
    dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_MSECS(kLivelinessLeaseMs));
    return *this;
  }
  dds_qos_t* q;
};

// What a late joiner gets of the event history (the current situation: the status topic).
constexpr int kEventDepth = 64;
// A cell's event reader holds this many before it overwrites its oldest: a reader that takes
// its events as they come never loses one, even behind a burst of rejections.
constexpr int kEventReaderDepth = 4096;
// As many as the loop's setpoint mailbox (loop::SetpointRing, 1024: 4 s at 250 points/s): the
// points a stalled controller host has not taken yet are kept, not overwritten.
constexpr int kSetpointDepth = 1024;
constexpr int kReplyBuffer = 1024;
constexpr int kEventBuffer = 8192;
// Robot writes of replies and events never wait (the middleware keeps what it could not write
// and writes it again: back-pressure, not loss), so a stuck client stalls nobody else.
constexpr int kNoBlocking = 0;

dds_entity_t make_reader(dds_entity_t participant, dds_entity_t topic, const Qos& qos,
                         const char* what) {
  return check(dds_create_reader(participant, topic, qos.q, nullptr), what);
}
dds_entity_t make_writer(dds_entity_t participant, dds_entity_t topic, const Qos& qos,
                         const char* what) {
  return check(dds_create_writer(participant, topic, qos.q, nullptr), what);
}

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
  const dds_return_t n =
      dds_waitset_wait(waitset, &triggered, 1, DDS_MSECS(std::max(0, timeout_ms)));
  check_rc(n, "dds_waitset_wait");
  return n > 0;
}

// Takes one sample; false when none is left. Invalid samples (instance state changes) are
// consumed and skipped.
template <class T>
bool take_one(dds_entity_t reader, T& out, dds_instance_handle_t* writer = nullptr) {
  for (;;) {
    void* samples[1] = {&out};
    dds_sample_info_t info{};
    const dds_return_t n = dds_take(reader, samples, &info, 1, 1);
    check_rc(n, "dds_take");
    if (n != 1) return false;
    if (!info.valid_data) continue;
    if (writer != nullptr) *writer = info.publication_handle;
    return true;
  }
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

dds_entity_t make_topic(dds_entity_t participant, const dds_topic_descriptor_t* desc,
                        const BridgeConfig& c, const char* leaf) {
  return check(dds_create_topic(participant, desc, topic_name(c, leaf).c_str(), nullptr, nullptr),
               (std::string("dds_create_topic ") + leaf).c_str());
}

// Identities name files: no path separators, no leading dot.
bool valid_identity(const std::string& name) {
  if (name.empty() || name.size() > 64 || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
           ch == '_' || ch == '-' || ch == '.';
  });
}

// The participant QoS that loads the security plugins with `files`: the "dds.sec.*"
// properties of DDS Security 1.1 as Cyclone 0.10 reads them (dds_security_api_defs.h).
dds_qos_t* security_qos(const SecurityFiles& f) {
  dds_qos_t* q = dds_create_qos();
  const auto uri = [](const std::string& path) { return "file:" + path; };
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_LIBRARY_PATH, f.auth_plugin.c_str());
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_LIBRARY_INIT, "init_authentication");
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_LIBRARY_FINALIZE, "finalize_authentication");
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_LIBRARY_PATH, f.access_plugin.c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_LIBRARY_INIT, "init_access_control");
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_LIBRARY_FINALIZE, "finalize_access_control");
  dds_qset_prop(q, DDS_SEC_PROP_CRYPTO_LIBRARY_PATH, f.crypto_plugin.c_str());
  dds_qset_prop(q, DDS_SEC_PROP_CRYPTO_LIBRARY_INIT, "init_crypto");
  dds_qset_prop(q, DDS_SEC_PROP_CRYPTO_LIBRARY_FINALIZE, "finalize_crypto");
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_IDENTITY_CA, uri(f.identity_ca).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_IDENTITY_CERT, uri(f.identity_certificate).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_AUTH_PRIV_KEY, uri(f.private_key).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_PERMISSIONS_CA, uri(f.permissions_ca).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_GOVERNANCE, uri(f.governance).c_str());
  dds_qset_prop(q, DDS_SEC_PROP_ACCESS_PERMISSIONS, uri(f.permissions).c_str());
  return q;
}

// A publisher or subscriber in one partition.
dds_qos_t* partition_qos(const std::string& partition) {
  dds_qos_t* q = dds_create_qos();
  const char* names[1] = {partition.c_str()};
  dds_qset_partition(q, 1, names);
  return q;
}

bool same_guid(const dds_guid_t& a, const dds_guid_t& b) {
  return std::memcmp(a.v, b.v, sizeof a.v) == 0;
}

}  // namespace

void copy_bounded(char* field, std::size_t size, const std::string& text) noexcept {
  if (size == 0) return;
  const std::size_t n = std::min(size - 1, text.size());
  std::memcpy(field, text.data(), n);
  field[n] = '\0';
}

SecurityFiles security_files(const SecurityConfig& security) {
  if (!valid_identity(security.identity)) {
    throw DdsError("security identity must be a file name (letters, digits, '_', '-', '.'), not '" +
                   security.identity + "'");
  }
  if (security.dir.empty()) throw DdsError("security directory must not be empty");
  const std::string dir = std::filesystem::absolute(security.dir).lexically_normal().string();
  const std::string id = dir + "/" + security.identity;
  const std::string plugins = TAU_DDS_SECURITY_PLUGIN_DIR;
  return SecurityFiles{dir + "/ca.pem",
                       id + ".pem",
                       id + ".key",
                       dir + "/ca.pem",
                       dir + "/governance.p7s",
                       id + ".permissions.p7s",
                       plugins + "/libdds_security_auth.so",
                       plugins + "/libdds_security_ac.so",
                       plugins + "/libdds_security_crypto.so"};
}

void check_security_files(const SecurityConfig& security) {
  if (!security.enabled) return;
  const SecurityFiles f = security_files(security);
  for (const std::string* plugin : {&f.auth_plugin, &f.access_plugin, &f.crypto_plugin}) {
    if (!std::filesystem::is_regular_file(*plugin)) {
      throw DdsError(
          "security: " + *plugin +
          " is missing (Cyclone DDS's security plugins: apt-get install libddsc0debian)");
    }
  }
  for (const std::string* file :
       {&f.identity_ca, &f.governance, &f.identity_certificate, &f.private_key, &f.permissions}) {
    std::error_code ec;
    const bool regular = std::filesystem::is_regular_file(*file, ec);
    if (!regular || !std::ifstream(*file).good()) {
      throw DdsError("security: " + *file + (regular ? " cannot be read" : " is missing") +
                     " (tools/dds-certs makes it; identity '" + security.identity + "' in " +
                     security.dir + ")");
    }
  }
  // What the plugins will check at the participant's creation, checked now with a message
  // that names the file (Cyclone only logs a reason and fails).
  verify_security_files(f, static_cast<std::int64_t>(std::time(nullptr)));
}

int create_participant(const BridgeConfig& config) {
  if (!config.security.enabled) {
    return check(dds_create_participant(config.domain_id, nullptr, nullptr),
                 "dds_create_participant (check CYCLONEDDS_URI and the domain id)");
  }
  check_security_files(config.security);
  dds_qos_t* qos = security_qos(security_files(config.security));
  const dds_entity_t p = dds_create_participant(config.domain_id, qos, nullptr);
  dds_delete_qos(qos);
  if (p < 0) {
    throw DdsError(std::string("dds_create_participant with DDS Security (identity '") +
                   config.security.identity + "' in " + config.security.dir +
                   "): " + dds_strretcode(p) +
                   "; the files must come from one tools/dds-certs run, with the certificate "
                   "and permissions still valid and the permissions granting domain " +
                   std::to_string(config.domain_id) + " (Cyclone's log above says which)");
  }
  return p;
}

std::string reply_partition(std::uint32_t robot_id, std::uint32_t client_id) {
  return "reply." + std::to_string(robot_id) + "." + std::to_string(client_id);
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
  if (config.command_buffer < 16 || config.command_buffer > 65536) {
    throw DdsError("command buffer must be 16..65536 samples, not " +
                   std::to_string(config.command_buffer));
  }
  if (config.link_timeout_ms < 0 || config.link_timeout_ms > 60000) {
    throw DdsError("link timeout must be 0 (off) .. 60000 ms, not " +
                   std::to_string(config.link_timeout_ms));
  }
  if (config.security.enabled) {
    (void)security_files(config.security);  // names a bad identity
    if (config.domain_id > 230) {
      throw DdsError("domain must be 0..230 with DDS Security (its access control), not " +
                     std::to_string(config.domain_id));
    }
  }
}

Participant::Participant(const BridgeConfig& config, Role role) : config_(config) {
  validate(config);
  participant_ = create_participant(config);
  try {
    if (role == Role::kFull) {
      command_topic_ = make_topic(participant_, &tau_msg_Command_desc, config, "command");
      reply_topic_ = make_topic(participant_, &tau_msg_CommandReply_desc, config, "command_reply");
      setpoint_topic_ = make_topic(participant_, &tau_msg_Setpoint_desc, config, "setpoint");
      heartbeat_topic_ = make_topic(participant_, &tau_msg_CellHeartbeat_desc, config, "heartbeat");
    }
    state_topic_ = make_topic(participant_, &tau_msg_RobotState_desc, config, "state");
    event_topic_ = make_topic(participant_, &tau_msg_Event_desc, config, "event");
    status_topic_ = make_topic(participant_, &tau_msg_Status_desc, config, "status");
    diagnostics_topic_ = make_topic(participant_, &tau_msg_Diagnostics_desc, config, "diagnostics");
  } catch (...) {
    // With security a topic the permissions do not grant is refused: the destructor does not
    // run for a constructor that throws.
    dds_delete(participant_);
    throw;
  }
}

Participant::~Participant() {
  if (participant_ > 0) dds_delete(participant_);
}

// ---- robot side ------------------------------------------------------------------------------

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

// ---- cell side -------------------------------------------------------------------------------

CellEndpoint::CellEndpoint(const BridgeConfig& config, Role role)
    : participant_(config, role), monitor_(role == Role::kMonitor) {
  const dds_entity_t p = participant_.handle();
  // Sequence numbers start from the clock so a restarted cell client does not reuse old ones.
  const auto now_us =
      static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                     std::chrono::system_clock::now().time_since_epoch())
                                     .count());
  next_seq_ = now_us;
  client_id_ = config.client_id;
  if (client_id_ == 0) {
    const auto mixed = (static_cast<std::uint64_t>(::getpid()) << 20) ^ now_us;
    client_id_ = static_cast<std::uint32_t>(mixed ^ (mixed >> 32));
    if (client_id_ == 0) client_id_ = 1;
  }
  if (!monitor_) {
    // The filter before the reader (the topic entity is this participant's own).
    check_rc(
        dds_set_topic_filter_and_arg(participant_.reply_topic(), &CellEndpoint::own_reply, this),
        "dds_set_topic_filter_and_arg command_reply");
    // Readers first, so the robot discovers where to send replies before our first command;
    // in this client's partition only, where the robot writes its replies and no others.
    dds_qos_t* sq = partition_qos(reply_partition(config.robot_id, client_id_));
    const dds_entity_t subscriber = dds_create_subscriber(p, sq, nullptr);
    dds_delete_qos(sq);
    check(subscriber, "dds_create_subscriber command_reply (partition of this client)");
    reply_reader_ = make_reader(subscriber, participant_.reply_topic(),
                                Qos().reliable().keep_all(kReplyBuffer).not_durable(),
                                "dds_create_reader command_reply");
  }
  state_reader_ =
      make_reader(p, participant_.state_topic(), Qos().reliable().keep_last(1).transient_local(),
                  "dds_create_reader state");
  event_reader_ =
      make_reader(p, participant_.event_topic(),
                  Qos().reliable().keep_last(kEventReaderDepth).transient_local(kEventDepth),
                  "dds_create_reader event");
  status_reader_ =
      make_reader(p, participant_.status_topic(), Qos().reliable().keep_last(1).transient_local(),
                  "dds_create_reader status");
  diagnostics_reader_ =
      make_reader(p, participant_.diagnostics_topic(),
                  Qos().reliable().keep_last(1).transient_local(), "dds_create_reader diagnostics");
  if (!monitor_) {
    command_writer_ = make_writer(p, participant_.command_topic(),
                                  Qos().reliable().keep_all(config.command_buffer).not_durable(),
                                  "dds_create_writer command");
    setpoint_writer_ = make_writer(p, participant_.setpoint_topic(),
                                   Qos().reliable().keep_last(kSetpointDepth).not_durable(),
                                   "dds_create_writer setpoint");
    heartbeat_writer_ = make_writer(p, participant_.heartbeat_topic(),
                                    Qos().best_effort().keep_last(1).not_durable(),
                                    "dds_create_writer heartbeat");
    reply_waitset_ = make_waitset(p, reply_reader_);
  }
  state_waitset_ = make_waitset(p, state_reader_);
  event_waitset_ = make_waitset(p, event_reader_);
  status_waitset_ = make_waitset(p, status_reader_);
  diagnostics_waitset_ = make_waitset(p, diagnostics_reader_);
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
    check_rc(dds_get_subscription_matched_status(state_reader_, &sta), "matched status");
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
  if (monitor_) throw DdsError(std::string("a monitor sends nothing (") + what + ")");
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
  return take_until<tau_msg_CommandReply>(
      reply_reader_, reply_waitset_, timeout_ms, [&](const tau_msg_CommandReply& r) {
        return r.robot_id == id && r.client_id == client_id_ && r.seq == seq;
      });
}

std::optional<tau_msg_CommandReply> CellEndpoint::next_reply(int timeout_ms) {
  check_sends("it has no replies to wait for");
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_CommandReply>(
      reply_reader_, reply_waitset_, timeout_ms,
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

std::optional<tau_msg_RobotState> CellEndpoint::next_state(int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_RobotState>(
      state_reader_, state_waitset_, timeout_ms,
      [&](const tau_msg_RobotState& s) { return s.robot_id == id; });
}

std::optional<tau_msg_Event> CellEndpoint::next_event(int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_Event>(event_reader_, event_waitset_, timeout_ms,
                                   [&](const tau_msg_Event& e) { return e.robot_id == id; });
}

std::optional<tau_msg_Status> CellEndpoint::next_status(int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_Status>(status_reader_, status_waitset_, timeout_ms,
                                    [&](const tau_msg_Status& s) { return s.robot_id == id; });
}

std::optional<tau_msg_Diagnostics> CellEndpoint::next_diagnostics(int timeout_ms) {
  const std::uint32_t id = participant_.config().robot_id;
  return take_until<tau_msg_Diagnostics>(
      diagnostics_reader_, diagnostics_waitset_, timeout_ms,
      [&](const tau_msg_Diagnostics& d) { return d.robot_id == id; });
}

}  // namespace tau::dds
