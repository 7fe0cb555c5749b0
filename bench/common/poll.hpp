// The receive poll of the latency benchmarks: the loop in which tw-pingpong,
// ucx_pingpong and shm_floor wait for a byte or word the peer writes, so
// their figures differ by the transport only, never by how often they look.
//
// Pauses between polls: each poll of a line the peer is storing into pulls
// that line back to this core, so polling flat out delays the very write it
// waits for. Measured on the 2-CPU EPYC here (tw-pingpong 8 B, shm,
// last-byte polling): 0 pauses 0.31-0.32 us, 2 pauses 0.22-0.24, 4 pauses
// 0.25-0.26, 8 pauses 0.27-0.33, 16 pauses 0.40-0.41 (docs/PERFORMANCE.md).
// The latency loops choose their count per run (poll_pauses.hpp: the host's
// vCPUs sometimes sit as if they shared a cache, where one pause is best);
// the bandwidth loops use two. TW_BENCH_PAUSES=N fixes the count for all
// three programs alike.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

#include "program_knobs.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/core/knobs.hpp"

namespace tw::bench {

inline constexpr int kPausesPerPoll = 2;

// kPausesPerPoll, or TW_BENCH_PAUSES when set (a bad value fails loudly,
// naming it, on the first poll's setup).
inline int pauses_per_poll() {
  static const int pauses =
      static_cast<int>(tw::support::program_knob_count("TW_BENCH_PAUSES")
                           .value_or(static_cast<std::uint64_t>(kPausesPerPoll)));
  return pauses;
}

// Polls until `done()`, `pauses` pauses after every poll that failed, then
// `between()` (a library's progress call, or nothing). False if `timeout`
// passed first.
template <typename Done, typename Between>
bool poll_until(Done done, Between between, int pauses, std::chrono::nanoseconds timeout) {
  // The deadline starts at the 65536th poll, not at the first: a clock read
  // here (32 ns, fenced, on this project's VM) sat between a post and the
  // first look for its reply, and cost shm_floor 10 ns of a 60 ns half round
  // trip in the near placement (docs/PERFORMANCE.md).
  std::int64_t give_up = 0;
  for (unsigned n = 1; !done(); ++n) {
    for (int k = 0; k < pauses; ++k)
      __builtin_ia32_pause();
    between();
    if ((n & 0xffff) == 0) {
      const std::int64_t now = tw::now_ns();
      if (give_up == 0) give_up = now + timeout.count();
      if (now > give_up) return false;
    }
  }
  return true;
}

template <typename Done>
bool poll_until(Done done, std::chrono::nanoseconds timeout) {
  return poll_until(
      done, [] {}, pauses_per_poll(), timeout);
}

}  // namespace tw::bench
