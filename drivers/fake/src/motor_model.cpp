#include "tau/fake/motor_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tau::fake {

void validate(const MotorParams& p) {
  auto bad = [](const char* name, double v, const char* rule) {
    throw std::invalid_argument(std::string("motor parameter '") + name +
                                "' = " + std::to_string(v) + ": must be " + rule);
  };
  if (!(p.position_gain_per_s > 0.0) || !std::isfinite(p.position_gain_per_s)) {
    bad("position_gain_per_s", p.position_gain_per_s, "> 0");
  }
  if (!(p.velocity_feedforward >= 0.0 && p.velocity_feedforward <= 1.0)) {
    bad("velocity_feedforward", p.velocity_feedforward, "in 0..1");
  }
  if (!(p.max_velocity_counts_per_s > 0.0) || !std::isfinite(p.max_velocity_counts_per_s)) {
    bad("max_velocity_counts_per_s", p.max_velocity_counts_per_s, "> 0");
  }
  if (!(p.max_acceleration_counts_per_s2 > 0.0) ||
      !std::isfinite(p.max_acceleration_counts_per_s2)) {
    bad("max_acceleration_counts_per_s2", p.max_acceleration_counts_per_s2, "> 0");
  }
  if (p.max_step_ns <= 0 || p.max_step_ns > 10'000'000) {
    bad("max_step_ns", static_cast<double>(p.max_step_ns), "in 1..10000000");
  }
  // Explicit Euler on the position loop is stable only for gain * step < 1.
  if (p.position_gain_per_s * static_cast<double>(p.max_step_ns) * 1e-9 >= 0.5) {
    bad("position_gain_per_s", p.position_gain_per_s,
        "< 0.5 / max_step (lower the gain or the step)");
  }
}

MotorModel::MotorModel(const MotorParams& params, double position_counts) noexcept
    : params_(params), position_(position_counts) {}

void MotorModel::step(double demand, double demand_velocity, std::int64_t dt_ns) noexcept {
  while (dt_ns > 0) {
    const std::int64_t h = std::min(dt_ns, params_.max_step_ns);
    substep(demand, demand_velocity, static_cast<double>(h) * 1e-9);
    dt_ns -= h;
  }
}

void MotorModel::brake(std::int64_t dt_ns) noexcept {
  while (dt_ns > 0 && velocity_ != 0.0) {
    const std::int64_t h = std::min(dt_ns, params_.max_step_ns);
    brake_substep(static_cast<double>(h) * 1e-9);
    dt_ns -= h;
  }
}

void MotorModel::substep(double demand, double demand_velocity, double dt_s) noexcept {
  const double vmax = params_.max_velocity_counts_per_s;
  const double amax = params_.max_acceleration_counts_per_s2;
  double v_cmd = params_.velocity_feedforward * demand_velocity +
                 params_.position_gain_per_s * (demand - position_);
  v_cmd = std::clamp(v_cmd, -vmax, vmax);
  const double dv = std::clamp(v_cmd - velocity_, -amax * dt_s, amax * dt_s);
  const double v_new = velocity_ + dv;
  position_ += 0.5 * (velocity_ + v_new) * dt_s;  // trapezoid: exact for constant acceleration
  velocity_ = v_new;
}

void MotorModel::brake_substep(double dt_s) noexcept {
  const double dv_max = params_.max_acceleration_counts_per_s2 * dt_s;
  double v_new = 0.0;
  double t = dt_s;
  if (std::abs(velocity_) > dv_max) {
    v_new = velocity_ - std::copysign(dv_max, velocity_);
  } else {
    t = std::abs(velocity_) / params_.max_acceleration_counts_per_s2;  // stops inside the step
  }
  position_ += 0.5 * (velocity_ + v_new) * t;
  velocity_ = v_new;
}

}  // namespace tau::fake
