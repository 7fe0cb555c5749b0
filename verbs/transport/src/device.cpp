// Device::open: from a URI to a backend; `auto` takes the first usable RDMA
// device and falls back to shm.
#include "tilewire/verbs/device.hpp"

#include <atomic>

#include "backends.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/verbs/detail/loop_hook.hpp"
#include "tilewire/verbs/probe.hpp"

namespace tw::verbs {
namespace detail {
namespace {
std::atomic<DeviceFactory> loopback_factory{nullptr};
}  // namespace

void set_loopback_factory(DeviceFactory factory) noexcept {
  loopback_factory.store(factory, std::memory_order_release);
}

std::uint64_t job_key_hash(std::string_view key) noexcept {
  std::uint64_t h = 1469598103934665603ULL;
  for (const char ch : key) {
    h ^= static_cast<unsigned char>(ch);
    h *= 1099511628211ULL;
  }
  return h;
}

}  // namespace detail

std::unique_ptr<Device> Device::open(std::string_view uri_text, const DeviceOptions& options) {
  const std::string text = uri_text.empty() ? default_transport_uri() : std::string(uri_text);
  const Uri uri = Uri::parse(text);
  switch (uri.transport) {
    case Transport::shm:
      return detail::open_shm_device(options);
    case Transport::ibverbs:
      return uri.more_rails.empty() ? detail::open_ibverbs_device(uri, options)
                                    : detail::open_rail_device(uri, options);
    case Transport::loopback:
      if (const auto open_loop = detail::loopback_factory.load(std::memory_order_acquire))
        return open_loop(options);
      throw Error(
          "transport 'loop' is tilewire's test transport: it is in the tests' "
          "library (tests/loopback), not in libtilewire_verbs");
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
