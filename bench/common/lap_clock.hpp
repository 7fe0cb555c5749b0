// The latency benchmarks' clock (tw-pingpong, ucx_pingpong, shm_floor,
// mpi_pingpong): the time stamp counter read once an iteration, at its start,
// each sample the time from one start to the next, as perftest
// (get_cycles()) and ucx_perftest time theirs. clock_gettime costs 32 ns a
// call on this project's VM (kvm-clock), and an interval between two of them
// carries about one call: 16 ns of a half round trip that is 75 ns when the
// host's two vCPUs sit as if they shared a cache (docs/PERFORMANCE.md).
#pragma once

#include <x86intrin.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "tilewire/core/clock.hpp"

namespace tw::bench {

// Counter ticks per microsecond, measured once against CLOCK_MONOTONIC_RAW
// over 20 ms (the counter is invariant on the hosts these run on:
// constant_tsc, nonstop_tsc).
inline double ticks_per_us() {
  static const double rate = [] {
    const std::int64_t ns0 = tw::now_ns();
    const std::uint64_t t0 = __rdtsc();
    while (tw::now_ns() - ns0 < 20'000'000) {
    }
    const std::int64_t ns1 = tw::now_ns();
    const std::uint64_t t1 = __rdtsc();
    return static_cast<double>(t1 - t0) * 1000.0 / static_cast<double>(ns1 - ns0);
  }();
  return rate;
}

// The counter's step: the smallest change between two reads in a row (on
// this project's VM 21 ticks, 10 ns, so samples come in steps of 10 ns a
// round trip).
inline std::uint64_t tick_step() {
  static const std::uint64_t step = [] {
    std::uint64_t best = ~std::uint64_t{0};
    std::uint64_t last = __rdtsc();
    for (int i = 0; i < 10'000; ++i) {
      const std::uint64_t t = __rdtsc();
      if (t != last && t - last < best) best = t - last;
      last = t;
    }
    return best;
  }();
  return step;
}

// What a report's header says of the clock.
inline std::string lap_clock_line() {
  char line[160];
  std::snprintf(line, sizeof line,
                "time stamp counter, %.1f ticks/us against CLOCK_MONOTONIC_RAW, steps of %llu "
                "ticks; read once an iteration",
                ticks_per_us(), static_cast<unsigned long long>(tick_step()));
  return line;
}

class LapClock {
 public:
  // Samples go to `samples` (reserve it: a lap allocates nothing then), in
  // microseconds divided by `divisor` (2: half a round trip).
  LapClock(std::vector<double>& samples, double divisor)
      : samples_(samples), us_per_tick_(1.0 / ticks_per_us() / divisor) {}

  // At the start of every iteration and once after the last: each call but
  // the first adds the time since the one before. Returns the clock read.
  std::uint64_t lap() {
    const std::uint64_t t = __rdtsc();
    if (started_) samples_.push_back(static_cast<double>(t - last_) * us_per_tick_);
    last_ = t;
    started_ = true;
    return t;
  }

 private:
  std::vector<double>& samples_;
  double us_per_tick_;
  std::uint64_t last_ = 0;
  bool started_ = false;
};

}  // namespace tw::bench
