#pragma once
// Playback of streamed TCP setpoints: a cell controller sends points {t, p} stamped with its own
// clock at 50–250 Hz; the control loop samples them each cycle, interpolated linearly in the
// sender's time, a fixed delay behind the newest point so that late points (arrival jitter)
// are already there when they are needed. noexcept, no allocation after construction, constant
// time: a ring of capacity() points (allocated once, by the constructor), loops bounded by it.
//
// Playback time τ runs in the sender's clock: start(now, delay) sets τ = t_first − delay at
// loop time now, and each sample(now') advances it by r·(now' − now). Arrival times never
// enter the interpolation (only τ does), so jitter of the arrivals does not bend the path.
//
// The two clocks differ (±500 ppm): with r = 1 the buffer would drain or grow by 0.3 s in ten
// minutes at 500 ppm. The rate r follows the lead (newest point time − τ) slowly: the lead is
// measured at each arrival (at the first sample after a push), low-pass filtered
// (filter_time_s), and r = 1 + gain·(filtered lead − delay), clamped to 1 ± max_rate_deviation
// and changed by at most max_rate_change_per_s·dt per sample. With the defaults (gain 0.25/s,
// 1 s filter: critically damped, gain·filter time = 1/4; ±0.2 %; 1e-3/s) the lead settles
// within drift/gain of the delay (1.2 ms at 300 ppm, 2 ms at 500 ppm), and a path speed of v
// changes by at most v·1e-6 per millisecond cycle from the adaptation: no visible velocity
// step. The delay must cover a sending period, the jitter and that offset (e.g. 20 ms at
// 100 Hz, 10 ms at 250 Hz with ±1 ms of jitter).
//
// Points older than the pair around τ are dropped as τ passes them; in steady state the ring
// holds about delay·rate + 2 points. When τ passes the newest point (the stream stopped or is
// late) the output holds the newest point and τ waits there (it does not run ahead: a late
// point continues the path where it stopped, not with a jump).
#include <Eigen/Core>
#include <vector>

#include "tau/kin/types.hpp"

namespace tau::motion {

using kin::Vec3;

/// Clock adaptation of a StreamInterpolator.
struct StreamConfig {
  double max_rate_deviation = 0.002;    ///< |r − 1| ≤ this [1], in [0, 0.1]; 0: r = 1
  double gain_per_s = 0.25;             ///< r − 1 = gain·(lead − delay) [1/s], finite ≥ 0
  double filter_time_s = 1.0;           ///< time constant of the lead's low-pass [s], > 0
  double max_rate_change_per_s = 1e-3;  ///< |dr/dt| [1/s], > 0
};

class StreamInterpolator {
 public:
  static constexpr int kDefaultCapacity = 64;
  static constexpr int kMaxCapacity = 65536;

  /// A ring of `capacity` points (2 .. kMaxCapacity; clamped into that range), allocated here
  /// and never again.
  explicit StreamInterpolator(int capacity = kDefaultCapacity);
  [[nodiscard]] int capacity() const noexcept { return capacity_; }

  enum class PushStatus {
    kOk,
    kNonFinite,      ///< t or a coordinate not finite
    kNotIncreasing,  ///< t not strictly above the newest point's
    kFull,           ///< capacity() points buffered (playback not started or far behind)
  };
  enum class SampleStatus {
    kNotStarted,  ///< start() not called (or cleared): p_out unchanged
    kWaiting,     ///< before the first point's play time: the first point
    kOk,          ///< interpolated between the two points around the playback time
    kStarved,     ///< playback time past the newest point: the newest point
  };

  /// False (unchanged) for an invalid configuration (see StreamConfig). The rate is clamped
  /// into new bounds at once.
  bool set_config(const StreamConfig& config) noexcept;
  [[nodiscard]] const StreamConfig& config() const noexcept { return config_; }

  /// Appends a point: sender time t_s [s], position p_m [m, world].
  PushStatus push(double t_s, const Vec3& p_m) noexcept;

  /// Starts playback: the oldest buffered point plays delay_s [s] after now_s [s, loop clock]
  /// (call it at the arrival of the first point); restarts when playing. False without a
  /// point, or for a non-finite now_s or a delay that is not finite and ≥ 0.
  bool start(double now_s, double delay_s) noexcept;

  /// Advances playback to loop time now_s [s] and writes the TCP setpoint [m, world]. A time
  /// not after the last sample's (or NaN) does not advance playback.
  SampleStatus sample(double now_s, Vec3& p_out) noexcept;

  /// Buffered time ahead of playback [s]: newest point time − τ (0 unless playing).
  [[nodiscard]] double lead_s() const noexcept;
  /// Points buffered.
  [[nodiscard]] int size() const noexcept { return count_; }
  /// Drops every point and stops playback (the next point is accepted whatever its time).
  void clear() noexcept;

  [[nodiscard]] bool started() const noexcept { return started_; }
  /// Playback time τ in the sender's clock [s].
  [[nodiscard]] double playback_time_s() const noexcept { return tau_; }
  /// Current playback rate r (sender seconds per loop second).
  [[nodiscard]] double rate() const noexcept { return rate_; }
  [[nodiscard]] double delay_s() const noexcept { return delay_; }

 private:
  [[nodiscard]] int slot(int i) const noexcept { return (head_ + i) % capacity_; }
  [[nodiscard]] double newest_t() const noexcept { return t_[slot(count_ - 1)]; }
  void adapt_rate(double dt) noexcept;

  StreamConfig config_{};
  int capacity_;
  std::vector<double> t_;
  std::vector<Vec3> p_;
  int head_ = 0;
  int count_ = 0;
  bool started_ = false;
  bool arrived_ = false;   // a point was pushed since the last sample
  double tau_ = 0.0;       // playback time [s, sender clock]
  double last_now_ = 0.0;  // loop time of the last sample [s]
  double delay_ = 0.0;     // [s]
  double rate_ = 1.0;
  double lead_error_ = 0.0;  // lead − delay at the last arrival [s]
  double filtered_error_ = 0.0;
};

}  // namespace tau::motion
