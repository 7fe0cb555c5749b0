// An out-of-tree program of the relay, built against the installed package
// (find_package(tilewire COMPONENTS relay) and pkg-config tilewire-relay):
// two ranks composite a frame; rank 0's display sink encodes it and
// publishes it on a relay server, which serves it over WebSocket to a
// second relay pulling from it as a viewer does (tw-relay --upstream).
// Served means received at the far end: the mirror's counters count it.
//   tw-run -n 2 ./tw_consumer_relay
#include <cstdio>
#include <string>
#include <vector>

#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/relay/relay_sink.hpp"
#include "tilewire/relay/upstream.hpp"

int main() {
  using namespace tw;
  try {
    const verbs::BootstrapConfig cfg = verbs::BootstrapConfig::from_environment();
    verbs::Bootstrap boot(cfg);
    auto device = verbs::Device::open("", verbs::DeviceOptions{cfg.rank, cfg.job_key});
    pipeline::PipelineConfig pc;  // rank 0 shows the whole VDS
    pc.vds_width = pc.vds_height = 128;
    pc.tile_width = pc.tile_height = 64;
    pipeline::Pipeline pipe(*device, boot, pc);

    std::unique_ptr<relay::Server> relay, mirror;
    std::unique_ptr<relay::Upstream> pull;
    std::unique_ptr<relay::RelaySink> sink;
    if (cfg.rank == 0) {
      relay = std::make_unique<relay::Server>(relay::ServerOptions{});
      mirror = std::make_unique<relay::Server>(relay::ServerOptions{});
      pull = std::make_unique<relay::Upstream>(
          "ws://127.0.0.1:" + std::to_string(relay->port()) + "/ws?token=" + relay->token(),
          *mirror);
      relay::RelaySinkOptions ro;
      ro.vds_width = pc.vds_width;
      ro.vds_height = pc.vds_height;
      ro.displays = {pipeline::Rect{0, 0, pc.vds_width, pc.vds_height}};
      sink = std::make_unique<relay::RelaySink>(ro, relay.get());
      pipe.add_sink(*sink);
    }
    std::vector<std::uint8_t> rgba(128 * 128 * 4, static_cast<std::uint8_t>(60 + 40 * cfg.rank));
    pipeline::SourceImage img;
    img.width = img.height = 128;
    img.color = rgba.data();
    img.layer = cfg.rank;
    // Frames until the mirror has one: the viewer's connection may come up
    // after the first frame was published (a viewer gets only newer ones).
    // Every rank takes part in each; rank 0 says when to stop.
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    for (std::uint32_t frame = 0;; ++frame) {
      (void)pipe.composite(img, Deadline::after(std::chrono::seconds(30)));
      std::uint8_t more = 0;
      if (cfg.rank == 0) {
        sink->wait_encoded(frame + 1, Deadline::after(std::chrono::seconds(10)));
        more = mirror->counters().published == 0 && !deadline.expired() ? 1 : 0;
      }
      const auto said = boot.allgather({reinterpret_cast<const std::byte*>(&more), 1});
      if (said[0].at(0) == std::byte{0}) break;
    }
    if (cfg.rank == 0) {
      const relay::ServerCounters r = relay->counters(), m = mirror->counters();
      if (m.published == 0) {
        std::fprintf(stderr,
                     "tw_consumer_relay: the mirror got no frame in 30 s (relay: %llu published, "
                     "%llu sent to %d viewers)\n",
                     static_cast<unsigned long long>(r.published),
                     static_cast<unsigned long long>(r.sent), r.viewers);
        return 1;
      }
      std::printf(
          "tw_consumer_relay: %d ranks composited; the relay published %llu frames and "
          "served %llu, the mirror received %llu\n",
          cfg.size, static_cast<unsigned long long>(r.published),
          static_cast<unsigned long long>(r.sent), static_cast<unsigned long long>(m.published));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tw_consumer_relay: %s\n", e.what());
    return 1;
  }
  return 0;
}
