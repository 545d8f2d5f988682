#pragma once
// A fixed histogram of durations with 1 µs buckets up to kBuckets µs (the rest in one overflow
// bucket, its largest value kept), for the loop's wake-up latency and compute time. Recording is
// one increment: real-time safe, no allocation. Percentiles are read off the buckets (to 1 µs).
#include <algorithm>
#include <array>
#include <cstdint>

namespace tau::loop {

class DurationHistogram {
 public:
  static constexpr std::size_t kBuckets = 4096;  ///< [0, 4.096 ms) at 1 µs

  void record(std::int64_t ns) noexcept {
    const std::int64_t v = std::max<std::int64_t>(ns, 0);
    const auto us = static_cast<std::size_t>(v / 1000);
    ++counts_[std::min(us, kBuckets)];
    ++count_;
    max_ns_ = std::max(max_ns_, v);
  }
  void clear() noexcept { *this = DurationHistogram{}; }

  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] std::int64_t max_ns() const noexcept { return max_ns_; }
  /// Samples in [i, i + 1) µs; i = kBuckets is the overflow bucket (>= kBuckets µs).
  [[nodiscard]] std::uint32_t bucket(std::size_t i) const noexcept {
    return i <= kBuckets ? counts_[i] : 0;
  }
  /// The smallest bucket bound [ns] at or below which a fraction `q` (0..1) of the samples lie;
  /// the largest value for the overflow bucket; 0 when empty.
  [[nodiscard]] std::int64_t quantile_ns(double q) const noexcept {
    if (count_ == 0) return 0;
    const double want = std::clamp(q, 0.0, 1.0) * static_cast<double>(count_);
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < kBuckets; ++i) {
      seen += counts_[i];
      if (static_cast<double>(seen) >= want && seen > 0) {
        return std::min(static_cast<std::int64_t>(i + 1) * 1000, max_ns_);
      }
    }
    return max_ns_;
  }

 private:
  std::array<std::uint32_t, kBuckets + 1> counts_{};
  std::uint64_t count_ = 0;
  std::int64_t max_ns_ = 0;
};

}  // namespace tau::loop
