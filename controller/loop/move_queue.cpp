#include "tau/loop/move_queue.hpp"

namespace tau::loop {

bool MoveQueue::push(const Move& move) noexcept {
  if (full()) return false;
  items_[(head_ + size_) % kCapacity] = move;
  ++size_;
  return true;
}

bool MoveQueue::pop(Move& out) noexcept {
  if (empty()) return false;
  out = items_[head_];
  head_ = (head_ + 1) % kCapacity;
  --size_;
  return true;
}

bool MoveQueue::remove(std::uint32_t client_id, std::uint64_t seq) noexcept {
  for (std::size_t i = 0; i < size_; ++i) {
    const std::size_t at = (head_ + i) % kCapacity;
    if (items_[at].seq != seq || items_[at].client_id != client_id) continue;
    for (std::size_t j = i; j + 1 < size_; ++j) {
      items_[(head_ + j) % kCapacity] = items_[(head_ + j + 1) % kCapacity];
    }
    --size_;
    return true;
  }
  return false;
}

}  // namespace tau::loop
