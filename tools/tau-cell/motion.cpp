// The commands that send commands: one command and its reply (then --wait), jog, stream.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "tau-cell/format.hpp"
#include "tau-cell/progress.hpp"
#include "tau-cell/run.hpp"
#include "tau/dds/names.hpp"

namespace tau::cell {
namespace {

using std::chrono::milliseconds;

/// How long after reaching rest a --wait still waits for the move's MOVE_DONE or
/// MOVE_CANCELLED event (state and events are different topics: either may come first).
constexpr milliseconds kOutcomeGrace{1000};
/// The controller's default [motion] stream_delay_s: a longer step between points starves.
constexpr double kStreamDelayDefaultS = 0.02;
/// How often the stream checks events and state between its points.
constexpr milliseconds kStreamPollPeriod{20};

bool is_move(std::int32_t kind) {
  return kind == tau_msg_COMMAND_MOVE_TO || kind == tau_msg_COMMAND_MOVE_JOINTS;
}

std::string text_of(const char* bounded_text, std::size_t size) {
  return {bounded_text, strnlen(bounded_text, size)};
}

void print_reply(const std::string& what, std::uint64_t seq, std::uint32_t client,
                 const tau_msg_CommandReply& r, bool json, bool show_seq) {
  if (json) {
    std::printf(
        "{\"command\":\"%s\",\"seq\":%llu,\"client_id\":%u,\"accepted\":%s,"
        "\"busy\":%s,\"reason\":\"%s\"}\n",
        what.c_str(), static_cast<unsigned long long>(seq), static_cast<unsigned>(client),
        r.accepted ? "true" : "false", r.busy ? "true" : "false",
        json_escape(text_of(r.reason, sizeof r.reason)).c_str());
  } else if (r.accepted) {
    if (show_seq) {
      std::printf("%s: accepted (seq %llu, client %u)\n", what.c_str(),
                  static_cast<unsigned long long>(seq), static_cast<unsigned>(client));
    } else {
      std::printf("%s: accepted\n", what.c_str());
    }
  }
  std::fflush(stdout);
  if (!r.accepted) {
    const std::string reason = text_of(r.reason, sizeof r.reason);
    if (r.busy) {
      std::cerr << "tau-cell: " << what << ": busy: " << reason << "\n";
    } else {
      std::cerr << "tau-cell: " << what << " rejected: " << reason << "\n";
    }
  }
}

/// Ctrl-C while a motion may run: if it is this client's (`ours`, or the latest state says
/// so), a STOP, so the robot does not wait for the link timeout.
int interrupted_exit(Session& s, bool ours) {
  const auto& st = s.last_state();
  if (ours || (st && st->motion_owner == s.client_id())) {
    tau_msg_Command stop{};
    stop.kind = tau_msg_COMMAND_STOP;
    const std::uint64_t seq = s.send(stop);
    // Not a sliced wait: those end at once after Ctrl-C.
    const auto reply = s.cell().wait_reply(seq, 1000);
    std::cerr << "tau-cell: interrupted: STOP sent"
              << (reply ? (reply->accepted ? " and accepted" : " but rejected") : ", no reply")
              << "\n";
  } else {
    std::cerr << "tau-cell: interrupted\n";
  }
  return kExitInterrupted;
}

/// Sends `c` and waits for its reply. Returns the exit status when it was not accepted (or
/// no reply came); nullopt when accepted, with its seq in `seq`.
std::optional<int> exchange(Context& ctx, const tau_msg_Command& c, const std::string& what,
                            std::uint64_t& seq, bool show_seq) {
  Session& s = ctx.session;
  seq = s.send(c);
  const auto reply = s.reply(seq, ctx.deadline);
  if (!reply) {
    if (interrupted()) return interrupted_exit(s, false);
    std::cerr << "tau-cell: no reply to '" << what << "' within the timeout\n";
    return kExitTimeout;
  }
  print_reply(what, seq, s.client_id(), *reply, ctx.req.options.json, show_seq);
  if (!reply->accepted) return kExitRejected;
  return std::nullopt;
}

int faulted(const tau_msg_RobotState& st, bool json) {
  print_state(st, json);
  std::cerr << "tau-cell: robot faulted: " << text_of(st.fault_text, sizeof st.fault_text) << "\n";
  return kExitFault;
}

Clock::duration stall_time(const Context& ctx) {
  return std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(run_time_s(ctx.req).value_or(kDefaultTimeoutS)));
}

/// After the accepted command `seq` of `kind`: waits until the robot is at rest in `at_rest`
/// (STOP: disabled is at rest too), and for a move until its MOVE_DONE / MOVE_CANCELLED, for
/// as long as the robot makes progress (Progress; --timeout is the stall time).
int wait_at_rest(Context& ctx, std::uint64_t seq, std::int32_t kind, std::int32_t at_rest,
                 bool motion_ours) {
  Session& s = ctx.session;
  const bool json = ctx.req.options.json;
  const bool move = is_move(kind);
  bool done = false;
  std::optional<std::string> cancelled;
  std::optional<tau_msg_RobotState> rest;
  Clock::time_point rest_at{};
  bool after = false;  // a state sample after the command has been seen
  Progress progress(ctx.req.command, seq, stall_time(ctx), Clock::now());
  for (;;) {
    if (interrupted()) return interrupted_exit(s, motion_ours);
    while (const auto e = s.event(Clock::now())) {
      if (e->client_id != s.client_id() || e->seq != seq) continue;
      if (e->kind == tau_msg_EVENT_MOVE_DONE) done = true;
      if (e->kind == tau_msg_EVENT_MOVE_CANCELLED || e->kind == tau_msg_EVENT_LINK_LOST) {
        cancelled =
            std::string(tau::dds::event_name(e->kind)) + ": " + text_of(e->text, sizeof e->text);
      }
    }
    const auto st = s.state(Clock::now() + milliseconds(kHeartbeatMs));
    // Samples come in order: once one shows the command, every later one is after it too.
    if (st && comes_after(*st, s.client_id(), seq)) after = true;
    if (st && after) progress.see(*st, Clock::now());
    if (st && after) {
      if (st->mode == tau_msg_MODE_FAULT && kind != tau_msg_COMMAND_FAULT_RESET) {
        return faulted(*st, json);
      }
      const bool at = st->mode == at_rest ||
                      (kind == tau_msg_COMMAND_STOP && st->mode == tau_msg_MODE_DISABLED);
      if (!at) {
        rest.reset();
      } else if (!rest) {
        rest = st;
        rest_at = Clock::now();
      }
    }
    if (rest && (!move || done || cancelled || Clock::now() - rest_at >= kOutcomeGrace)) break;
    if (progress.stalled(Clock::now()) && !rest) {
      if (interrupted()) continue;
      std::cerr << "tau-cell: robot not " << tau::dds::mode_name(at_rest) << ": "
                << progress.what_stopped(tau::dds::mode_name(at_rest), Clock::now()) << "\n";
      return kExitTimeout;
    }
  }
  print_state(*rest, json);
  if (cancelled) {
    std::cerr << "tau-cell: move " << seq << " did not reach its goal: " << *cancelled << "\n";
    return kExitRejected;
  }
  return kExitOk;
}

}  // namespace

/// --repeat N: N copies of the command back to back, then every reply collected. Each copy has
/// its own seq; a reply is matched to it by seq, so one answered twice or not at all shows.
int run_repeated(Context& ctx) {
  Session& s = ctx.session;
  const Request& r = ctx.req;
  const auto n = static_cast<std::size_t>(r.options.repeat);
  std::vector<std::uint64_t> seqs;
  seqs.reserve(n);
  const Clock::time_point t0 = Clock::now();
  for (std::size_t i = 0; i < n && !interrupted(); ++i) seqs.push_back(s.send(r.command));
  const double send_s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::sort(seqs.begin(), seqs.end());
  std::vector<bool> answered(seqs.size(), false);
  std::size_t accepted = 0, busy = 0, rejected = 0, duplicates = 0, left = seqs.size();
  std::uint64_t last_accepted = 0;  // the seq whose end says every accepted move ended
  std::string first_reason;
  while (left > 0) {
    const auto reply = s.any_reply(ctx.deadline);
    if (!reply) break;
    const auto it = std::lower_bound(seqs.begin(), seqs.end(), reply->seq);
    if (it == seqs.end() || *it != reply->seq) continue;  // an earlier command's
    const auto i = static_cast<std::size_t>(it - seqs.begin());
    if (answered[i]) {
      ++duplicates;
      continue;
    }
    answered[i] = true;
    --left;
    if (reply->accepted) {
      ++accepted;
      last_accepted = std::max(last_accepted, reply->seq);
    } else {
      ++(reply->busy ? busy : rejected);
      if (first_reason.empty()) first_reason = text_of(reply->reason, sizeof reply->reason);
    }
  }
  const double all_s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (r.options.json) {
    std::printf(
        "{\"command\":\"%s\",\"sent\":%zu,\"accepted\":%zu,\"busy\":%zu,\"rejected\":%zu,"
        "\"unanswered\":%zu,\"answered_twice\":%zu,\"send_s\":%.3f,\"all_s\":%.3f,"
        "\"first_reason\":\"%s\",\"client_id\":%u,\"last_accepted_seq\":%llu}\n",
        r.cmd.c_str(), seqs.size(), accepted, busy, rejected, left, duplicates, send_s, all_s,
        json_escape(first_reason).c_str(), s.client_id(),
        static_cast<unsigned long long>(last_accepted));
  } else {
    std::printf(
        "%s x %zu: %zu accepted, %zu busy, %zu rejected, %zu unanswered (sent in %.3f s, "
        "answered in %.3f s)%s%s\n",
        r.cmd.c_str(), seqs.size(), accepted, busy, rejected, left, send_s, all_s,
        first_reason.empty() ? "" : "; first refusal: ", first_reason.c_str());
  }
  std::fflush(stdout);
  if (duplicates > 0) std::cerr << "tau-cell: " << duplicates << " commands answered twice\n";
  if (interrupted()) return kExitInterrupted;
  if (left > 0) {
    std::cerr << "tau-cell: " << left << " of " << seqs.size()
              << " commands without a reply within the timeout\n";
    return kExitTimeout;
  }
  return duplicates > 0 ? kExitDds : kExitOk;
}

int run_command(Context& ctx) {
  const Request& r = ctx.req;
  if (r.command.kind == tau_msg_COMMAND_FAULT_RESET) {
    // Answered once the outcome is known (up to ~1 s on the robot): give it the time.
    ctx.deadline = std::max(ctx.deadline, deadline_in(kResetReplyMinS));
  }
  if (r.options.repeat > 1) return run_repeated(ctx);
  std::uint64_t seq = 0;
  if (const auto exit = exchange(ctx, r.command, r.cmd, seq, is_move(r.command.kind))) {
    return *exit;
  }
  if (!r.options.wait || !r.at_rest) return kExitOk;
  return wait_at_rest(ctx, seq, r.command.kind, *r.at_rest, is_move(r.command.kind));
}

int run_dump(Context& ctx) {
  Session& s = ctx.session;
  const Request& r = ctx.req;
  std::uint64_t seq = 0;
  if (const auto exit = exchange(ctx, r.command, r.cmd, seq, false)) return *exit;
  // The controller writes the file, then names it in an EVENT_RECORDING with our seq.
  while (Clock::now() < ctx.deadline) {
    if (interrupted()) return interrupted_exit(s, false);
    const auto e = s.event(ctx.deadline);
    if (!e || e->kind != tau_msg_EVENT_RECORDING || e->client_id != s.client_id() ||
        e->seq != seq) {
      continue;
    }
    const std::string text = text_of(e->text, sizeof e->text);
    const bool written = text.rfind("not written", 0) != 0;
    if (r.options.json) {
      std::printf("{\"command\":\"dump\",\"seq\":%llu,\"written\":%s,\"%s\":\"%s\"}\n",
                  static_cast<unsigned long long>(seq), written ? "true" : "false",
                  written ? "file" : "reason", json_escape(text).c_str());
    } else if (written) {
      std::printf("dump: %s (on the controller's host)\n", text.c_str());
    }
    std::fflush(stdout);
    if (!written) {
      std::cerr << "tau-cell: dump: " << text << "\n";
      return kExitDds;
    }
    return kExitOk;
  }
  std::cerr << "tau-cell: dump: accepted, but no recording was announced within the timeout\n";
  return kExitTimeout;
}

int run_jog(Context& ctx) {
  Session& s = ctx.session;
  const Request& r = ctx.req;
  std::uint64_t seq = 0;
  if (const auto exit = exchange(ctx, r.command, r.cmd, seq, true)) return *exit;
  const Clock::time_point end = deadline_in(r.options.jog_for_s);
  std::size_t outstanding = 0;
  std::size_t repeats = 0;
  bool told_busy = false;
  std::optional<tau_msg_CommandReply> refused;
  auto take = [&](const tau_msg_CommandReply& reply) {
    if (outstanding > 0) --outstanding;
    if (reply.accepted) return;
    if (reply.busy) {  // a missed repeat: the next one (50 ms later) still comes in time
      if (!told_busy) {
        std::cerr << "tau-cell: jog: busy: " << text_of(reply.reason, sizeof reply.reason)
                  << " (repeating)\n";
      }
      told_busy = true;
      return;
    }
    refused = reply;
  };
  // Repeat the JOG every 50 ms for --for seconds: each carries a 0.2 s timeout, so the robot
  // stops by itself once the repeats stop, whatever ends them.
  Clock::time_point next = Clock::now() + milliseconds(kJogRepeatMs);
  while (!refused && next < end) {
    while (!interrupted() && Clock::now() < next) {
      if (const auto reply = s.any_reply(next)) take(*reply);
    }
    if (interrupted()) return interrupted_exit(s, true);
    if (refused) break;
    seq = s.send(r.command);
    ++outstanding;
    ++repeats;
    next = std::max(next + milliseconds(kJogRepeatMs), Clock::now());
  }
  ctx.deadline = deadline_in(run_time_s(r));
  while (!refused && outstanding > 0) {
    const auto reply = s.any_reply(ctx.deadline);
    if (!reply) {
      if (interrupted()) return interrupted_exit(s, true);
      std::cerr << "tau-cell: no reply to " << outstanding << " jog commands within the timeout\n";
      return kExitTimeout;
    }
    take(*reply);
  }
  if (refused) {
    std::cerr << "tau-cell: jog rejected: " << text_of(refused->reason, sizeof refused->reason)
              << "\n";
    // Rejected on the way: a fault says more than the reason.
    const auto st = s.state(Clock::now() + milliseconds(200));
    if (st && st->mode == tau_msg_MODE_FAULT) return faulted(*st, r.options.json);
    return kExitRejected;
  }
  if (!r.options.json) std::printf("jog: %zu repeats sent\n", repeats);
  if (!r.options.wait) return kExitOk;
  return wait_at_rest(ctx, seq, tau_msg_COMMAND_JOG, tau_msg_MODE_HOLDING, true);
}

namespace {

/// Before a stream: with --from-here shifts the path to the TCP command `here`, else warns
/// when it does not start there; warns about a step longer than the stream delay.
void prepare_stream(const Request& r, std::vector<StreamPoint>& points,
                    const tau_msg_RobotState& here) {
  if (r.options.from_here) {
    shift_to_start(points, here.tcp_command_m);
  } else if (const double d = distance(points.front().p, here.tcp_command_m); d > 1e-3) {
    std::fprintf(stderr,
                 "tau-cell: warning: the first point (%s:%d) is %.1f mm from the TCP command "
                 "(%.6f, %.6f, %.6f) m; the controller ends a stream that does not start at "
                 "the TCP (--from-here shifts the path there)\n",
                 r.file.c_str(), points.front().line, d * 1e3, here.tcp_command_m[0],
                 here.tcp_command_m[1], here.tcp_command_m[2]);
  }
  // (1 µs of slack: times written with a few decimals, 0.16 - 0.14 is 0.020000000000000018.)
  if (const StreamGap g = stream_max_gap(points); g.gap_s > kStreamDelayDefaultS + 1e-6) {
    std::fprintf(stderr,
                 "tau-cell: warning: %s:%d comes %.3f s after the point before it; the "
                 "controller plays each point its stream delay (default %.3f s) after it "
                 "arrives, so a longer step starves the stream (50..250 points a second)\n",
                 r.file.c_str(), points[g.after].line, g.gap_s, kStreamDelayDefaultS);
  }
}

/// This client's running stream: the seq of its STREAM_START and why it ended
/// (EVENT_STREAM_ENDED of this stream), once that came.
struct StreamRun {
  Session& session;
  std::uint64_t start_seq = 0;
  bool json = false;
  std::optional<tau_msg_Event> ended;

  /// Takes the waiting events and the latest state: the exit status when the robot faulted.
  std::optional<int> poll() {
    while (const auto e = session.event(Clock::now())) {
      if (e->kind == tau_msg_EVENT_STREAM_ENDED && e->client_id == session.client_id() &&
          e->seq == start_seq && !ended) {
        ended = e;
      }
    }
    const auto st = session.state(Clock::now());
    if (st && st->mode == tau_msg_MODE_FAULT) return faulted(*st, json);
    return std::nullopt;
  }
};

/// How the points went out: how many, and how late the latest one was after its time [s].
struct StreamSent {
  std::size_t points = 0;
  double late_s = 0.0;
};

/// The points at their times, relative to the first, until the last or the stream's end. How
/// late this cell sent a point (after its time) is its own share of a starved stream: the
/// controller plays each point its stream delay after its time, so a point sent later than
/// that is missing when it is due. The exit status on Ctrl-C or a fault, else nullopt.
std::optional<int> send_points(StreamRun& run, const std::vector<StreamPoint>& points,
                               StreamSent& sent) {
  Session& s = run.session;
  const Clock::time_point t0 = Clock::now();
  Clock::time_point polled = t0;
  Clock::duration latest{};
  for (const StreamPoint& pt : points) {
    const Clock::time_point due =
        t0 + std::chrono::duration_cast<Clock::duration>(
                 std::chrono::duration<double>(pt.t_s - points.front().t_s));
    s.sleep_until(due);
    // Before the poll: the point this cell was too late to send counts (it is the one the
    // controller missed, and its end of the stream may be what the poll finds).
    latest = std::max(latest, Clock::now() - due);
    if (interrupted()) return interrupted_exit(s, true);
    if (Clock::now() - polled >= kStreamPollPeriod) {
      polled = Clock::now();
      if (const auto exit = run.poll()) return *exit;
      if (run.ended) break;
    }
    s.cell().send_setpoint(pt.t_s, pt.p);
    ++sent.points;
  }
  sent.late_s = std::chrono::duration<double>(latest).count();
  const double took_s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (run.json) {
    std::printf("{\"stream_points\":%zu,\"sent\":%zu,\"seconds\":%.3f,\"latest_s\":%.3f}\n",
                points.size(), sent.points, took_s, sent.late_s);
  } else {
    std::printf("stream: %zu of %zu points sent over %.3f s, the latest %.3f s after its time\n",
                sent.points, points.size(), took_s, sent.late_s);
  }
  std::fflush(stdout);
  return std::nullopt;
}

/// The end: STREAM_STOP unless the stream has ended already (then, or when the controller
/// says no stream of this client runs, `ended_early`). `last_seq`: the last command's seq.
std::optional<int> stop_stream(Context& ctx, const StreamRun& run, std::uint64_t& last_seq,
                               bool& ended_early) {
  last_seq = run.start_seq;
  if (run.ended) {
    ended_early = true;
    return std::nullopt;
  }
  tau_msg_Command stop{};
  stop.kind = tau_msg_COMMAND_STREAM_STOP;
  std::uint64_t stop_seq = 0;
  if (const auto exit = exchange(ctx, stop, "stream_stop", stop_seq, false)) {
    if (*exit != kExitRejected) return *exit;
    ended_early = true;  // "no stream of this client is running": it ended before
  }
  last_seq = stop_seq;
  return std::nullopt;
}

/// Waits until the robot holds after the stream (and its end event came, or the outcome grace
/// passed), for as long as it makes progress. The exit status when it does not, else nullopt
/// with the holding state in `rest`.
std::optional<int> wait_holding(Context& ctx, StreamRun& run, std::uint64_t last_seq,
                                std::optional<tau_msg_RobotState>& rest) {
  Session& s = run.session;
  Clock::time_point rest_at{};
  bool after = false;
  tau_msg_Command stop_command{};
  stop_command.kind = tau_msg_COMMAND_STREAM_STOP;
  Progress progress(stop_command, last_seq, stall_time(ctx), Clock::now());
  std::uint64_t seen_cycle = 0;
  for (;;) {
    if (interrupted()) return interrupted_exit(s, true);
    if (const auto exit = run.poll()) return *exit;
    const auto& st = s.last_state();
    // As in wait_at_rest: a sample of the stream, or one after the last command, starts "after".
    if (st && (comes_after(*st, s.client_id(), last_seq) || st->active_seq == run.start_seq ||
               st->mode == tau_msg_MODE_STREAMING)) {
      after = true;
    }
    if (st && after && st->cycle != seen_cycle) {
      seen_cycle = st->cycle;
      progress.see(*st, Clock::now());
    }
    if (st && after && st->mode == tau_msg_MODE_HOLDING) {
      if (!rest) rest_at = Clock::now();
      rest = st;
    } else {
      rest.reset();
    }
    if (rest && (run.ended || Clock::now() - rest_at >= kOutcomeGrace)) return std::nullopt;
    if (!rest && progress.stalled(Clock::now())) {
      std::cerr << "tau-cell: robot not holding after the stream: "
                << progress.what_stopped("holding", Clock::now()) << "\n";
      return kExitTimeout;
    }
    s.sleep_until(Clock::now() + milliseconds(10));
  }
}

/// Prints why the stream ended and the state at rest; an early end fails (with the cell's
/// lateness when the controller starved or overflowed).
int report_stream_end(const StreamRun& run, const tau_msg_RobotState& rest, bool ended_early,
                      double late_s) {
  const auto& ended = run.ended;
  const std::string why = ended ? text_of(ended->text, sizeof ended->text) : "(no stream event)";
  if (run.json) {
    if (ended) std::printf("%s\n", event_json(*ended).c_str());
  } else {
    std::printf("stream: %s\n", why.c_str());
  }
  print_state(rest, run.json);
  if (!ended_early) return kExitOk;
  std::cerr << "tau-cell: the stream ended before its last point: " << why << "\n";
  // Both follow from a cell later than the stream delay: the point is missing when it is
  // due, or the late points arrive at once on top of the ones buffered for the delay.
  if (why.find("starved") != std::string::npos || why.find("buffers") != std::string::npos) {
    std::fprintf(stderr,
                 "tau-cell: this cell sent its latest point %.3f s after its time; the "
                 "controller plays each point its [motion] stream_delay_s after its time: "
                 "a point later than that is missing when it is due, and the late points "
                 "then come at once\n",
                 late_s);
  }
  return kExitRejected;
}

}  // namespace

int run_stream(Context& ctx, std::vector<StreamPoint> points) {
  Session& s = ctx.session;
  const Request& r = ctx.req;
  const auto here = s.state(ctx.deadline);
  if (!here) {
    if (interrupted()) return interrupted_exit(s, false);
    std::cerr << "tau-cell: no state sample within the timeout\n";
    return kExitTimeout;
  }
  prepare_stream(r, points, *here);
  tau_msg_Command start{};
  start.kind = tau_msg_COMMAND_STREAM_START;
  StreamRun run{s, 0, r.options.json, std::nullopt};
  if (const auto exit = exchange(ctx, start, "stream", run.start_seq, true)) return *exit;

  StreamSent sent;
  if (const auto exit = send_points(run, points, sent)) return *exit;
  ctx.deadline = deadline_in(run_time_s(r));
  std::uint64_t last_seq = 0;
  bool ended_early = false;
  if (const auto exit = stop_stream(ctx, run, last_seq, ended_early)) return *exit;
  std::optional<tau_msg_RobotState> rest;
  if (const auto exit = wait_holding(ctx, run, last_seq, rest)) return *exit;
  return report_stream_end(run, *rest, ended_early, sent.late_s);
}

}  // namespace tau::cell
