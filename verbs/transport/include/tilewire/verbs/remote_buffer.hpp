// RemoteBuffer: what a peer needs to RDMA-write into one of our memory regions.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <type_traits>

namespace tw::verbs {

// Wire format: exchanged between processes through the bootstrap.
struct RemoteBuffer {
  std::uint64_t addr = 0;    // owner's virtual address of the first byte
  std::uint64_t length = 0;  // bytes the peer may write, starting at addr
  std::uint32_t rkey = 0;    // verbs rkey (of the first rail), or the shm region id
  std::int32_t owner = -1;   // rank that owns the memory (for error messages)
  // The same region's rkey on the second rail of a two-rail device
  // (ibverbs:A+B), where a connection moves when its rail fails; 0 otherwise.
  std::uint32_t rail_rkey = 0;
  std::uint32_t reserved = 0;

  // A sub-range; the caller checks that it lies inside.
  RemoteBuffer slice(std::uint64_t offset, std::uint64_t len) const noexcept {
    return RemoteBuffer{addr + offset, len, rkey, owner, rail_rkey, 0};
  }
  std::array<std::byte, 32> to_bytes() const noexcept {
    std::array<std::byte, 32> out{};
    std::memcpy(out.data(), this, sizeof(*this));
    return out;
  }
  static RemoteBuffer from_bytes(std::span<const std::byte> in);
};
static_assert(sizeof(RemoteBuffer) == 32 && alignof(RemoteBuffer) == 8);
static_assert(std::is_trivially_copyable_v<RemoteBuffer>);

}  // namespace tw::verbs
