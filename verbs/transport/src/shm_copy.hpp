// The copy of an shm write into the peer's mapping (internal to verbs/).
//
// Up to 32 bytes the copy is two overlapping loads and stores written here:
// a call to the library's memcpy (through the PLT and its size dispatch)
// cost as much as the rest of a small write's post (docs/PERFORMANCE.md,
// "shm post"). The second store holds the message's last bytes, so on x86
// (stores become visible in program order) a peer that polls the last byte
// sees the rest first, as it does when a NIC writes a message in order;
// larger copies give no such promise, as an RDMA write does not.
#pragma once

#include <emmintrin.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace tw::verbs::detail {

template <typename Word>
inline void copy_two_words(std::byte* dst, const std::byte* src, std::size_t len) noexcept {
  Word head;
  Word tail;
  std::memcpy(&head, src, sizeof(Word));
  std::memcpy(&tail, src + len - sizeof(Word), sizeof(Word));
  std::memcpy(dst, &head, sizeof(Word));
  std::atomic_signal_fence(std::memory_order_seq_cst);  // the compiler keeps the order too
  std::memcpy(dst + len - sizeof(Word), &tail, sizeof(Word));
}

inline void copy_into_peer(std::byte* dst, const std::byte* src, std::size_t len) noexcept {
  if (len > 32) {
    std::memcpy(dst, src, len);
  } else if (len >= 16) {
    const __m128i head = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src));
    const __m128i tail = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + len - 16));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst), head);
    std::atomic_signal_fence(std::memory_order_seq_cst);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + len - 16), tail);
  } else if (len >= 8) {
    copy_two_words<std::uint64_t>(dst, src, len);
  } else if (len >= 4) {
    copy_two_words<std::uint32_t>(dst, src, len);
  } else if (len >= 2) {
    copy_two_words<std::uint16_t>(dst, src, len);
  } else if (len == 1) {
    *dst = *src;
  }
}

}  // namespace tw::verbs::detail
