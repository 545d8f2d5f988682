#include "tau-cell/session.hpp"

#include <algorithm>
#include <csignal>
#include <thread>

#include "tau-cell/request.hpp"

namespace tau::cell {
namespace {

volatile std::sig_atomic_t g_interrupted = 0;

extern "C" void on_signal(int /*signal*/) {
  g_interrupted = 1;
}

/// Milliseconds from now to `until`, at most kHeartbeatMs (0 when it has passed).
int slice_ms(Clock::time_point until) {
  const Clock::time_point now = Clock::now();
  if (until <= now) return 0;
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - now).count();
  return static_cast<int>(std::clamp<long long>(left, 1, kHeartbeatMs));
}

/// A wait that returns a little early must not push the heartbeat a whole slice later.
constexpr std::chrono::milliseconds kBeatSlack{2};

}  // namespace

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND;  // a second Ctrl-C kills as usual
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool interrupted() noexcept {
  return g_interrupted != 0;
}

Clock::time_point deadline_in(std::optional<double> seconds) {
  if (!seconds) return Clock::time_point::max();
  return Clock::now() +
         std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(*seconds));
}

void Session::tick() {
  const Clock::time_point now = Clock::now();
  if (now - last_beat_ >= std::chrono::milliseconds(kHeartbeatMs) - kBeatSlack) {
    cell_.heartbeat();
    last_beat_ = now;
  }
}

template <class T, class Take>
std::optional<T> Session::sliced(Clock::time_point until, Take take) {
  for (;;) {
    tick();
    if (interrupted()) return std::nullopt;
    // Wake up when the next heartbeat is due, or at `until`, whichever comes first; a
    // deadline that has passed still takes what is there.
    const bool last = Clock::now() >= until;
    const int ms = last ? 0 : std::max(1, std::min(slice_ms(until), slice_ms(next_beat())));
    std::optional<T> got = take(ms);
    if (got || last || Clock::now() >= until) return got;
  }
}

bool Session::wait_for_robot(Clock::time_point deadline) {
  for (;;) {
    if (interrupted()) return false;
    const int ms = slice_ms(deadline);
    if (cell_.wait_for_robot(ms)) return true;
    if (ms == 0 || Clock::now() >= deadline) return false;
  }
}

std::uint64_t Session::send(const tau_msg_Command& command) {
  const std::uint64_t seq = cell_.send(command);
  last_beat_ = Clock::now();  // a command counts as being heard from
  if (command.kind != tau_msg_COMMAND_DUMP) unanswered_.insert(seq);
  return seq;
}

void Session::note(const std::optional<tau_msg_CommandReply>& reply) {
  if (!reply || unanswered_.erase(reply->seq) == 0) return;
  if (reply->accepted) last_accepted_ = std::max(last_accepted_, reply->seq);
}

std::optional<tau_msg_CommandReply> Session::reply(std::uint64_t seq, Clock::time_point deadline) {
  auto r =
      sliced<tau_msg_CommandReply>(deadline, [&](int ms) { return cell_.wait_reply(seq, ms); });
  note(r);
  return r;
}

std::optional<tau_msg_CommandReply> Session::any_reply(Clock::time_point until) {
  auto r = sliced<tau_msg_CommandReply>(until, [&](int ms) { return cell_.next_reply(ms); });
  note(r);
  return r;
}

std::optional<tau_msg_RobotState> Session::state(Clock::time_point until) {
  std::optional<tau_msg_RobotState> s =
      sliced<tau_msg_RobotState>(until, [&](int ms) { return cell_.next_state(ms); });
  if (s) last_state_ = s;
  return s;
}

std::optional<tau_msg_Event> Session::event(Clock::time_point until) {
  return sliced<tau_msg_Event>(until, [&](int ms) { return cell_.next_event(ms); });
}

std::optional<tau_msg_Status> Session::status(Clock::time_point until) {
  return sliced<tau_msg_Status>(until, [&](int ms) { return cell_.next_status(ms); });
}

std::optional<tau_msg_Diagnostics> Session::diagnostics(Clock::time_point until) {
  return sliced<tau_msg_Diagnostics>(until, [&](int ms) { return cell_.next_diagnostics(ms); });
}

void Session::sleep_until(Clock::time_point t) {
  for (;;) {
    tick();
    const Clock::time_point now = Clock::now();
    if (interrupted() || now >= t) return;
    std::this_thread::sleep_until(std::min(t, next_beat()));
  }
}

}  // namespace tau::cell
