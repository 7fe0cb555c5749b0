// Reading a received message whole, as a compositing stage reads a packet:
// what the --touch bandwidth modes of tw-pingpong and shm_floor charge the
// receiver with, the same loop on both sides of the comparison.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace tw::bench {

inline void read_every_byte(const std::byte* data, std::size_t bytes) noexcept {
  std::uint64_t sum = 0;
  for (std::size_t k = 0; k + sizeof(sum) <= bytes; k += sizeof(sum)) {
    std::uint64_t v;
    std::memcpy(&v, data + k, sizeof(v));
    sum += v;
  }
  for (std::size_t k = bytes & ~(sizeof(sum) - 1); k < bytes; ++k)
    sum += static_cast<std::uint8_t>(data[k]);
  volatile std::uint64_t sink = sum;  // the loads cannot be dropped
  (void)sink;
}

}  // namespace tw::bench
