// The shm backend's sleep handshake fences (internal to verbs/).
#pragma once

#include <linux/membarrier.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>

#include "shm_layout.hpp"

namespace tw::verbs::detail {

// The sleep handshake is Dekker's: the producer stores the completion then
// loads `armed`, the consumer stores `armed` then loads the ring, and each
// needs a full fence between its store and its load, or both can miss. The
// producer runs per message, the consumer only on its way to sleep, so the
// fence is asymmetric (as liburcu's and folly's): the consumer's side is
// membarrier(GLOBAL_EXPEDITED), a full barrier on every CPU that runs a
// registered process, and the producer's side is then only a compiler
// barrier. A per-message mfence waits for the completion's cache line to
// leave the spinning consumer (docs/PERFORMANCE.md, "shm post").
inline bool asymmetric_fence_ready() noexcept {
  static const bool ready = [] {
    const long q = syscall(__NR_membarrier, MEMBARRIER_CMD_QUERY, 0, 0);
    return q >= 0 && (q & MEMBARRIER_CMD_GLOBAL_EXPEDITED) != 0 &&
           syscall(__NR_membarrier, MEMBARRIER_CMD_REGISTER_GLOBAL_EXPEDITED, 0, 0) == 0;
  }();
  return ready;
}

// The consumer's side; false if the heavy barrier failed (a plain fence then).
inline bool heavy_fence() noexcept {
  if (syscall(__NR_membarrier, MEMBARRIER_CMD_GLOBAL_EXPEDITED, 0, 0) == 0) return true;
  std::atomic_thread_fence(std::memory_order_seq_cst);
  return false;
}

// Wakes a consumer that armed its eventfd. `asymmetric` is what
// asymmetric_fence_ready() said when the producer was set up (cached there,
// so the hot path reads no guard variable).
inline void notify(RingHeader* ring, int eventfd, bool asymmetric) noexcept {
  if (ring->producers_fence.load(std::memory_order_relaxed) != 0 || !asymmetric)
    std::atomic_thread_fence(std::memory_order_seq_cst);
  else
    std::atomic_signal_fence(std::memory_order_seq_cst);
  if (ring->armed.load(std::memory_order_relaxed) != 0) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(eventfd, &one, sizeof(one));
  }
}

}  // namespace tw::verbs::detail
