#include "tau/loop/stream_follower.hpp"

#include <cmath>

namespace tau::loop {

void StreamFollower::begin() noexcept {
  points_buffer_.clear();
  points_ = 0;
  ending_ = false;
}

const char* StreamFollower::check(const Setpoint& sp, const Vec3& p, const ControllerConfig& c,
                                  const Arm& arm, const Vec3& tcp_now) noexcept {
  if (!p.allFinite() || !std::isfinite(sp.t_s)) return "stream ended: a setpoint is not finite";
  if (!arm.reachable(p)) return "stream ended: a setpoint is outside the workspace or unreachable";
  if (points_ == 0) {
    if ((p - tcp_now).norm() > c.stream_start_tolerance_m) {
      return "stream ended: the first setpoint is not at the TCP";
    }
    return nullptr;
  }
  const double dt = sp.t_s - last_t_;
  if (!(dt > 0.0)) return "stream ended: setpoint times must increase";
  const Vec3 v = (p - last_p_) / dt;
  const Vec3 previous_v = last_v_;
  last_v_ = v;
  if (v.norm() > c.max_limits.max_speed_m_s) {
    return "stream ended: a setpoint is faster than the path speed limit";
  }
  if (points_ > 1 && (v - previous_v).norm() / dt > c.stream_max_accel_m_s2) {
    return "stream ended: a setpoint exceeds the stream acceleration limit";
  }
  return nullptr;
}

const char* StreamFollower::accept(const Setpoint& sp, const ControllerConfig& c, const Arm& arm,
                                   const Vec3& tcp_now, double clock_s) noexcept {
  const Vec3 p(sp.target_m[0], sp.target_m[1], sp.target_m[2]);
  if (const char* why = check(sp, p, c, arm, tcp_now)) return why;
  using Push = motion::StreamInterpolator::PushStatus;
  const Push st = points_buffer_.push(sp.t_s, p);
  if (st == Push::kFull) return "stream ended: more setpoints than it buffers";
  if (st != Push::kOk) return "stream ended: setpoint refused";
  if (points_ == 0) (void)points_buffer_.start(clock_s, c.stream_delay_s);
  if (points_ < 1000000) ++points_;
  last_t_ = sp.t_s;
  last_p_ = p;
  return nullptr;
}

}  // namespace tau::loop
