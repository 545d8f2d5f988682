#include "tau-cell/format.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>

#include "tau/dds/names.hpp"

namespace tau::cell {
namespace {

using ull = unsigned long long;
using ll = long long;


void json_number(std::string& out, double v) {
  if (std::isfinite(v)) {
    append(out, "%.9f", v);
  } else {
    out += "null";
  }
}

void json_triple(std::string& out, const char* key, const double (&v)[3]) {
  out += ",\"";
  out += key;
  out += "\":[";
  for (int i = 0; i < 3; ++i) {
    if (i > 0) out += ',';
    json_number(out, v[i]);
  }
  out += ']';
}

void json_string(std::string& out, const char* key, std::string_view text) {
  out += ",\"";
  out += key;
  out += "\":\"";
  out += json_escape(text);
  out += '"';
}

std::uint16_t client_count(const tau_msg_RobotState& s) {
  constexpr std::uint16_t kMax = sizeof s.clients / sizeof s.clients[0];
  return s.client_count < kMax ? s.client_count : kMax;
}

// A bounded IDL string that might lack its NUL (a sample is not trusted to be well formed).
template <std::size_t N>
std::string_view bounded(const char (&field)[N]) {
  std::size_t n = 0;
  while (n < N && field[n] != '\0') ++n;
  return {field, n};
}

}  // namespace

namespace {
[[gnu::format(printf, 2, 0)]] void vappend(std::string& out, const char* fmt, va_list ap) {
  char buf[512];
  const int n = std::vsnprintf(buf, sizeof buf, fmt, ap);
  if (n > 0) out.append(buf, std::min<std::size_t>(static_cast<std::size_t>(n), sizeof buf - 1));
}
}  // namespace

void append(std::string& out, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vappend(out, fmt, ap);
  va_end(ap);
}

void append_line(std::string& out, const char* fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vappend(out, fmt, ap);
  va_end(ap);
  out += '\n';
}

std::string json_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    switch (ch) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (c < 0x20) {
          append(out, "\\u%04x", c);
        } else {
          out += ch;
        }
    }
  }
  return out;
}

std::string state_text(const tau_msg_RobotState& s) {
  std::string out;
  append(out, "cycle %llu  mode %s\n", static_cast<ull>(s.cycle), tau::dds::mode_name(s.mode));
  append(out, "  tcp command  %12.6f %12.6f %12.6f m\n", s.tcp_command_m[0], s.tcp_command_m[1],
         s.tcp_command_m[2]);
  append(out, "  tcp actual   %12.6f %12.6f %12.6f m\n", s.tcp_actual_m[0], s.tcp_actual_m[1],
         s.tcp_actual_m[2]);
  append(out, "  joints cmd   %12.6f %12.6f %12.6f rad\n", s.joint_command_rad[0],
         s.joint_command_rad[1], s.joint_command_rad[2]);
  append(out, "  joints act   %12.6f %12.6f %12.6f rad\n", s.joint_actual_rad[0],
         s.joint_actual_rad[1], s.joint_actual_rad[2]);
  append(out, "  statusword   0x%04x 0x%04x 0x%04x\n", s.drive_state[0], s.drive_state[1],
         s.drive_state[2]);
  const std::string fault(bounded(s.fault_text));
  append(out, "  fault        %s (0x%08x)\n", s.fault_code != 0 ? fault.c_str() : "none",
         static_cast<unsigned>(s.fault_code));
  append(out, "  motion       owner %u, active seq %llu, %u queued, override %.3f\n",
         static_cast<unsigned>(s.motion_owner), static_cast<ull>(s.active_seq),
         static_cast<unsigned>(s.queue_length), s.speed_override);
  if (s.stop_category >= 0) {
    append(out, "  stop         category %d (README \"Stop categories\")\n", s.stop_category);
  }
  append(out, "  commands     last seq %llu, %llu replies dropped\n",
         static_cast<ull>(s.last_command_seq), static_cast<ull>(s.replies_dropped));
  for (std::uint16_t i = 0; i < client_count(s); ++i) {
    const tau_msg_ClientStats& c = s.clients[i];
    append(out, "  client %-10u %llu commands, %llu rejected (%llu busy), last seq %llu\n",
           static_cast<unsigned>(c.client_id), static_cast<ull>(c.commands),
           static_cast<ull>(c.rejected), static_cast<ull>(c.busy), static_cast<ull>(c.last_seq));
  }
  append(out, "  loop         %llu overruns, max wake-up latency %lld us",
         static_cast<ull>(s.overruns), static_cast<ll>(s.max_latency_ns / 1000));
  return out;
}

std::string state_json(const tau_msg_RobotState& s) {
  std::string out;
  append(out, "{\"cycle\":%llu,\"stamp_ns\":%lld", static_cast<ull>(s.cycle),
         static_cast<ll>(s.stamp_ns));
  json_string(out, "mode", tau::dds::mode_name(s.mode));
  json_triple(out, "tcp_command", s.tcp_command_m);
  json_triple(out, "tcp_actual", s.tcp_actual_m);
  json_triple(out, "joint_command", s.joint_command_rad);
  json_triple(out, "joint_actual", s.joint_actual_rad);
  append(out, ",\"drive_state\":[%u,%u,%u],\"fault_code\":%u", s.drive_state[0], s.drive_state[1],
         s.drive_state[2], static_cast<unsigned>(s.fault_code));
  json_string(out, "fault_text", bounded(s.fault_text));
  append(out,
         ",\"overruns\":%llu,\"max_latency_ns\":%lld,\"last_command_seq\":%llu,"
         "\"motion_owner\":%u,\"active_seq\":%llu,\"queue_length\":%u,\"speed_override\":",
         static_cast<ull>(s.overruns), static_cast<ll>(s.max_latency_ns),
         static_cast<ull>(s.last_command_seq), static_cast<unsigned>(s.motion_owner),
         static_cast<ull>(s.active_seq), static_cast<unsigned>(s.queue_length));
  json_number(out, s.speed_override);
  append(out, ",\"replies_dropped\":%llu,\"stop_category\":%d,\"clients\":[",
         static_cast<ull>(s.replies_dropped), s.stop_category);
  for (std::uint16_t i = 0; i < client_count(s); ++i) {
    const tau_msg_ClientStats& c = s.clients[i];
    append(out,
           "%s{\"client_id\":%u,\"commands\":%llu,\"rejected\":%llu,\"busy\":%llu,"
           "\"last_seq\":%llu}",
           i > 0 ? "," : "", static_cast<unsigned>(c.client_id), static_cast<ull>(c.commands),
           static_cast<ull>(c.rejected), static_cast<ull>(c.busy), static_cast<ull>(c.last_seq));
  }
  out += "]}";
  return out;
}

std::string event_text(const tau_msg_Event& e) {
  std::string out;
  append(out, "#%llu %s", static_cast<ull>(e.number), tau::dds::event_name(e.kind));
  append(out, "  mode=%s", tau::dds::mode_name(e.mode));
  if (e.stop_category >= 0) append(out, "  stop=%d", e.stop_category);
  if (e.client_id != 0) append(out, "  client=%u", static_cast<unsigned>(e.client_id));
  if (e.seq != 0) append(out, "  seq=%llu", static_cast<ull>(e.seq));
  if (e.code != 0) append(out, "  code=0x%08x", static_cast<unsigned>(e.code));
  const std::string_view text = bounded(e.text);
  if (!text.empty()) {
    out += "  ";
    out += text;
  }
  return out;
}

std::string event_json(const tau_msg_Event& e) {
  std::string out;
  append(out, "{\"number\":%llu,\"stamp_ns\":%lld", static_cast<ull>(e.number),
         static_cast<ll>(e.stamp_ns));
  json_string(out, "kind", tau::dds::event_name(e.kind));
  json_string(out, "mode", tau::dds::mode_name(e.mode));
  append(out, ",\"client_id\":%u,\"seq\":%llu,\"code\":%u,\"stop_category\":%d",
         static_cast<unsigned>(e.client_id), static_cast<ull>(e.seq), static_cast<unsigned>(e.code),
         e.stop_category);
  json_string(out, "text", bounded(e.text));
  out += '}';
  return out;
}

std::string status_text(const tau_msg_Status& s) {
  std::string out;
  append(out, "mode=%s", tau::dds::mode_name(s.mode));
  if (s.fault_code != 0) {
    append(out, "  fault=0x%08x", static_cast<unsigned>(s.fault_code));
    if (s.fault_node != 0) append(out, " node=%u", static_cast<unsigned>(s.fault_node));
    if (s.fault_event != 0) append(out, " (event #%llu)", static_cast<ull>(s.fault_event));
    const std::string_view text = bounded(s.fault_text);
    if (!text.empty()) {
      out += "  ";
      out += text;
    }
  }
  if (s.motion_owner != 0) {
    append(out, "  owner=%u seq=%llu", static_cast<unsigned>(s.motion_owner),
           static_cast<ull>(s.active_seq));
  } else {
    out += "  owner=-";
  }
  if (s.stop_category >= 0) append(out, "  stop=%d", s.stop_category);
  append(out, "  last event #%llu", static_cast<ull>(s.last_event));
  return out;
}

std::string status_json(const tau_msg_Status& s) {
  std::string out;
  append(out, "{\"stamp_ns\":%lld", static_cast<ll>(s.stamp_ns));
  json_string(out, "mode", tau::dds::mode_name(s.mode));
  append(out, ",\"fault_code\":%u,\"fault_node\":%u", static_cast<unsigned>(s.fault_code),
         static_cast<unsigned>(s.fault_node));
  json_string(out, "fault_text", bounded(s.fault_text));
  append(out,
         ",\"fault_event\":%llu,\"motion_owner\":%u,\"active_seq\":%llu,"
         "\"last_event\":%llu,\"stop_category\":%d}",
         static_cast<ull>(s.fault_event), static_cast<unsigned>(s.motion_owner),
         static_cast<ull>(s.active_seq), static_cast<ull>(s.last_event), s.stop_category);
  return out;
}

std::string record_header() {
  return "stamp_ns,cycle,mode,tcp_command_x,tcp_command_y,tcp_command_z,tcp_actual_x,"
         "tcp_actual_y,tcp_actual_z,joint_command_1,joint_command_2,joint_command_3,"
         "joint_actual_1,joint_actual_2,joint_actual_3,fault_code";
}

std::string record_row(const tau_msg_RobotState& s) {
  std::string out;
  append(out, "%lld,%llu,%s", static_cast<ll>(s.stamp_ns), static_cast<ull>(s.cycle),
         tau::dds::mode_name(s.mode));
  for (const double* v :
       {s.tcp_command_m, s.tcp_actual_m, s.joint_command_rad, s.joint_actual_rad}) {
    append(out, ",%.9f,%.9f,%.9f", v[0], v[1], v[2]);
  }
  append(out, ",0x%08x", static_cast<unsigned>(s.fault_code));
  return out;
}

std::string diagnostics_header() {
  return "stamp_ns,cycles,latency_p50_ns,latency_p99_ns,latency_max_ns,compute_p50_ns,"
         "compute_p99_ns,compute_max_ns,overruns,can_tx_frames,can_tx_dropped,can_rx_frames,"
         "can_rx_kernel_drops,can_error_frames,can_malformed,bus_load_percent,commands,"
         "commands_rejected,foreign_commands,setpoints,heartbeats,events,emcy_1,emcy_2,emcy_3";
}

std::string diagnostics_row(const tau_msg_Diagnostics& d) {
  std::string out;
  append(out, "%lld,%llu,%lld,%lld,%lld,%lld,%lld,%lld,%llu", static_cast<ll>(d.stamp_ns),
         static_cast<ull>(d.cycles), static_cast<ll>(d.latency_p50_ns),
         static_cast<ll>(d.latency_p99_ns), static_cast<ll>(d.latency_max_ns),
         static_cast<ll>(d.compute_p50_ns), static_cast<ll>(d.compute_p99_ns),
         static_cast<ll>(d.compute_max_ns), static_cast<ull>(d.overruns));
  append(out, ",%llu,%llu,%llu,%llu,%llu,%llu,%.3f", static_cast<ull>(d.can_tx_frames),
         static_cast<ull>(d.can_tx_dropped), static_cast<ull>(d.can_rx_frames),
         static_cast<ull>(d.can_rx_kernel_drops), static_cast<ull>(d.can_error_frames),
         static_cast<ull>(d.can_malformed), d.bus_load_percent);
  append(out, ",%llu,%llu,%llu,%llu,%llu,%llu", static_cast<ull>(d.commands),
         static_cast<ull>(d.commands_rejected), static_cast<ull>(d.foreign_commands),
         static_cast<ull>(d.setpoints), static_cast<ull>(d.heartbeats),
         static_cast<ull>(d.events));
  for (const tau_msg_DriveDiagnostics& drive : d.drives) {
    append(out, ",%lu", static_cast<unsigned long>(drive.emcy_count));
  }
  return out;
}

EventGaps::Seen EventGaps::see(std::uint64_t number) noexcept {
  Seen seen;
  if (last_) {
    if (number <= *last_) {
      seen.restarted = true;
    } else if (number > *last_ + 1) {
      seen.lost = number - *last_ - 1;
      lost_total_ += seen.lost;
    }
  }
  last_ = number;
  return seen;
}

}  // namespace tau::cell
