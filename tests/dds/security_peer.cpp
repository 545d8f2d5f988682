// The other process of tests/dds/security_test.cpp and dds_security_bench: a cell controller
// (CellEndpoint) or a monitor, with or without DDS Security, that prints what it saw as
// "key value" lines and exits 0 (2 on bad usage).
//
//   dds_security_peer --prefix P [--security DIR --identity NAME] --timeout-ms N MODE
//   MODE command  wait for the robot, send ENABLE, wait for its reply and a state:
//                 "matched 0|1", "reply accepted|rejected|none", "state CYCLE|none"
//   MODE monitor  a state reader only, then try to make a command writer:
//                 "state_reader ok|ERROR", "state CYCLE|none", "command_writer ok|ERROR",
//                 "cell_endpoint ok|ERROR"; then a monitor CellEndpoint (Role::kMonitor):
//                 "monitor_endpoint ok|ERROR", "monitor_state CYCLE|none",
//                 "monitor_event KIND|none", "monitor_diagnostics ok|none",
//                 "monitor_send sent|ERROR"
//   MODE echo     for the benchmark: answer every state whose mode is kEchoMode with a
//                 setpoint (t_s = its cycle, target_m[0] = states received so far); ends at
//                 a state of mode kQuitMode
#include <dds/dds.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include "peer_process.hpp"
#include "tau-cell/endpoint.hpp"
#include "tau/dds/dds.hpp"

namespace {

using tau::dds::BridgeConfig;

void say(const std::string& key, const std::string& value) {
  std::cout << key << " " << value << std::endl;  // flushed: the test reads it live
}

int command(const BridgeConfig& config, int timeout_ms) {
  tau::cell::CellEndpoint cell(config);
  say("matched", cell.wait_for_robot(timeout_ms) ? "1" : "0");
  tau_msg_Command cmd{};
  cmd.kind = tau_msg_COMMAND_ENABLE;
  const std::uint64_t seq = cell.send(cmd);
  say("client", std::to_string(cell.client_id()));
  const auto reply = cell.wait_reply(seq, timeout_ms);
  say("reply", !reply ? "none" : reply->accepted ? "accepted" : "rejected");
  const auto state = cell.next_state(timeout_ms);
  say("state", state ? std::to_string(state->cycle) : "none");
  return 0;
}

int monitor(const BridgeConfig& config, int timeout_ms) {
  const dds_entity_t p = tau::dds::create_participant(config);
  const std::string prefix = config.topic_prefix + "/";
  const dds_entity_t state_topic =
      dds_create_topic(p, &tau_msg_RobotState_desc, (prefix + "state").c_str(), nullptr, nullptr);
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
  const dds_entity_t reader =
      state_topic < 0 ? state_topic : dds_create_reader(p, state_topic, qos, nullptr);
  say("state_reader", reader < 0 ? dds_strretcode(reader) : "ok");
  std::string state = "none";
  if (reader > 0) {
    const dds_entity_t ws = dds_create_waitset(p);
    const dds_entity_t rc = dds_create_readcondition(reader, DDS_ANY_STATE);
    dds_waitset_attach(ws, rc, rc);
    tau_msg_RobotState sample{};
    void* samples[1] = {&sample};
    dds_sample_info_t info{};
    if (dds_waitset_wait(ws, nullptr, 0, DDS_MSECS(timeout_ms)) > 0 &&
        dds_take(reader, samples, &info, 1, 1) == 1 && info.valid_data) {
      state = std::to_string(sample.cycle);
    }
  }
  say("state", state);
  // The command writer: the permissions grant the monitor nothing on the command topic, so
  // Cyclone refuses the topic already (check_create_topic), and with it the writer.
  const dds_entity_t command_topic =
      dds_create_topic(p, &tau_msg_Command_desc, (prefix + "command").c_str(), nullptr, nullptr);
  const dds_entity_t writer =
      command_topic < 0 ? command_topic : dds_create_writer(p, command_topic, qos, nullptr);
  dds_delete_qos(qos);
  say("command_writer", writer < 0 ? dds_strretcode(writer) : "ok");
  if (writer > 0) {
    tau_msg_Command cmd{};
    cmd.robot_id = config.robot_id;
    cmd.kind = tau_msg_COMMAND_ENABLE;
    dds_write(writer, &cmd);
  }
  dds_delete(p);
  try {
    tau::cell::CellEndpoint cell(config);
    say("cell_endpoint", "ok");
  } catch (const std::exception& e) {
    say("cell_endpoint", e.what());
  }
  try {
    tau::cell::CellEndpoint watcher(config, tau::dds::Role::kMonitor);
    say("monitor_endpoint", "ok");
    const auto s = watcher.next_state(timeout_ms);
    say("monitor_state", s ? std::to_string(s->cycle) : "none");
    const auto e = watcher.next_event(timeout_ms);
    say("monitor_event", e ? std::to_string(e->kind) : "none");
    say("monitor_diagnostics", watcher.next_diagnostics(timeout_ms) ? "ok" : "none");
    watcher.heartbeat();  // nothing to send: no error
    try {
      (void)watcher.send(tau_msg_Command{});
      say("monitor_send", "sent");
    } catch (const std::exception& ex) {
      say("monitor_send", ex.what());
    }
  } catch (const std::exception& e) {
    say("monitor_endpoint", e.what());
  }
  return 0;
}

int echo(const BridgeConfig& config, int timeout_ms) {
  tau::cell::CellEndpoint cell(config);
  say("matched", cell.wait_for_robot(timeout_ms) ? "1" : "0");
  double received = 0;
  for (;;) {
    const auto state = cell.next_state(timeout_ms);
    if (!state) break;  // the robot went away
    received += 1;
    if (state->mode == tau::test::kQuitMode) break;
    if (state->mode == tau::test::kEchoMode) {
      const double target[3] = {received, 0.0, 0.0};
      cell.send_setpoint(static_cast<double>(state->cycle), target);
    }
  }
  say("received", std::to_string(static_cast<long long>(received)));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  BridgeConfig config;
  int timeout_ms = 5000;
  std::string mode;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--prefix" && has_value) {
      config.topic_prefix = argv[++i];
    } else if (a == "--security" && has_value) {
      config.security.enabled = true;
      config.security.dir = argv[++i];
    } else if (a == "--identity" && has_value) {
      config.security.identity = argv[++i];
    } else if (a == "--timeout-ms" && has_value) {
      timeout_ms = std::atoi(argv[++i]);
    } else if (mode.empty() && a[0] != '-') {
      mode = a;
    } else {
      std::cerr << "dds_security_peer: bad argument '" << a << "'\n";
      return 2;
    }
  }
  try {
    if (mode == "command") return command(config, timeout_ms);
    if (mode == "monitor") return monitor(config, timeout_ms);
    if (mode == "echo") return echo(config, timeout_ms);
  } catch (const std::exception& e) {
    say("error", e.what());
    return 0;
  }
  std::cerr << "dds_security_peer: MODE must be command, monitor or echo\n";
  return 2;
}
