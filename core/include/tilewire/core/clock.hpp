// Monotonic time and deadlines (tilewire::core): every wait in tilewire takes a
// Deadline, so a peer that never answers is an error, never a hang.
#pragma once

#include <chrono>
#include <cstdint>
#include <ctime>

namespace tw {

// Nanoseconds on CLOCK_MONOTONIC_RAW: not slewed by NTP, so benchmark
// intervals are not stretched or squeezed while they run.
inline std::int64_t now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC_RAW, &ts);
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

class Deadline {
 public:
  static Deadline after(std::chrono::nanoseconds d) noexcept {
    return Deadline(now_ns() + d.count());
  }
  static Deadline never() noexcept { return Deadline(INT64_MAX); }
  static Deadline at(std::int64_t ns) noexcept { return Deadline(ns); }
  bool expired() const noexcept { return now_ns() >= at_ns_; }
  // Milliseconds left for poll(2): rounded up, -1 for never, 0 when expired.
  int poll_timeout_ms() const noexcept {
    if (at_ns_ == INT64_MAX) return -1;
    const std::int64_t left = at_ns_ - now_ns();
    if (left <= 0) return 0;
    const std::int64_t ms = (left + 999'999) / 1'000'000;
    return ms > 1'000'000 ? 1'000'000 : static_cast<int>(ms);
  }
  std::int64_t at_ns() const noexcept { return at_ns_; }

 private:
  explicit Deadline(std::int64_t at) noexcept : at_ns_(at) {}
  std::int64_t at_ns_;
};

}  // namespace tw
