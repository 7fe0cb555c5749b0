// MemoryRegion: memory the transport can write from and, when exported, into.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "tilewire/verbs/remote_buffer.hpp"

namespace tw::verbs {

// Owned by one Device; must not outlive it. On ibverbs it is an ibv_mr; on
// shm a range of the rank's memfd arena (remote-writable) or plain caller
// memory (usable only as a write source).
class MemoryRegion {
 public:
  virtual ~MemoryRegion() = default;
  MemoryRegion(const MemoryRegion&) = delete;
  MemoryRegion& operator=(const MemoryRegion&) = delete;

  std::byte* data() const noexcept { return data_; }
  std::size_t size() const noexcept { return size_; }
  std::span<std::byte> bytes() const noexcept { return {data_, size_}; }
  std::uint32_t lkey() const noexcept { return lkey_; }
  // The key on rail `rail` of a two-rail device (ibverbs:A+B); lkey() is rail 0's.
  std::uint32_t lkey_on(std::uint8_t rail) const noexcept { return rail == 0 ? lkey_ : rail_lkey_; }

  // The whole region as a peer sees it. Throws tw::Error when the region
  // cannot be a remote target (caller memory registered on shm).
  virtual RemoteBuffer remote() const = 0;

 protected:
  MemoryRegion(std::byte* data, std::size_t size, std::uint32_t lkey) noexcept
      : data_(data), size_(size), lkey_(lkey) {}
  void set_rail_lkey(std::uint32_t lkey) noexcept { rail_lkey_ = lkey; }

 private:
  std::byte* data_;
  std::size_t size_;
  std::uint32_t lkey_;
  std::uint32_t rail_lkey_ = 0;
};

}  // namespace tw::verbs
