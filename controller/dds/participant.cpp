// The participant: configuration checks, creation (with DDS Security when enabled) and the
// TAU topics.
#include <dds/dds.h>

#include <cstring>
#include <string>

#include "tau/dds/entities.hpp"
#include "tau/dds/dds.hpp"

namespace tau::dds {

void copy_bounded(char* field, std::size_t size, const std::string& text) noexcept {
  if (size == 0) return;
  const std::size_t n = std::min(size - 1, text.size());
  std::memcpy(field, text.data(), n);
  field[n] = '\0';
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

}  // namespace tau::dds
