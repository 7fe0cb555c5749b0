// CompletionQueue: where finished work requests of one or more endpoints appear.
#pragma once

#include <chrono>
#include <cstdint>
#include <span>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/completion.hpp"

namespace tw::verbs {

// How long wait() busy-polls before it blocks: 20 us covers a shm or RDMA
// round trip on an idle core; 0 when the host's ranks outnumber its CPUs
// (spinning then only delays the peer). docs/PERFORMANCE.md, "Waits".
// TW_SPIN_NS; after it a shm wait yields for TW_YIELD_NS, then sleeps.
inline constexpr auto kDefaultSpinNs = static_cast<std::int64_t>(core::knob_default("TW_SPIN_NS"));
std::int64_t spin_ns_from_env();  // throws tw::Error for a bad TW_SPIN_NS

class CompletionQueue {
 public:
  virtual ~CompletionQueue() = default;
  CompletionQueue(const CompletionQueue&) = delete;
  CompletionQueue& operator=(const CompletionQueue&) = delete;

  // Non-blocking: fills up to out.size() completions, returns how many.
  virtual int poll(std::span<Completion> out) noexcept = 0;

  // Spins for spin_ns, then blocks (completion channel / eventfd) until at
  // least one completion arrives or the deadline passes (returns 0). A peer
  // whose process dies shows up as an error completion naming it.
  virtual int wait(std::span<Completion> out, Deadline deadline) noexcept = 0;

  void set_spin_ns(std::int64_t ns) noexcept { spin_ns_ = ns; }
  std::int64_t spin_ns() const noexcept { return spin_ns_; }

 protected:
  CompletionQueue() : spin_ns_(spin_ns_from_env()) {}

  // The spin phase of wait(), the same for every backend: poll() until a
  // completion comes (returns how many) or spin_ns has passed (returns 0);
  // a single poll when spin_ns is 0 (oversubscribed: spinning only delays
  // the peer). The clock (tens of ns a read in a VM) is first read
  // after 64 empty polls, so a completion on its way costs no clock read.
  int spin(std::span<Completion> out) noexcept;

 private:
  std::int64_t spin_ns_;
};

}  // namespace tw::verbs
