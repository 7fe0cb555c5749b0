// Shared-memory layouts of the shm backend: the arena header with its region
// table, the completion ring and the posted-receive ring. All of them live in
// a rank's memfd arena and are read and written by its peers through their
// own mappings, so every field is fixed-width and every shared counter an
// address-free lock-free atomic.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "tilewire/verbs/completion.hpp"

namespace tw::verbs::detail {

inline constexpr std::uint32_t kArenaMagic = 0x54574152;  // "TWAR"
inline constexpr std::uint32_t kLayoutVersion = 2;
// Region ids: low 12 bits index the table, the rest is a generation so a
// stale key of a freed region is refused.
inline constexpr std::uint32_t kMaxRegions = 4096;
inline constexpr std::uint32_t kRegionIndexMask = kMaxRegions - 1;
static_assert((kMaxRegions & (kMaxRegions - 1)) == 0);

static_assert(std::atomic<std::uint64_t>::is_always_lock_free);
static_assert(std::atomic<std::uint32_t>::is_always_lock_free);

struct RegionEntry {
  std::atomic<std::uint32_t> rkey;  // 0 = free; else the live key
  std::uint32_t pad;
  std::atomic<std::uint64_t> offset;  // bytes from the arena base
  std::atomic<std::uint64_t> length;  // bytes
};
static_assert(sizeof(RegionEntry) == 24);

struct ArenaHeader {
  std::uint32_t magic;
  std::uint32_t version;
  std::uint64_t capacity;  // bytes of the whole arena
  RegionEntry regions[kMaxRegions];
};

// Header pages at the start of every arena (region table included).
inline constexpr std::size_t kArenaHeaderBytes = (sizeof(ArenaHeader) + 4095) & ~std::size_t{4095};

// One completion in flight. Only producers write a cell: `seq` == position+1
// marks it readable. The consumer never writes cells back (a cell line then
// moves one way, like a flag), and producers learn about free space from the
// consumer's `head`, which they re-read only when the ring looks full.
struct alignas(64) RingCell {
  std::atomic<std::uint64_t> seq;
  Completion completion;
};

// Completion ring: many producers (the peers and our own endpoints), one
// consumer (the CompletionQueue's owner).
struct RingHeader {
  alignas(64) std::atomic<std::uint64_t> tail;   // next position producers claim
  alignas(64) std::atomic<std::uint64_t> head;   // next position the consumer reads
  alignas(64) std::atomic<std::uint32_t> armed;  // 1: the consumer sleeps on the eventfd
  std::uint32_t capacity;                        // power of two
  // 1: producers fence before reading `armed` (the consumer cannot issue the
  // heavy side of the asymmetric fence, see shm_fence.hpp notify()).
  std::atomic<std::uint32_t> producers_fence;
  // RingCell cells[capacity] follow, 64-byte aligned.
};
static_assert(sizeof(RingHeader) % 64 == 0);

inline RingCell* ring_cells(RingHeader* h) noexcept {
  return reinterpret_cast<RingCell*>(h + 1);
}
inline std::size_t ring_bytes(std::uint32_t capacity) noexcept {
  return sizeof(RingHeader) + std::size_t{capacity} * sizeof(RingCell);
}

// Producer side (any process). `head_seen` is the producer's cached copy of
// the consumer's head. Returns false when the ring is full.
inline bool ring_push(RingHeader* h, const Completion& c, std::uint64_t& head_seen) noexcept {
  const std::uint64_t cap = h->capacity;
  std::uint64_t pos = h->tail.load(std::memory_order_relaxed);
  for (;;) {
    if (pos - head_seen >= cap) {
      head_seen = h->head.load(std::memory_order_acquire);
      if (pos - head_seen >= cap) return false;
    }
    if (h->tail.compare_exchange_weak(pos, pos + 1, std::memory_order_relaxed)) break;
  }
  RingCell& cell = ring_cells(h)[pos & (cap - 1)];
  cell.completion = c;
  cell.seq.store(pos + 1, std::memory_order_release);
  return true;
}

// Consumer side (owner only).
inline bool ring_pop(RingHeader* h, Completion& out) noexcept {
  const std::uint64_t pos = h->head.load(std::memory_order_relaxed);
  RingCell& cell = ring_cells(h)[pos & (h->capacity - 1)];
  if (cell.seq.load(std::memory_order_acquire) != pos + 1) return false;
  out = cell.completion;
  h->head.store(pos + 1, std::memory_order_release);
  return true;
}

inline void ring_init(RingHeader* h, std::uint32_t capacity, bool producers_fence) noexcept {
  h->tail.store(0, std::memory_order_relaxed);
  h->head.store(0, std::memory_order_relaxed);
  h->armed.store(0, std::memory_order_relaxed);
  h->capacity = capacity;
  h->producers_fence.store(producers_fence ? 1 : 0, std::memory_order_relaxed);
  RingCell* cells = ring_cells(h);
  for (std::uint32_t i = 0; i < capacity; ++i)
    cells[i].seq.store(~std::uint64_t{0}, std::memory_order_relaxed);
}

// Posted receives of one endpoint: the owner posts, the peer consumes. The
// peer reads an entry only for a send (it needs the buffer); the wr_id of
// every receive stays with the owner, which consumes them in posting order.
struct RecvEntry {
  std::uint64_t reserved;  // zero; the wr_id stays with the owner (see above)
  std::uint64_t addr;      // owner's virtual address of the buffer (0: none)
  std::uint64_t length;    // bytes
};
static_assert(sizeof(RecvEntry) == 24);

struct RecvRing {
  alignas(64) std::atomic<std::uint64_t> posted;    // written by the owner
  alignas(64) std::atomic<std::uint64_t> consumed;  // written by the peer
  std::uint32_t capacity;                           // power of two
  std::uint32_t pad;
  // RecvEntry entries[capacity] follow.
};

inline RecvEntry* recv_entries(RecvRing* r) noexcept {
  return reinterpret_cast<RecvEntry*>(r + 1);
}
inline std::size_t recv_ring_bytes(std::uint32_t capacity) noexcept {
  return sizeof(RecvRing) + std::size_t{capacity} * sizeof(RecvEntry);
}

}  // namespace tw::verbs::detail
