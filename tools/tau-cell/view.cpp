#include "tau-cell/view.hpp"

#include <algorithm>
#include <cstdarg>
#include <cstdio>

#include "tau-cell/format.hpp"

namespace tau::cell {
namespace {

using ull = unsigned long long;



double us(long long ns) {
  return static_cast<double>(ns) * 1e-3;
}

void diagnostics_lines(std::string& out, const tau_msg_Diagnostics& d, double age_s) {
  append_line(out, "diagnostics (%.1f s ago), %llu cycles", age_s, static_cast<ull>(d.cycles));
  append_line(out, "  latency     p50 %8.1f  p99 %8.1f  max %8.1f us", us(d.latency_p50_ns),
       us(d.latency_p99_ns), us(d.latency_max_ns));
  append_line(out, "  compute     p50 %8.1f  p99 %8.1f  max %8.1f us   overruns %llu",
       us(d.compute_p50_ns), us(d.compute_p99_ns), us(d.compute_max_ns),
       static_cast<ull>(d.overruns));
  append_line(out, "  CAN tx      %llu frames, %llu dropped   bus load %.1f %%",
       static_cast<ull>(d.can_tx_frames), static_cast<ull>(d.can_tx_dropped), d.bus_load_percent);
  append_line(out, "  CAN rx      %llu frames, %llu kernel drops, %llu error frames, %llu malformed",
       static_cast<ull>(d.can_rx_frames), static_cast<ull>(d.can_rx_kernel_drops),
       static_cast<ull>(d.can_error_frames), static_cast<ull>(d.can_malformed));
  append_line(out,
       "  DDS         %llu commands (%llu rejected, %llu foreign), %llu setpoints, "
       "%llu heartbeats, %llu events",
       static_cast<ull>(d.commands), static_cast<ull>(d.commands_rejected),
       static_cast<ull>(d.foreign_commands), static_cast<ull>(d.setpoints),
       static_cast<ull>(d.heartbeats), static_cast<ull>(d.events));
  for (const tau_msg_DriveDiagnostics& drive : d.drives) {
    std::string emcy;
    for (const std::uint16_t code : drive.emcy_history) {
      if (code == 0) continue;
      char buf[16];
      std::snprintf(buf, sizeof buf, " 0x%04x", code);
      emcy += buf;
    }
    append_line(out, "  node %-3u    statusword 0x%04x  faults 0x%08x  EMCY %u:%s",
         static_cast<unsigned>(drive.node_id), static_cast<unsigned>(drive.statusword),
         static_cast<unsigned>(drive.faults), static_cast<unsigned>(drive.emcy_count),
         emcy.empty() ? " none" : emcy.c_str());
  }
}

}  // namespace

void WatchView::add_event(const tau_msg_Event& e) {
  events.push_back(e);
  while (events.size() > kEvents) events.pop_front();
}

std::string render_watch(const WatchView& view) {
  std::string out;
  append_line(out, "tau-cell watch: %s   (Ctrl-C ends)", view.title.c_str());
  out += '\n';
  if (view.state) {
    append_line(out, "state (%.1f s ago)", view.state_age_s);
    out += state_text(*view.state);
    out += '\n';
  } else {
    append_line(out, "state: none yet");
  }
  out += '\n';
  if (view.diagnostics) {
    diagnostics_lines(out, *view.diagnostics, view.diagnostics_age_s);
  } else {
    append_line(out, "diagnostics: none yet");
  }
  out += '\n';
  if (view.events_lost > 0) {
    append_line(out, "events (last %zu; %llu lost):", WatchView::kEvents,
         static_cast<ull>(view.events_lost));
  } else {
    append_line(out, "events (last %zu):", WatchView::kEvents);
  }
  if (view.events.empty()) append_line(out, "  none");
  for (const tau_msg_Event& e : view.events) append_line(out, "  %s", event_text(e).c_str());
  return out;
}

}  // namespace tau::cell
