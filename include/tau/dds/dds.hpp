#pragma once
// The middleware bridge: Cyclone DDS participants, topics, readers and writers for the TAU
// types of idl/tau.idl. Here: the participant (both ends) and the robot's endpoint; the cell's
// endpoint is tools/tau-cell/endpoint.hpp. Not real-time: the controller runs these on its own
// non-RT thread and exchanges plain structs with the loop through SPSC rings
// (tau/loop/mailbox.hpp).
//
// Topics (prefix configurable, default "tau") and their QoS (why: README "The cell interface"):
//   <prefix>/command        cell -> robot  reliable, KEEP_ALL, volatile; the robot's reader holds
//                                          up to command_buffer samples, then the writer blocks
//                                          (flow control): no command is ever dropped unseen
//   <prefix>/command_reply  robot -> cell  reliable, KEEP_ALL, volatile, keyed by client; one
//                                          writer per client, in that client's partition
//                                          (reply_partition): a client receives only its own
//   <prefix>/setpoint       cell -> robot  reliable, KEEP_LAST 64, volatile
//   <prefix>/heartbeat      cell -> robot  best-effort reader (any writer matches), KEEP_LAST 1
//   <prefix>/state          robot -> cell  reliable, KEEP_LAST 1, transient-local; offers a
//                                          deadline (kStateDeadlineMs) and an automatic
//                                          liveliness lease (kLivelinessLeaseMs)
//   <prefix>/event          robot -> cell  reliable, KEEP_ALL writer (never overwrites an event a
//                                          reader lacks), transient-local (the last 64)
//   <prefix>/status         robot -> cell  reliable, KEEP_LAST 1, transient-local, on change:
//                                          the current mode, fault and motion owner
//   <prefix>/diagnostics    robot -> cell  reliable, KEEP_LAST 1, transient-local, 1 Hz
// The robot's readers ask for no deadline or lease, so a client with default QoS matches.
// Robot writes of replies and events never wait: a write the middleware cannot make now (a
// reader has not acknowledged enough) returns false and is made again later (back-pressure).
//
// DDS Security (SecurityConfig): the participant gets Cyclone's authentication, access-control
// and crypto plugins and the files of tools/dds-certs as QoS properties ("dds.sec.*"), so
// CYCLONEDDS_URI keeps only the network configuration. A participant that asks for security
// and cannot have it is an error, never an insecure participant.
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "tau.h"  // generated from idl/tau.idl

namespace tau::dds {

/// The state writer promises a sample at least this often: readers may ask for any deadline
/// at or above it (state at ≥ 10 Hz).
inline constexpr int kStateDeadlineMs = 100;
/// Automatic liveliness lease offered by every robot writer: readers may ask for ≥ this.
inline constexpr int kLivelinessLeaseMs = 250;

/// [dds] security: the participant authenticates with a certificate of the cell's CA, may read
/// and write only what its signed permissions grant, and encrypts what it sends. The files are
/// those of tools/dds-certs, in `dir`: ca.pem (identity and permissions CA), governance.p7s,
/// and <identity>.pem, <identity>.key, <identity>.permissions.p7s.
struct SecurityConfig {
  bool enabled = false;
  std::string dir = "/etc/tau/dds-security";
  std::string identity = "controller";  ///< the controller; a cell controller "cell"
};

/// The files one participant loads, as absolute paths (plugins included).
struct SecurityFiles {
  std::string identity_ca;
  std::string identity_certificate;
  std::string private_key;
  std::string permissions_ca;
  std::string governance;
  std::string permissions;
  std::string auth_plugin;    ///< libdds_security_auth.so (Debian: libddsc0debian)
  std::string access_plugin;  ///< libdds_security_ac.so
  std::string crypto_plugin;  ///< libdds_security_crypto.so
};

struct BridgeConfig {
  std::uint32_t domain_id = 0;  ///< DDS domain; the default 0 unless the cell uses another
  std::uint32_t robot_id = 1;   ///< the key this controller answers to
  std::string topic_prefix = "tau";
  int command_buffer = 256;  ///< commands the robot's reader holds before writers block
  /// Robot side: a client moving the robot must be heard from (command, setpoint or
  /// heartbeat) at least this often, or the robot stops. 0 = no supervision.
  int link_timeout_ms = 1000;
  /// Cell side: this client's id (0 = one picked from the process id and the clock).
  std::uint32_t client_id = 0;
  SecurityConfig security;  ///< off by default: any participant of the domain is trusted
};

/// Thrown for any DDS call that fails: what() names the call and Cyclone's reason.
class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws DdsError naming what is out of range (the participant's constructor calls it).
void validate(const BridgeConfig& config);

/// The partition of the replies to `client_id` of robot `robot_id`: "reply.<robot>.<client>"
/// (decimal). The robot writes a client's replies there only; the client reads there only.
[[nodiscard]] std::string reply_partition(std::uint32_t robot_id, std::uint32_t client_id);

/// The files `security` names (whether enabled or not). Throws DdsError for a bad identity.
[[nodiscard]] SecurityFiles security_files(const SecurityConfig& security);
/// With security enabled: throws DdsError naming the first file (plugins included) that is
/// missing or unreadable, and how to make it, then what verify_security_files finds wrong
/// (chain, dates, signatures, subject; tau/dds/security_check.hpp). Without: does nothing.
void check_security_files(const SecurityConfig& security);
/// Creates the DDS participant of `config`, with DDS Security when it is enabled (the files
/// checked first); the caller owns the handle (dds_delete). Throws DdsError.
[[nodiscard]] int create_participant(const BridgeConfig& config);

/// What a participant does: a robot or a cell controller use every topic; a monitor only
/// reads state, event, status and diagnostics (its DDS Security permissions grant nothing else, and
/// a topic not granted cannot even be created).
enum class Role { kFull, kMonitor };

/// RAII DDS participant with the TAU topics (kMonitor: only state, event, status, diagnostics;
/// the others are 0).
class Participant {
 public:
  explicit Participant(const BridgeConfig& config, Role role = Role::kFull);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  [[nodiscard]] int handle() const noexcept { return participant_; }
  [[nodiscard]] const BridgeConfig& config() const noexcept { return config_; }
  [[nodiscard]] int command_topic() const noexcept { return command_topic_; }
  [[nodiscard]] int reply_topic() const noexcept { return reply_topic_; }
  [[nodiscard]] int setpoint_topic() const noexcept { return setpoint_topic_; }
  [[nodiscard]] int heartbeat_topic() const noexcept { return heartbeat_topic_; }
  [[nodiscard]] int state_topic() const noexcept { return state_topic_; }
  [[nodiscard]] int event_topic() const noexcept { return event_topic_; }
  [[nodiscard]] int status_topic() const noexcept { return status_topic_; }
  [[nodiscard]] int diagnostics_topic() const noexcept { return diagnostics_topic_; }

 private:
  BridgeConfig config_;
  int participant_ = 0;
  int command_topic_ = 0;
  int reply_topic_ = 0;
  int setpoint_topic_ = 0;
  int heartbeat_topic_ = 0;
  int state_topic_ = 0;
  int event_topic_ = 0;
  int status_topic_ = 0;
  int diagnostics_topic_ = 0;
};

/// A command with the DDS handle of the writer that sent it.
struct ReceivedCommand {
  tau_msg_Command command{};
  std::uint64_t writer = 0;  ///< dds_instance_handle_t of the sending writer
};

/// The robot's side: takes commands, setpoints and heartbeats addressed to its robot_id,
/// replies, publishes state, events and diagnostics.
class RobotEndpoint {
 public:
  explicit RobotEndpoint(const BridgeConfig& config);
  ~RobotEndpoint();
  RobotEndpoint(const RobotEndpoint&) = delete;
  RobotEndpoint& operator=(const RobotEndpoint&) = delete;

  /// Waits up to timeout_ms until a command, setpoint or heartbeat is there; true if one is.
  bool wait(int timeout_ms);
  /// Takes the next command for this robot (others are taken, dropped and counted); false
  /// when there is none. Never waits.
  bool take_command(ReceivedCommand& out);
  bool take_setpoint(tau_msg_Setpoint& out);
  bool take_heartbeat(tau_msg_CellHeartbeat& out);
  /// True once the reply writer of `client_id` (made on first use, in the client's partition)
  /// has matched a reader in the participant of `writer` (the command's sender), waiting up to
  /// timeout_ms for discovery to get there: a reply written before that match would not reach
  /// the client (replies are volatile). Each writer is waited for once (a sender that has no
  /// reply reader at all costs one timeout).
  bool wait_reply_route(std::uint32_t client_id, std::uint64_t writer, int timeout_ms);
  /// Publishes the reply to command `seq` of `client_id` (in its partition); `reason` is
  /// truncated to the bound. Never waits: false when it cannot be written now, because that
  /// client's reader has not acknowledged its earlier replies, or because its reply writer
  /// (made at the client's first command) has matched no reader yet, for up to
  /// kReplyRouteWaitMs after it was made (discovery under load: a reply written before the
  /// match would reach nobody). The caller keeps it and writes it again later.
  bool reply(std::uint32_t client_id, std::uint64_t seq, bool accepted, bool busy,
             const std::string& reason);
  /// Publish a sample (robot_id and the protocol version are filled in).
  void publish_state(tau_msg_RobotState state);
  /// Never waits: false when a reader has not acknowledged enough earlier events (the caller
  /// keeps it, in order, and publishes it again later).
  bool publish_event(tau_msg_Event event);
  void publish_status(tau_msg_Status status);
  void publish_diagnostics(tau_msg_Diagnostics diagnostics);
  /// Reply writers made so far (one per client, the oldest deleted past kMaxReplyRoutes).
  [[nodiscard]] std::size_t reply_routes() const noexcept { return routes_.size(); }
  static constexpr std::size_t kMaxReplyRoutes = 32;
  /// How long a new client's replies wait for its reply reader to be discovered; after it a
  /// client that has none (a bare command writer) gets its replies written to nobody.
  static constexpr int kReplyRouteWaitMs = 5000;
  /// Commands, setpoints and heartbeats seen for other robots.
  [[nodiscard]] std::uint64_t foreign_samples() const noexcept { return foreign_; }
  /// Number of matched cell-side readers of the state topic (discovery finished).
  [[nodiscard]] int matched_state_readers() const;

 private:
  /// One client's reply writer, in a publisher of its partition.
  struct ReplyRoute {
    std::uint32_t client_id = 0;
    int publisher = 0;
    int writer = 0;
    std::uint64_t used = 0;                     ///< use_counter_ at the last use (LRU)
    std::int64_t created_ms = 0;                ///< steady clock [ms] when it was made
    bool matched = false;                       ///< a reply reader was matched once
    std::vector<std::uint64_t> routed_writers;  ///< command writers whose replies can go out
  };
  ReplyRoute& route(std::uint32_t client_id);

  Participant participant_;
  int command_reader_ = 0;
  int setpoint_reader_ = 0;
  int heartbeat_reader_ = 0;
  int state_writer_ = 0;
  int event_writer_ = 0;
  int status_writer_ = 0;
  int diagnostics_writer_ = 0;
  int waitset_ = 0;  ///< made once: wait() runs ~100 times a second
  std::vector<ReplyRoute> routes_;
  std::uint64_t use_counter_ = 0;
  std::uint64_t foreign_ = 0;
};

/// Copies `text` into a bounded IDL string field of capacity `size` (including the NUL).
void copy_bounded(char* field, std::size_t size, const std::string& text) noexcept;

}  // namespace tau::dds
