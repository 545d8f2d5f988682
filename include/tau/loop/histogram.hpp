#pragma once
// A fixed histogram of durations for the loop's wake-up latency and compute time: 1 µs buckets
// up to 1024 µs, then 64 buckets per power of two (each at most 1/64 = 1.6 % of its value wide)
// up to 2^26 µs = 67.1 s, the rest in one overflow bucket. So a guest stalled for seconds still
// has real percentiles; only a value past 67 s lands in the overflow, whose percentiles are
// reported as "at least 67.1 s", never as a value. Recording is a few integer operations and one
// increment: real-time safe, O(1), no allocation. Percentiles are read off the buckets.
#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>

namespace tau::loop {

class DurationHistogram {
 public:
  static constexpr std::size_t kLinearBuckets = 1024;  ///< [0, 1024) µs, 1 µs each
  static constexpr std::size_t kSubBuckets = 64;       ///< per power of two above
  static constexpr int kLinearBits = 10;               ///< 2^10 = kLinearBuckets
  static constexpr int kSubBits = 6;                   ///< 2^6 = kSubBuckets
  static constexpr int kOctaves = 16;                  ///< [2^10, 2^26) µs
  /// Buckets in range; index kBuckets is the overflow (>= kRangeUs).
  static constexpr std::size_t kBuckets = kLinearBuckets + kSubBuckets * kOctaves;
  static constexpr std::int64_t kRangeUs = std::int64_t{1} << (kLinearBits + kOctaves);
  static constexpr std::int64_t kRangeNs = kRangeUs * 1000;  ///< 67.108864 s

  /// The bucket of a duration [µs] (kBuckets for the overflow).
  [[nodiscard]] static constexpr std::size_t index_of_us(std::uint64_t us) noexcept {
    if (us < kLinearBuckets) return static_cast<std::size_t>(us);
    if (us >= static_cast<std::uint64_t>(kRangeUs)) return kBuckets;
    const int octave = static_cast<int>(std::bit_width(us)) - 1;  // kLinearBits .. 25
    const int shift = octave - kSubBits;
    const auto sub = static_cast<std::size_t>(us >> shift) - kSubBuckets;  // 0 .. 63
    return kLinearBuckets + static_cast<std::size_t>(octave - kLinearBits) * kSubBuckets + sub;
  }
  /// The lower bound [µs] of bucket i (kRangeUs for the overflow and past it).
  [[nodiscard]] static constexpr std::int64_t lower_us(std::size_t i) noexcept {
    if (i < kLinearBuckets) return static_cast<std::int64_t>(i);
    if (i >= kBuckets) return kRangeUs;
    const std::size_t j = i - kLinearBuckets;
    const int shift = kLinearBits + static_cast<int>(j / kSubBuckets) - kSubBits;
    return static_cast<std::int64_t>(kSubBuckets + j % kSubBuckets) << shift;
  }
  /// The upper bound [µs] of bucket i, exclusive; none for the overflow (kRangeUs returned).
  [[nodiscard]] static constexpr std::int64_t upper_us(std::size_t i) noexcept {
    return i + 1 >= kBuckets ? kRangeUs : lower_us(i + 1);
  }

  void record(std::int64_t ns) noexcept {
    const std::int64_t v = std::max<std::int64_t>(ns, 0);
    ++counts_[index_of_us(static_cast<std::uint64_t>(v / 1000))];
    ++count_;
    max_ns_ = std::max(max_ns_, v);
  }
  void clear() noexcept { *this = DurationHistogram{}; }

  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] std::int64_t max_ns() const noexcept { return max_ns_; }
  /// Samples in bucket i, [lower_us(i), upper_us(i)); i = kBuckets is the overflow.
  [[nodiscard]] std::uint64_t bucket(std::size_t i) const noexcept {
    return i <= kBuckets ? counts_[i] : 0;
  }

  /// A percentile read off the buckets.
  struct Quantile {
    std::int64_t ns = 0;    ///< at most this (its bucket's upper bound, or the maximum if lower)
    bool at_least = false;  ///< in the overflow: the percentile is at least `ns` (kRangeNs)
  };
  /// The percentile `q` (0..1): the smallest bucket bound at or below which a fraction q of the
  /// samples lie (capped by the largest sample); in the overflow only its lower bound,
  /// flagged; 0 when empty. O(kBuckets): not for the real-time path.
  [[nodiscard]] Quantile quantile(double q) const noexcept {
    if (count_ == 0) return {};
    const double want = std::clamp(q, 0.0, 1.0) * static_cast<double>(count_);
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < kBuckets; ++i) {
      seen += counts_[i];
      if (static_cast<double>(seen) >= want && seen > 0) {
        return {std::min(upper_us(i) * 1000, max_ns_), false};
      }
    }
    return {kRangeNs, true};
  }
  /// quantile(q).ns: an upper bound of the percentile, or the overflow's lower bound.
  [[nodiscard]] std::int64_t quantile_ns(double q) const noexcept { return quantile(q).ns; }

 private:
  std::array<std::uint64_t, kBuckets + 1> counts_{};
  std::uint64_t count_ = 0;
  std::int64_t max_ns_ = 0;
};

}  // namespace tau::loop
