// The controller's motion: what produces the setpoint each cycle (the path, jog and brake, the
// stream), how it stops, and the joint setpoint's checks.
#include <cstdint>

#include "tau/loop/controller.hpp"

namespace tau::loop {

Vec3 Controller::goal_tcp_of(const Move& move) const noexcept {
  return move.joint_space ? arm_.tcp_of(move.goal) : move.goal;
}

void Controller::start_move(const Move& move) noexcept {
  motion_.move = move;
  motion_.path.start(move.joint_space ? pose_.theta : pose_.tcp, move);
  motion_.source = Source::kPath;
  motion_.after_stop.category = kNoStop;
  set_mode(Mode::kMoving);
}

// Every queued move that will not run gets its MOVE_CANCELLED (at most kQueueCapacity events:
// the event ring has room, see the middleware's in-flight limit).
void Controller::drop_queue(std::uint32_t code, const char* why) noexcept {
  queue_.drain(
      [&](const Move& m) { event(EventKind::kMoveCancelled, m.client_id, m.seq, code, why); });
}

void Controller::stop_motion(bool keep_queue) noexcept {
  if (!keep_queue) {
    drop_queue(0, "dropped from the queue by a stop");
    motion_.after_stop.queue_goes_on = false;
  }
  if (mode_ == Mode::kStopping) return;  // already on the way to rest
  switch (motion_.source) {
    case Source::kNone:
      return;
    case Source::kPath: {
      // Path time runs at the override factor k: a real deceleration a is a/k² in path time.
      const double k = override_.factor();
      override_.freeze();
      if (override_.paused()) {  // paused: at rest already, where it stands
        finish_path(false);
        return;
      }
      const double scale = motion_.move.joint_space
                               ? config_.joint_accel_rad_s2 / config_.default_limits.max_accel_m_s2
                               : 1.0;
      motion_.path.stop(scale * config_.stop_decel_m_s2 / (k * k),
                        scale * config_.stop_jerk_m_s3 / (k * k * k));
      set_mode(Mode::kStopping);
      return;
    }
    case Source::kJog:
    case Source::kBrake:
      brake(motion_.ramp.velocity());
      return;
    case Source::kStream:
      brake((pose_.tcp - pose_.tcp_prev) / clock_.motion_dt_s());
      return;
  }
}

void Controller::brake(const Vec3& velocity) noexcept {
  motion_.ramp.brake(pose_.tcp, velocity, config_.max_limits.max_speed_m_s,
                     config_.stop_decel_m_s2);
  motion_.source = Source::kBrake;
  set_mode(Mode::kStopping);
}

void Controller::finish_path(bool reached) noexcept {
  const Move done = motion_.move;
  if (reached) {
    event(EventKind::kMoveDone, done.client_id, done.seq, 0, "");
  } else {
    event(EventKind::kMoveCancelled, done.client_id, done.seq, 0, "stopped before its goal");
  }
  const bool go_on = reached || motion_.after_stop.queue_goes_on;
  motion_.after_stop.queue_goes_on = false;
  override_.release();
  Move next;
  if (go_on && !motion_.after_stop.disable && queue_.pop(next)) {
    start_move(next);
    return;
  }
  drop_queue(0, "dropped from the queue: the move before it did not reach its goal");
  enter_holding();
}

bool Controller::apply_theta(const Vec3& theta, const Vec3& tcp) noexcept {
  const double max_step = config_.max_joint_speed_rad_s * clock_.motion_dt_s() * 1.5;
  if ((theta - pose_.theta).cwiseAbs().maxCoeff() > max_step) {
    enter_fault(kFaultJointStep, "joint setpoint step above the joint speed limit");
    return false;
  }
  pose_.theta = theta;
  pose_.tcp_prev = pose_.tcp;
  pose_.tcp = tcp;
  return true;
}

// The workspace is checked where the TCP targets come from (a move's whole path when it is
// planned, each streamed point on arrival, a jog's stopping point every cycle), not again here.
bool Controller::apply_tcp(const Vec3& tcp) noexcept {
  Vec3 theta;
  if (!arm_.joints_for(tcp, theta)) {
    enter_fault(kFaultIkFailed, "no joint solution on the path");
    return false;
  }
  return apply_theta(theta, tcp);
}

void Controller::step_motion() noexcept {
  switch (motion_.source) {
    case Source::kPath:
      step_path(clock_.motion_dt_s());
      break;
    case Source::kJog:
    case Source::kBrake:
      step_ramp(clock_.motion_dt_s());
      break;
    case Source::kStream:
      step_stream();
      break;
    case Source::kNone:
      enter_holding();
      break;
  }
}

void Controller::step_path(double dt) noexcept {
  const Vec3 p = motion_.path.advance(override_.step(dt));
  const bool ok = motion_.move.joint_space ? apply_theta(p, arm_.tcp_of(p)) : apply_tcp(p);
  if (!ok) return;
  if (motion_.path.finished()) finish_path(mode_ == Mode::kMoving);
}

void Controller::step_ramp(double dt) noexcept {
  if (!apply_tcp(motion_.ramp.step(dt, clock_.now_ns(), override_.factor(), arm_))) return;
  if (!motion_.ramp.done()) return;
  if (motion_.source == Source::kBrake && motion_.move.seq != 0 && mode_ == Mode::kStopping &&
      motion_.move.client_id != 0) {
    event(EventKind::kMoveCancelled, motion_.move.client_id, motion_.move.seq, 0, "stopped");
  }
  enter_holding();
}

void Controller::take_setpoints() noexcept {
  Setpoint sp;
  while (io_.setpoints.try_pop(sp)) {
    if (mode_ != Mode::kStreaming || sp.client_id != motion_.move.client_id ||
        motion_.source != Source::kStream || motion_.stream.ending()) {
      continue;  // not of the running stream: dropped
    }
    if (const char* why = motion_.stream.accept(sp, config_, arm_, pose_.tcp, clock_.motion_s())) {
      stop_for(StopCause::kStaleStream, EventKind::kStreamEnded, why);
    }
  }
}

void Controller::step_stream() noexcept {
  if (motion_.stream.points() == 0) {  // waiting for the first point: hold
    if (motion_.stream.ending()) {
      event(EventKind::kStreamEnded, motion_.move.client_id, motion_.move.seq, 0,
            "stream ended before any setpoint");
      enter_holding();
    }
    pose_.tcp_prev = pose_.tcp;
    return;
  }
  Vec3 p;
  using Sample = motion::StreamInterpolator::SampleStatus;
  // A stream plays in the cell's time, on the motion clock: after a late cycle it catches up by
  // at most max_catch_up_periods; a longer stall plays the rest later (the ring holds it, or
  // the stream ends "more setpoints than it buffers"). The velocity estimates below divide by
  // the motion clock's advance.
  const Sample st = motion_.stream.sample(clock_.motion_s(), p);
  if (st == Sample::kStarved) {
    const Vec3 v = (pose_.tcp - pose_.tcp_prev) / clock_.motion_dt_s();
    if (motion_.stream.ending() && v.norm() <= config_.stop_decel_m_s2 * config_.period_s) {
      event(EventKind::kStreamEnded, motion_.move.client_id, motion_.move.seq, 0,
            "stream ended at its last setpoint");
      enter_holding();
      return;
    }
    // Ending on the cell's STREAM_STOP is its stop ([stops] stop); starving is a stale
    // stream's. Either brakes from the stream's last velocity (stop_motion), never category 0.
    stop_for(motion_.stream.ending() ? StopCause::kStop : StopCause::kStaleStream,
             EventKind::kStreamEnded,
             motion_.stream.ending() ? "stream ended moving: braking from its last setpoint"
                                     : "stream starved: no setpoint within the stream delay, braking");
    step_ramp(clock_.motion_dt_s());
    return;
  }
  if (st != Sample::kOk) {  // before the first point's play time: hold
    pose_.tcp_prev = pose_.tcp;
    return;
  }
  (void)apply_tcp(p);
}

}  // namespace tau::loop
