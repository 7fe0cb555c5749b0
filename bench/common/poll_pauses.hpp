// How many pauses the latency benchmarks' receive poll (poll.hpp) makes
// between looks, chosen by each run: the best count depends on where the
// host puts its two vCPUs, and that changes while the machine runs. When the
// two sit as if they shared a cache, a reply comes about 60 ns after its
// message and one pause (20 ns here) a poll is best; when they sit apart it
// comes after 100 ns or more and polling that often delays the very store it
// waits for, so two are best (docs/PERFORMANCE.md, "The receive poll").
//
// The first 3 x kTrialIterations iterations of a run (before its warm-up)
// try 1, 2 and 3 pauses, kTrialIterations each; then the count tried just
// before the fastest of them (lowest median round trip, the fewer pauses on
// a tie) and the fastest once more, which the run keeps unless this time it
// lost to the second fastest. Rank 0 times the trials on the clock its
// LapClock reads anyway and tells rank 1 what to run (after the third trial
// and at the end); rank 1 reads no clock. Why so: in the far placement an
// 8-byte round trip has two modes 60 ns apart, and which one a loop falls
// into depends on its exact work (a clock read more an iteration, or
// another layout of the same code, moves it) and on the count run before
// it; so a trial must time exactly the measured loop, and the fastest is
// tried again from the state its trial started in, and then goes on into
// the run unchanged (docs/PERFORMANCE.md, "The receive poll").
// TW_BENCH_PAUSES fixes the count and skips the trials. tw-pingpong,
// ucx_pingpong and shm_floor all choose this way, so their figures still
// differ by the transport only.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <utility>

#include "lap_clock.hpp"
#include "poll.hpp"
#include "program_knobs.hpp"
#include "tilewire/core/knobs.hpp"

namespace tw::bench {

class PollPauses {
 public:
  static constexpr std::size_t kTrialIterations = 1000;
  static constexpr std::array<int, 3> kTried = {1, 2, 3};
  // Then the count tried before the fastest, and the fastest again.
  static constexpr std::size_t kTrials = kTried.size() + 2;
  // The iteration that starts the fourth trial, when rank 0 shares its
  // first choice.
  static constexpr std::size_t kFirstChoice = kTried.size() * kTrialIterations;

  // Rank 0 passes the count to run and gets it back; rank 1 passes 0 and
  // gets rank 0's. Called twice (at the fourth trial and at lead()), when
  // both ranks are between the same two iterations (nothing in flight); it
  // may block and throw (setup).
  using Share = std::function<int(int)>;

  // Fixed: kPausesPerPoll (or TW_BENCH_PAUSES), no trials (the bandwidth
  // loops, where a poll ends a whole message).
  PollPauses() : fixed_(true), pauses_(pauses_per_poll()) {}
  // The largest message whose round trip the trials choose for: above it a
  // poll's pauses are noise beside the copy, and 5,000 trial round trips of
  // a huge message would outlast the run asked for (-s 1000000000 -n 2).
  static constexpr std::size_t kLargestChosen = 1 << 20;
  // Chosen by trials for messages of `bytes` unless TW_BENCH_PAUSES is set.
  PollPauses(Share share, std::size_t bytes)
      : fixed_(count_is_set() || bytes > kLargestChosen),
        pauses_(pauses_per_poll()),
        share_(std::move(share)) {}

  // Iterations to run before the warm-up: the trials (0 when fixed).
  std::size_t lead() const noexcept { return fixed_ ? 0 : kTrials * kTrialIterations; }

  // Rank 0: the pauses for iteration `i`, counted from the first trial; `t`
  // is the time stamp counter its LapClock read at the iteration's start.
  int at(std::size_t i, std::uint64_t t) {
    if (fixed_ || i > lead()) return pauses_;
    const std::size_t trial = i / kTrialIterations;
    const std::size_t k = i % kTrialIterations;
    // gaps_[k - 1] is iteration i - 1's round trip; the trial's last one
    // comes at the next trial's first iteration.
    if (i > 0) gaps_[(k == 0 ? kTrialIterations : k) - 1] = t - last_;
    if (k == 0 && trial > 0) {
      auto mid = gaps_.begin() + kTrialIterations / 2;
      std::nth_element(gaps_.begin(), mid, gaps_.end());
      medians_[trial - 1] = *mid;
    }
    last_ = t;
    if (trial < kTried.size()) return kTried[trial];
    if (i == kFirstChoice) {
      first_ = fastest(kTried.size());
      (void)share_(kTried[first_]);
    }
    if (i < lead()) return follow(i);
    const std::size_t second = fastest(first_);
    pauses_ = share_(kTried[medians_.back() <= medians_[second] ? first_ : second]);
    return pauses_;
  }

  // Rank 1: the pauses for iteration `i`, from rank 0's choices after the
  // first three trials.
  int at(std::size_t i) {
    if (fixed_ || i > lead()) return pauses_;
    if (i < kFirstChoice) return kTried[i / kTrialIterations];
    if (i == kFirstChoice) {
      const int first = share_(0);
      first_ = std::min<std::size_t>(
          static_cast<std::size_t>(std::ranges::find(kTried, first) - kTried.begin()),
          kTried.size() - 1);
    }
    if (i < lead()) return follow(i);
    pauses_ = share_(0);
    return pauses_;
  }

  // What a report says of the run's poll: the count, and the trials'
  // median half round trips.
  std::string describe() const {
    const char* unit = pauses_ == 1 ? " pause a poll" : " pauses a poll";
    if (fixed_) return std::to_string(pauses_) + unit;
    const double us = 1.0 / ticks_per_us() / 2.0;
    std::string line = std::to_string(pauses_) + unit + "; tried:";
    for (std::size_t j = 0; j < kTried.size(); ++j) {
      char one[48];
      std::snprintf(one, sizeof one, "%s %d %.4f%s", j == 0 ? "" : ",", kTried[j],
                    static_cast<double>(medians_[j]) * us, j == 0 ? " us" : "");
      line += one;
    }
    char again[48];
    std::snprintf(again, sizeof again, "; %d again %.4f", kTried[first_],
                  static_cast<double>(medians_.back()) * us);
    return line + again;
  }

  // The report header's line on how the count is chosen.
  static std::string method() {
    if (count_is_set())
      return std::to_string(pauses_per_poll()) + " pauses a poll (TW_BENCH_PAUSES)";
    std::string tried;
    for (std::size_t j = 0; j < kTried.size(); ++j)
      tried += (j == 0 ? "" : j + 1 == kTried.size() ? " and " : ", ") + std::to_string(kTried[j]);
    return "pauses a poll chosen per size: " + tried + " tried for " +
           std::to_string(kTrialIterations) +
           " iterations each before the warm-up, then the one before the fastest and the fastest "
           "again (medians of rank 0's round trips), kept unless it then lost to the second "
           "(each row's poll)";
  }

 private:
  // The fourth and fifth trials: the count tried before the fastest (the
  // state its trial started from), then the fastest again.
  int follow(std::size_t i) const noexcept {
    const std::size_t before = first_ == 0 ? 0 : first_ - 1;
    return kTried[i < kFirstChoice + kTrialIterations ? before : first_];
  }

  // The fastest of the first three trials, `skip` aside (kTried.size(): none).
  std::size_t fastest(std::size_t skip) const noexcept {
    std::size_t best = kTried.size();
    for (std::size_t j = 0; j < kTried.size(); ++j)
      if (j != skip && (best == kTried.size() || medians_[j] < medians_[best])) best = j;
    return best;
  }

  static bool count_is_set() {
    static const bool set = tw::support::program_knob_count("TW_BENCH_PAUSES").has_value();
    return set;
  }

  bool fixed_;
  int pauses_;
  Share share_;
  std::uint64_t last_ = 0;
  std::array<std::uint64_t, kTrialIterations> gaps_{};
  std::array<std::uint64_t, kTrials> medians_{};  // the last: the fastest again
  std::size_t first_ = 0;                         // the fastest of the first three
};

}  // namespace tw::bench
