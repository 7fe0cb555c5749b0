// ReceivePool: grows between frames, fits each frame's grants to its budget.
#include "tilewire/verbs/receive_pool.hpp"

#include <algorithm>
#include <numeric>
#include <string>

namespace tw::verbs {

ReceivePool::ReceivePool(Device& device, std::uint32_t slot_bytes, std::uint64_t budget_bytes)
    : device_(device),
      slot_bytes_(slot_bytes),
      budget_slots_(static_cast<std::uint32_t>(
          std::clamp<std::uint64_t>(budget_bytes / slot_bytes, 1, std::uint64_t{1} << 30))) {}

void ReceivePool::reserve(std::uint32_t slots) {
  if (slots <= capacity_) return;
  if (slots > budget_slots_)
    throw Error("receive pool: " + std::to_string(slots) + " slots asked for, more than its " +
                "budget of " + std::to_string(budget_slots_) + " (TW_RING_BUDGET)");
  // Doubling: a scene that grows frame by frame re-registers a few times,
  // not every frame.
  const std::uint32_t grown = std::min(budget_slots_, std::max(slots, 2 * capacity_));
  region_.reset();  // first: the old and new regions need not fit at once
  capacity_ = 0;
  region_ = device_.allocate(std::size_t{grown} * slot_bytes_);
  capacity_ = grown;
}

void ReceivePool::shrink_to(std::uint32_t slots) {
  if (slots >= capacity_) return;
  region_.reset();
  capacity_ = 0;
  if (slots == 0) return;
  region_ = device_.allocate(std::size_t{slots} * slot_bytes_);
  capacity_ = slots;
}

std::uint64_t ReceivePool::fit(std::span<std::uint32_t> slots, std::uint32_t budget) {
  if (slots.size() > budget)
    throw Error("receive pool: " + std::to_string(slots.size()) + " ranks send to this one in " +
                "a frame, more than the pool's " + std::to_string(budget) +
                " slots (raise TW_RING_BUDGET)");
  std::uint64_t sum = std::accumulate(slots.begin(), slots.end(), std::uint64_t{0});
  // Halving the largest first keeps every sender as close to its wish as
  // the budget allows. A wish is a power of two, so halving it frees half.
  while (sum > budget) {
    const auto largest = std::max_element(slots.begin(), slots.end());
    if (*largest <= 1) break;  // cannot be: then sum <= slots.size() <= budget
    *largest /= 2;
    sum -= *largest;
  }
  return sum;
}

}  // namespace tw::verbs
