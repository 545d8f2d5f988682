#pragma once
// Helpers shared by the fuzz targets: a reader that takes typed values off the input (zeros once
// it is used up, so every input is a valid program) and the invariant check that makes libFuzzer
// (or the regression runner) report a violation.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string_view>

namespace tau::fuzz {

/// Prints the violated invariant and aborts: libFuzzer saves the input as a crash.
[[noreturn]] inline void fail(const char* file, int line, const char* what) noexcept {
  std::fprintf(stderr, "%s:%d: fuzz invariant violated: %s\n", file, line, what);
  std::fflush(stderr);
  std::abort();
}

#define TAU_FUZZ_CHECK(cond, what)                            \
  do {                                                        \
    if (!(cond)) ::tau::fuzz::fail(__FILE__, __LINE__, what); \
  } while (false)

class Input {
 public:
  Input(const std::uint8_t* data, std::size_t size) noexcept : data_(data), size_(size) {}

  [[nodiscard]] bool empty() const noexcept { return pos_ >= size_; }
  [[nodiscard]] std::size_t remaining() const noexcept { return size_ - pos_; }

  std::uint8_t u8() noexcept { return pos_ < size_ ? data_[pos_++] : 0; }
  std::uint16_t u16() noexcept { return static_cast<std::uint16_t>(u8() | (u8() << 8)); }
  std::uint32_t u32() noexcept { return u16() | (static_cast<std::uint32_t>(u16()) << 16); }
  std::uint64_t u64() noexcept { return u32() | (static_cast<std::uint64_t>(u32()) << 32); }
  bool flag() noexcept { return (u8() & 1U) != 0; }
  /// `base` moved by a small signed step off the input, wrapping at the int32 ends as a 32-bit
  /// position counter does (never signed overflow: a count can sit at INT32_MAX).
  std::int32_t near(std::int32_t base) noexcept {
    const auto step = static_cast<std::int16_t>(u16());
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(base) +
                                     static_cast<std::uint32_t>(step));
  }
  /// Bytes into `out` (zeros past the end).
  void bytes(std::uint8_t* out, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) out[i] = u8();
  }

  /// A double that is often special: one selector byte picks NaN, ±inf, ±0, denormals, the
  /// extremes, a small fraction of `scale`, or the raw 8 bytes that follow.
  double real(double scale = 1.0) noexcept {
    const std::uint8_t k = u8();
    switch (k % 16) {
      case 0:
        return std::numeric_limits<double>::quiet_NaN();
      case 1:
        return std::numeric_limits<double>::infinity();
      case 2:
        return -std::numeric_limits<double>::infinity();
      case 3:
        return 0.0;
      case 4:
        return -0.0;
      case 5:
        return std::numeric_limits<double>::denorm_min();
      case 6:
        return -std::numeric_limits<double>::denorm_min() * 3.0;
      case 7:
        return std::numeric_limits<double>::max();
      case 8:
        return std::numeric_limits<double>::lowest();
      case 9:
        return std::numeric_limits<double>::min() / 2.0;  // a denormal
      case 10:
      case 11:
      case 12:
      case 13: {
        // A "reasonable" value: -scale..scale in 1/32768 steps.
        const auto v = static_cast<std::int16_t>(u16());
        return scale * static_cast<double>(v) / 32768.0;
      }
      default: {
        const std::uint64_t bits = u64();
        double d = 0.0;
        std::memcpy(&d, &bits, sizeof d);
        return d;
      }
    }
  }

  /// The rest of the input as text.
  std::string_view rest() noexcept {
    const std::string_view s(reinterpret_cast<const char*>(data_ + pos_), size_ - pos_);
    pos_ = size_;
    return s;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

}  // namespace tau::fuzz
