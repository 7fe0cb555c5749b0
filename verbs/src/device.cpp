// Device::open: from a URI to a backend; `auto` takes the first usable RDMA
// device and falls back to shm.
#include <cstdlib>

#include "backends.hpp"
#include "tilewire/verbs/completion_queue.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/env.hpp"
#include "tilewire/verbs/probe.hpp"

namespace tw::verbs {

// Oversubscribed, a wait yields at once: spinning only delays the peer it
// waits for (tw-barrier, 4 ranks on 2 cores: 16 us per tree barrier with no
// spin, 59 us with 20 us).
std::int64_t spin_ns_from_env() noexcept {
  const char* v = std::getenv("TW_SPIN_NS");
  if (v == nullptr || *v == '\0') return oversubscribed() ? 0 : kDefaultSpinNs;
  char* end = nullptr;
  const long long n = std::strtoll(v, &end, 10);
  return end != v && n >= 0 ? n : kDefaultSpinNs;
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

std::unique_ptr<Device> Device::open(std::string_view uri_text, const DeviceOptions& options) {
  const std::string text = uri_text.empty() ? default_transport_uri() : std::string(uri_text);
  const Uri uri = Uri::parse(text);
  switch (uri.transport) {
    case Transport::shm:
      return detail::open_shm_device(options);
    case Transport::ibverbs:
      return detail::open_ibverbs_device(uri, options);
    case Transport::automatic:
      break;
  }
  const IbverbsProbe probe = probe_ibverbs();
  for (const RdmaDeviceInfo& d : probe.devices) {
    for (const PortInfo& p : d.ports) {
      if (!p.active) continue;
      Uri chosen;
      chosen.transport = Transport::ibverbs;
      chosen.device = d.name;
      chosen.port = static_cast<std::uint8_t>(p.port);
      try {
        return detail::open_ibverbs_device(chosen, options);
      } catch (const Error&) {
        // A device that cannot be used (no RoCE v2 GID yet, say): try the next.
      }
    }
  }
  return detail::open_shm_device(options);
}

}  // namespace tw::verbs
