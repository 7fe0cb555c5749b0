// The shm backend's memory: each rank's memfd arena (first-fit blocks and
// the region table peers check keys against), a peer's arena as mapped here,
// and the MemoryRegion that lives in an arena (internal to verbs/).
#pragma once

#include <fcntl.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "shm_layout.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/core/unique_fd.hpp"
#include "tilewire/verbs/memory_region.hpp"
#include "tilewire/verbs/status.hpp"

namespace tw::verbs::detail {

inline constexpr std::size_t kPage = 4096;
// Arena address space reserved per rank. Pages cost nothing until touched
// (MAP_NORESERVE, sparse memfd); 8 GiB covers a 4K RGBA32F frame many times.
// Override with TW_SHM_ARENA_BYTES.
inline constexpr std::uint64_t kDefaultArenaBytes = core::knob_default("TW_SHM_ARENA_BYTES");

inline std::size_t round_up(std::size_t n, std::size_t to) {
  return (n + to - 1) / to * to;
}

inline std::uint64_t arena_bytes_from_env() {
  return round_up(core::knob_count_or("TW_SHM_ARENA_BYTES", kDefaultArenaBytes), kPage);
}

class Arena {
 public:
  Arena() : capacity_(arena_bytes_from_env()) {
    fd_.reset(memfd_create("tilewire-arena", MFD_CLOEXEC));
    if (!fd_) throw_errno("memfd_create", errno, "(shm arena)");
    if (ftruncate(fd_.get(), static_cast<off_t>(capacity_)) != 0) {
      throw_errno("ftruncate", errno, "(shm arena of " + std::to_string(capacity_) + " bytes)");
    }
    void* p =
        mmap(nullptr, capacity_, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_NORESERVE, fd_.get(), 0);
    if (p == MAP_FAILED) throw_errno("mmap", errno, "(shm arena)");
    base_ = static_cast<std::byte*>(p);
    header()->magic = kArenaMagic;
    header()->version = kLayoutVersion;
    header()->capacity = capacity_;
    free_[kArenaHeaderBytes] = capacity_ - kArenaHeaderBytes;
  }
  ~Arena() { munmap(base_, capacity_); }
  Arena(const Arena&) = delete;
  Arena& operator=(const Arena&) = delete;

  ArenaHeader* header() const noexcept { return reinterpret_cast<ArenaHeader*>(base_); }
  std::byte* base() const noexcept { return base_; }
  std::uint64_t capacity() const noexcept { return capacity_; }
  int fd() const noexcept { return fd_.get(); }

  // First fit over page-rounded ranges; setup path. The block's pages are
  // allocated and mapped here (a fresh or released range has none), so the
  // frames that first write a ring do not take its page faults: in a VM a
  // 128 KiB slot's 32 faults cost about as much as a frame.
  std::uint64_t allocate(std::size_t bytes) {
    const std::size_t want = round_up(std::max<std::size_t>(bytes, 1), kPage);
    std::uint64_t off = 0;
    {
      std::lock_guard lock(mu_);
      auto it = free_.begin();
      while (it != free_.end() && it->second < want)
        ++it;
      if (it == free_.end()) throw exhausted(bytes);
      off = it->first;
      const std::uint64_t left = it->second - want;
      free_.erase(it);
      if (left > 0) free_[off + want] = left;
    }
    populate(base_ + off, want);
    return off;
  }

  // Maps [p, p + len) of this process's view of an arena writable now,
  // allocating what is not yet allocated, without changing the contents:
  // MADV_POPULATE_WRITE (one call on bare metal; a kernel before 5.14
  // ignores it), then a read of every page, because under a hypervisor
  // that shadows page tables (this host's VM) the populated pages still
  // fault once each on first access: 2 MiB written after the madvise took
  // 2.5-2.8 ms, after a read of each page 7 us.
  static void populate(std::byte* p, std::size_t len) noexcept {
    const auto at = reinterpret_cast<std::uintptr_t>(p) & ~std::uintptr_t{kPage - 1};
    const std::size_t span = round_up(reinterpret_cast<std::uintptr_t>(p) + len - at, kPage);
    (void)madvise(reinterpret_cast<void*>(at), span, MADV_POPULATE_WRITE);
    for (std::uintptr_t q = at; q < at + span; q += kPage)
      (void)*reinterpret_cast<const volatile std::byte*>(q);
  }

  // Punching the hole gives the pages back and makes the range read as zero.
  void release(std::uint64_t off, std::size_t bytes) noexcept {
    const std::size_t len = round_up(std::max<std::size_t>(bytes, 1), kPage);
    fallocate(fd_.get(), FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, static_cast<off_t>(off),
              static_cast<off_t>(len));
    std::lock_guard lock(mu_);
    auto [it, inserted] = free_.emplace(off, len);
    if (!inserted) return;
    if (auto next = std::next(it); next != free_.end() && it->first + it->second == next->first) {
      it->second += next->second;
      free_.erase(next);
    }
    if (it != free_.begin()) {
      auto prev = std::prev(it);
      if (prev->first + prev->second == it->first) {
        prev->second += it->second;
        free_.erase(it);
      }
    }
  }

  std::uint32_t add_region(std::uint64_t off, std::uint64_t len) {
    std::lock_guard lock(mu_);
    for (std::uint32_t n = 0; n < kMaxRegions; ++n) {
      const std::uint32_t idx = (next_index_ + n) & kRegionIndexMask;
      if (idx == 0) continue;  // key 0 stays invalid
      RegionEntry& e = header()->regions[idx];
      if (e.rkey.load(std::memory_order_relaxed) != 0) continue;
      const std::uint32_t key = (++generation_ << 12) | idx;
      e.offset.store(off, std::memory_order_relaxed);
      e.length.store(len, std::memory_order_relaxed);
      e.rkey.store(key, std::memory_order_release);
      next_index_ = idx + 1;
      return key;
    }
    throw Error("shm: more than " + std::to_string(kMaxRegions - 1) + " memory regions");
  }
  void remove_region(std::uint32_t key) noexcept {
    header()->regions[key & kRegionIndexMask].rkey.store(0, std::memory_order_release);
  }

 private:
  Error exhausted(std::size_t bytes) const {
    return Error("shm arena exhausted: " + std::to_string(bytes) + " bytes asked, arena is " +
                 std::to_string(capacity_) + " bytes (raise TW_SHM_ARENA_BYTES)");
  }
  std::uint64_t capacity_;
  UniqueFd fd_;
  std::byte* base_ = nullptr;
  std::mutex mu_;
  std::map<std::uint64_t, std::uint64_t> free_;  // offset -> bytes
  std::uint32_t next_index_ = 1;
  std::uint32_t generation_ = 0;
};

// An arena block that frees itself.
class ArenaBlock {
 public:
  ArenaBlock(Arena& arena, std::size_t bytes)
      : arena_(&arena), offset_(arena.allocate(bytes)), bytes_(bytes) {}
  ~ArenaBlock() { arena_->release(offset_, bytes_); }
  ArenaBlock(const ArenaBlock&) = delete;
  ArenaBlock& operator=(const ArenaBlock&) = delete;
  std::byte* data() const noexcept { return arena_->base() + offset_; }
  std::uint64_t offset() const noexcept { return offset_; }

 private:
  Arena* arena_;
  std::uint64_t offset_;
  std::size_t bytes_;
};

// A peer's arena as mapped here.
struct PeerArena {
  int rank = -1;
  std::byte* base = nullptr;  // our mapping
  std::uint64_t capacity = 0;
  std::uint64_t owner_base = 0;  // the owner's address of its byte 0
  PeerArena() = default;
  PeerArena(const PeerArena&) = delete;
  PeerArena& operator=(const PeerArena&) = delete;
  ~PeerArena() {
    if (base != nullptr) munmap(base, capacity);
  }
  ArenaHeader* header() const noexcept { return reinterpret_cast<ArenaHeader*>(base); }
};

// ---- memory regions --------------------------------------------------------

class ShmMemoryRegion final : public MemoryRegion {
 public:
  // Arena memory: remotely writable.
  ShmMemoryRegion(Arena& arena, std::size_t bytes, int owner)
      : ShmMemoryRegion(std::make_unique<ArenaBlock>(arena, bytes), arena, bytes, owner) {}
  // Caller memory: a write source only.
  ShmMemoryRegion(void* data, std::size_t bytes)
      : MemoryRegion(static_cast<std::byte*>(data), bytes, 0) {}
  ~ShmMemoryRegion() override {
    if (arena_ != nullptr) arena_->remove_region(rkey_);
  }
  RemoteBuffer remote() const override {
    if (arena_ == nullptr) {
      throw Error(
          "shm: caller memory registered with register_memory() cannot be a remote target; "
          "use Device::allocate() for memory peers write into");
    }
    return RemoteBuffer{reinterpret_cast<std::uint64_t>(data()), size(), rkey_, owner_, 0, 0};
  }

 private:
  ShmMemoryRegion(std::unique_ptr<ArenaBlock> block, Arena& arena, std::size_t bytes, int owner)
      : MemoryRegion(block->data(), bytes, 0),
        block_(std::move(block)),
        arena_(&arena),
        rkey_(arena.add_region(block_->offset(), bytes)),
        owner_(owner) {}
  std::unique_ptr<ArenaBlock> block_;
  Arena* arena_ = nullptr;
  std::uint32_t rkey_ = 0;
  int owner_ = -1;
};

}  // namespace tw::verbs::detail
