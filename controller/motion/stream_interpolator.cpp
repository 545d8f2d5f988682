#include "tau/motion/stream_interpolator.hpp"

#include <algorithm>
#include <cmath>

namespace tau::motion {

StreamInterpolator::StreamInterpolator(int capacity)
    : capacity_(std::clamp(capacity, 2, kMaxCapacity)),
      t_(static_cast<std::size_t>(capacity_), 0.0),
      p_(static_cast<std::size_t>(capacity_), Vec3::Zero()) {}

bool StreamInterpolator::set_config(const StreamConfig& c) noexcept {
  const bool ok = std::isfinite(c.max_rate_deviation) && c.max_rate_deviation >= 0.0 &&
                  c.max_rate_deviation <= 0.1 && std::isfinite(c.gain_per_s) &&
                  c.gain_per_s >= 0.0 && std::isfinite(c.filter_time_s) && c.filter_time_s > 0.0 &&
                  std::isfinite(c.max_rate_change_per_s) && c.max_rate_change_per_s > 0.0;
  if (!ok) return false;
  config_ = c;
  rate_ = std::clamp(rate_, 1.0 - c.max_rate_deviation, 1.0 + c.max_rate_deviation);
  return true;
}

StreamInterpolator::PushStatus StreamInterpolator::push(double t_s, const Vec3& p_m) noexcept {
  if (!std::isfinite(t_s) || !p_m.allFinite()) return PushStatus::kNonFinite;
  if (count_ > 0 && !(t_s > newest_t())) return PushStatus::kNotIncreasing;
  if (count_ >= capacity_) return PushStatus::kFull;
  const int s = slot(count_);
  t_[s] = t_s;
  p_[s] = p_m;
  ++count_;
  arrived_ = true;
  return PushStatus::kOk;
}

bool StreamInterpolator::start(double now_s, double delay_s) noexcept {
  if (count_ == 0 || !std::isfinite(now_s) || !std::isfinite(delay_s) || delay_s < 0.0) {
    return false;
  }
  started_ = true;
  arrived_ = false;
  delay_ = delay_s;
  tau_ = t_[head_] - delay_s;
  last_now_ = now_s;
  rate_ = 1.0;
  lead_error_ = 0.0;
  filtered_error_ = 0.0;
  return true;
}

void StreamInterpolator::clear() noexcept {
  head_ = 0;
  count_ = 0;
  started_ = false;
  arrived_ = false;
  rate_ = 1.0;
  lead_error_ = 0.0;
  filtered_error_ = 0.0;
}

double StreamInterpolator::lead_s() const noexcept {
  return started_ && count_ > 0 ? newest_t() - tau_ : 0.0;
}

void StreamInterpolator::adapt_rate(double dt) noexcept {
  const double alpha = std::min(1.0, dt / config_.filter_time_s);
  filtered_error_ += alpha * (lead_error_ - filtered_error_);
  const double dev = config_.max_rate_deviation;
  const double wanted = 1.0 + std::clamp(config_.gain_per_s * filtered_error_, -dev, dev);
  const double max_change = config_.max_rate_change_per_s * dt;
  rate_ += std::clamp(wanted - rate_, -max_change, max_change);
}

StreamInterpolator::SampleStatus StreamInterpolator::sample(double now_s, Vec3& p_out) noexcept {
  if (!started_) return SampleStatus::kNotStarted;
  double dt = now_s - last_now_;
  if (std::isfinite(dt) && dt > 0.0) {
    last_now_ = now_s;
  } else {
    dt = 0.0;
  }
  tau_ += rate_ * dt;
  // Points older than the pair around τ are done with (the newest one stays).
  while (count_ >= 2 && t_[slot(1)] <= tau_) {
    head_ = slot(1);
    --count_;
  }
  // The lead, measured when a point has arrived (its saw-tooth between arrivals would bias a
  // continuous measurement by half the sending period), or 0 when starved.
  bool starved = false;
  if (tau_ > newest_t()) {
    tau_ = newest_t();
    starved = true;
    lead_error_ = -delay_;
  } else if (arrived_) {
    lead_error_ = newest_t() - tau_ - delay_;
  }
  arrived_ = false;
  adapt_rate(dt);
  const int i0 = head_;
  if (starved) {
    p_out = p_[i0];
    return SampleStatus::kStarved;
  }
  if (tau_ < t_[i0]) {
    p_out = p_[i0];
    return SampleStatus::kWaiting;
  }
  if (count_ == 1) {  // exactly at the newest point
    p_out = p_[i0];
    return SampleStatus::kOk;
  }
  const int i1 = slot(1);
  const double u = (tau_ - t_[i0]) / (t_[i1] - t_[i0]);
  p_out = p_[i0] + u * (p_[i1] - p_[i0]);
  return SampleStatus::kOk;
}

}  // namespace tau::motion
