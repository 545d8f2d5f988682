#pragma once
// The moves a client has queued behind the running one: a fixed ring, no allocation.
#include <array>
#include <cstddef>
#include <cstdint>

#include "tau/kin/geometry.hpp"
#include "tau/motion/linear_move.hpp"

namespace tau::loop {

/// A move the loop runs or has queued: a straight line in TCP or in joint space.
struct Move {
  std::uint32_t client_id = 0;
  std::uint64_t seq = 0;
  bool joint_space = false;
  kin::Vec3 goal = kin::Vec3::Zero();  ///< [m] or [rad]
  motion::PathLimits limits{};
};

class MoveQueue {
 public:
  static constexpr std::size_t kCapacity = 16;

  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] bool empty() const noexcept { return size_ == 0; }
  [[nodiscard]] bool full() const noexcept { return size_ == kCapacity; }
  /// Appends; false (and nothing changes) when full.
  bool push(const Move& move) noexcept;
  /// Takes the oldest; false when empty.
  bool pop(Move& out) noexcept;
  /// The newest (undefined when empty).
  [[nodiscard]] const Move& back() const noexcept {
    return items_[(head_ + size_ - 1) % kCapacity];
  }
  /// Removes the move of `client_id` with `seq`, keeping the order of the rest; false when no
  /// such move waits.
  bool remove(std::uint32_t client_id, std::uint64_t seq) noexcept;
  /// Calls `f(move)` for every waiting move, oldest first, and empties the queue.
  template <class F>
  void drain(F&& f) noexcept {
    for (std::size_t i = 0; i < size_; ++i) f(items_[(head_ + i) % kCapacity]);
    size_ = 0;
  }

 private:
  std::array<Move, kCapacity> items_{};
  std::size_t head_ = 0;
  std::size_t size_ = 0;
};

}  // namespace tau::loop
