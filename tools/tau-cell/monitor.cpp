// The commands that only read: state, status, wait, watch, record, events. Their waits heartbeat like
// every wait of tau-cell (harmless when this client moves nothing).
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <iostream>

#include "tau-cell/format.hpp"
#include "tau-cell/progress.hpp"
#include "tau-cell/run.hpp"
#include "tau-cell/view.hpp"
#include "tau/dds/names.hpp"

namespace tau::cell {
namespace {

using std::chrono::milliseconds;

constexpr milliseconds kRedrawPeriod{100};  // watch: ~10 Hz

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

}  // namespace

void print_state(const tau_msg_RobotState& s, bool json) {
  std::cout << (json ? state_json(s) : state_text(s)) << std::endl;
}

int run_state(Context& ctx) {
  for (long i = 0; i < ctx.req.options.count; ++i) {
    const auto s = ctx.session.state(ctx.deadline);
    if (!s) {
      if (interrupted()) return kExitInterrupted;
      std::cerr << "tau-cell: no state sample within the timeout\n";
      return kExitTimeout;
    }
    print_state(*s, ctx.req.options.json);
  }
  return kExitOk;
}

int run_status(Context& ctx) {
  const auto s = ctx.session.status(ctx.deadline);
  if (!s) {
    if (interrupted()) return kExitInterrupted;
    std::cerr << "tau-cell: no status sample within the timeout (a controller older than "
                 "protocol 3 has none)\n";
    return kExitTimeout;
  }
  std::cout << (ctx.req.options.json ? status_json(*s) : status_text(*s)) << std::endl;
  return kExitOk;
}

int run_wait(Context& ctx) {
  // In a shell, after this session's accepted commands: only a sample that shows them counts
  // (one published before the loop took the last of them may still be in MODE).
  const std::uint64_t last = ctx.session.last_accepted();
  bool after = last == 0;
  for (;;) {
    const auto s = ctx.session.state(ctx.deadline);
    if (!s) {
      if (interrupted()) return kExitInterrupted;
      std::cerr << "tau-cell: robot not " << tau::dds::mode_name(ctx.req.wait_for)
                << " within the timeout";
      if (!after) std::cerr << " (no state sample showed command " << last << " taken)";
      std::cerr << "\n";
      return kExitTimeout;
    }
    if (!after) after = comes_after(*s, ctx.session.client_id(), last);
    if (after && s->mode == ctx.req.wait_for) {
      print_state(*s, ctx.req.options.json);
      return kExitOk;
    }
  }
}

int run_watch(Context& ctx) {
  Session& s = ctx.session;
  const Request& r = ctx.req;
  const bool json = r.options.json;
  WatchView view;
  view.title = "robot " + std::to_string(r.options.config.robot_id) + ", domain " +
               std::to_string(r.options.config.domain_id) + ", prefix " +
               r.options.config.topic_prefix + ", client " + std::to_string(s.client_id());
  EventGaps gaps;
  Clock::time_point state_at{}, diagnostics_at{};
  Clock::time_point redraw = Clock::now();
  auto draw = [&] {
    view.state_age_s = seconds_since(state_at);
    view.diagnostics_age_s = seconds_since(diagnostics_at);
    std::cout << kClearScreen << render_watch(view) << std::flush;
  };
  while (!interrupted() && Clock::now() < ctx.deadline) {
    // Block on the state for at most one redraw period; the rest is taken as it is there.
    const Clock::time_point until =
        json ? ctx.deadline : std::max(redraw, Clock::now() + milliseconds(1));
    const auto st = s.state(std::min(ctx.deadline, until));
    if (st) {
      view.state = st;
      state_at = Clock::now();
      if (json) std::cout << state_json(*st) << std::endl;
    }
    while (const auto d = s.diagnostics(Clock::now())) {
      view.diagnostics = d;
      diagnostics_at = Clock::now();
    }
    while (const auto e = s.event(Clock::now())) {
      (void)gaps.see(e->number);
      view.events_lost = gaps.lost_total();
      view.add_event(*e);
    }
    if (!json && Clock::now() >= redraw) {
      draw();
      redraw = Clock::now() + kRedrawPeriod;
    }
  }
  if (!json) {
    draw();
    std::cout << std::endl;
  }
  return kExitOk;
}

namespace {

/// Flushes and closes a recorded file; false (with the reason on stderr) if any write failed.
bool close_recording(std::FILE* f, const std::string& path) {
  const bool write_failed = std::fflush(f) != 0 || std::ferror(f) != 0;
  const int saved = errno;
  if (std::fclose(f) != 0 || write_failed) {
    std::cerr << "tau-cell: writing " << path << ": " << std::strerror(write_failed ? saved : errno)
              << "\n";
    return false;
  }
  return true;
}

}  // namespace

int run_record(Context& ctx, std::FILE* out, const std::string& path, std::FILE* diag,
               const std::string& diag_path) {
  std::fprintf(out, "%s\n", record_header().c_str());
  if (diag != nullptr) std::fprintf(diag, "%s\n", diagnostics_header().c_str());
  unsigned long long rows = 0;
  unsigned long long diag_rows = 0;
  while (!interrupted() && Clock::now() < ctx.deadline) {
    const auto st = ctx.session.state(ctx.deadline);
    if (diag != nullptr) {
      while (const auto d = ctx.session.diagnostics(Clock::now())) {
        std::fprintf(diag, "%s\n", diagnostics_row(*d).c_str());
        ++diag_rows;
      }
    }
    if (!st) continue;
    std::fprintf(out, "%s\n", record_row(*st).c_str());
    ++rows;
  }
  const bool ok = close_recording(out, path);
  const bool diag_ok = diag == nullptr || close_recording(diag, diag_path);
  if (!ok || !diag_ok) return kExitDds;
  std::cout << "record: wrote " << rows << " rows to " << path;
  if (diag != nullptr) std::cout << ", " << diag_rows << " to " << diag_path;
  std::cout << "\n";
  return kExitOk;
}

int run_events(Context& ctx) {
  const bool json = ctx.req.options.json;
  EventGaps gaps;
  const auto show = [&](const tau_msg_Event& e) {
    const EventGaps::Seen seen = gaps.see(e.number);
    if (seen.lost > 0) {
      std::cout << std::flush;
      std::cerr << "tau-cell: " << seen.lost << " event" << (seen.lost == 1 ? "" : "s")
                << " lost before #" << e.number << "\n";
    }
    if (seen.restarted) {
      std::cout << std::flush;
      std::cerr << "tau-cell: event numbers went back to #" << e.number
                << " (the controller restarted?)\n";
    }
    std::cout << (json ? event_json(e) : event_text(e)) << std::endl;
  };
  while (!interrupted() && Clock::now() < ctx.deadline) {
    if (const auto e = ctx.session.event(ctx.deadline)) show(*e);
  }
  // Ctrl-C or the timeout: what has arrived is printed too (a recorder loses nothing it got).
  for (int i = 0; i < 100000; ++i) {
    const auto e = ctx.session.cell().next_event(0);
    if (!e) break;
    show(*e);
  }
  if (gaps.lost_total() > 0) {
    std::cerr << "tau-cell: " << gaps.lost_total() << " events lost in all\n";
  }
  return kExitOk;
}

}  // namespace tau::cell
