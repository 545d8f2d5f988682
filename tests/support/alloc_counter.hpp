#pragma once
// Allocation counting for tests of real-time code.
//
// While an AllocationCounter is alive, every heap allocation made by the thread that created it
// is counted: global operator new/new[] in all forms, and (except under AddressSanitizer, which
// owns malloc) malloc, calloc, realloc, aligned_alloc, posix_memalign and memalign. Use it
// around N cycles of a real-time function and assert count() == 0.
#include <cstddef>

namespace tau::test {

class AllocationCounter {
 public:
  AllocationCounter() noexcept;
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;

  /// Allocations (operator new and malloc family) on this thread since construction.
  [[nodiscard]] std::size_t count() const noexcept;
  /// Frees on this thread since construction.
  [[nodiscard]] std::size_t frees() const noexcept;

  /// True when malloc itself is hooked (false under ASan: only operator new is counted).
  static bool malloc_hooked() noexcept;

 private:
  std::size_t start_allocs_;
  std::size_t start_frees_;
  bool previous_armed_;
};

}  // namespace tau::test
