// The spin phase every completion queue shares, and its length (TW_SPIN_NS).
#include "tilewire/verbs/completion_queue.hpp"

#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/host.hpp"

namespace tw::verbs {

// Oversubscribed, a wait yields at once: spinning only delays the peer it
// waits for (docs/PERFORMANCE.md, "Waits").
std::int64_t spin_ns_from_env() {
  if (const auto v = core::knob_count("TW_SPIN_NS")) return static_cast<std::int64_t>(*v);
  return oversubscribed() ? 0 : kDefaultSpinNs;
}

int CompletionQueue::spin(std::span<Completion> out) noexcept {
  if (const int n = poll(out); n > 0) return n;
  if (spin_ns_ <= 0) return 0;
  std::int64_t until = 0;
  for (unsigned i = 1;; ++i) {
    if (const int n = poll(out); n > 0) return n;
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();  // tens of cycles: the next poll comes soon
#endif
    if ((i & 63) != 0) continue;
    const std::int64_t t = now_ns();
    if (until == 0) until = t + spin_ns_;
    if (t >= until) return 0;
  }
}

}  // namespace tw::verbs
