// ReceivePool: one rank's receive memory, shared by all of its pooled
// channels (docs/ARCHITECTURE.md, "Connections on demand"). Each frame the
// rank grants every peer that sends to it that frame a run of the pool's
// slots (ChannelReceiver::grant), sized by what that peer sends, so the
// memory follows the frame's traffic rather than the links held, and is
// one registration rather than one per link.
//
// The pool grows (a new, larger region) only between frames, when no grant
// is live, up to its budget, and shrinks the same way when its owner finds
// it larger than the frames need.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>

#include "tilewire/verbs/device.hpp"

namespace tw::verbs {

class ReceivePool {
 public:
  // `budget_bytes`: the most the pool may hold; at least one slot.
  ReceivePool(Device& device, std::uint32_t slot_bytes, std::uint64_t budget_bytes);
  ReceivePool(const ReceivePool&) = delete;
  ReceivePool& operator=(const ReceivePool&) = delete;

  std::uint32_t slot_bytes() const noexcept { return slot_bytes_; }
  std::uint32_t budget_slots() const noexcept { return budget_slots_; }
  std::uint32_t capacity() const noexcept { return capacity_; }  // slots now held
  std::size_t registered_bytes() const noexcept { return region_ ? region_->size() : 0; }

  // Setup, between frames, with no grant live (the channels' views of the
  // old region die with it): makes room for `slots` (at most the budget).
  void reserve(std::uint32_t slots);
  // Likewise: gives back all but `slots` (0: everything).
  void shrink_to(std::uint32_t slots);
  // The slots [first, first + count) as this rank's memory and as a peer
  // writes them; inside capacity().
  std::byte* slots_at(std::uint32_t first) const noexcept {
    return region_->data() + std::size_t{first} * slot_bytes_;
  }
  RemoteBuffer remote(std::uint32_t first, std::uint32_t count) const {
    return region_->remote().slice(std::uint64_t{first} * slot_bytes_,
                                   std::uint64_t{count} * slot_bytes_);
  }

  // Fits one frame's grants into `budget` slots: `slots` holds each
  // sender's wish (a power of two, at least 1), and the largest are halved
  // until the sum fits. Returns the sum. Throws tw::Error when even a slot
  // each does not fit (more senders than the budget's slots).
  static std::uint64_t fit(std::span<std::uint32_t> slots, std::uint32_t budget);

 private:
  Device& device_;
  std::uint32_t slot_bytes_;
  std::uint32_t budget_slots_;
  std::uint32_t capacity_ = 0;
  std::unique_ptr<MemoryRegion> region_;
};

}  // namespace tw::verbs
