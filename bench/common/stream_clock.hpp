// Per-message times of a stream of posts for the bandwidth benchmarks
// (tw-pingpong, ucx_pingpong): the clock is read once every kEvery posts,
// because in a software-emulated guest a clock read costs about as much as
// a post; each of those posts gets an equal share of the interval.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "tilewire/core/clock.hpp"

namespace tw::bench {

class StreamClock {
 public:
  static constexpr std::size_t kEvery = 16;
  // `total` posts will follow, the first at `start` (ns).
  StreamClock(std::vector<double>& samples, std::size_t total, std::int64_t start)
      : samples_(samples), total_(total), last_(start) {}

  // Post `i` (0-based) has been made.
  void posted(std::size_t i) {
    if ((i + 1) % kEvery != 0 && i + 1 != total_) return;
    const std::int64_t t = tw::now_ns();
    const std::size_t posts = (i % kEvery) + 1;
    const double per_msg = static_cast<double>(t - last_) / 1000.0 / static_cast<double>(posts);
    for (std::size_t k = 0; k < posts; ++k)
      samples_.push_back(per_msg);
    last_ = t;
  }

 private:
  std::vector<double>& samples_;
  std::size_t total_;
  std::int64_t last_;
};

}  // namespace tw::bench
