// tile_stream: the smallest real use of tilewire's transport, as a renderer
// would link it. Rank 0 streams RGBA8 tiles to rank 1 over a credit-based
// Channel; rank 1 composites each one over its framebuffer with the SIMD
// `over` kernel, and checks that every tile arrived whole and in order
// (exit status 1 if not). Run: tw-run -n 2 examples/tile_stream [tiles]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "tilewire/compositor/kernels.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/mesh.hpp"

namespace {

constexpr std::size_t kTilePixels = 64 * 64;  // 16 KiB of RGBA8 per packet

// Tile t: a half-transparent gradient (premultiplied).
void gradient(std::vector<std::uint8_t>& tile, int t) {
  for (std::size_t i = 0; i < kTilePixels; ++i) {
    tile[4 * i + 0] = static_cast<std::uint8_t>((i + static_cast<std::size_t>(t)) % 129);
    tile[4 * i + 1] = 0;
    tile[4 * i + 2] = static_cast<std::uint8_t>(t % 129);
    tile[4 * i + 3] = 128;
  }
}

}  // namespace

int main(int argc, char** argv) {
  using namespace tw::verbs;
  const int tiles = argc > 1 ? std::atoi(argv[1]) : 256;
  try {
    const BootstrapConfig cfg = BootstrapConfig::from_environment();
    if (cfg.size != 2) {
      std::fprintf(stderr, "tile_stream: run with tw-run -n 2\n");
      return 2;
    }
    Bootstrap boot(cfg);
    auto dev = Device::open("", DeviceOptions{cfg.rank, cfg.job_key});
    auto cq = dev->create_completion_queue(1024);
    Mesh mesh(*dev, *cq, boot, Mesh::all_peers(boot));
    ChannelConfig cc;  // 64 slots of 32 KiB
    ChannelHub hub(*cq);
    const auto deadline = tw::Deadline::after(std::chrono::seconds(30));
    if (cfg.rank == 0) {
      ChannelSender tx(*dev, mesh.to(1), cc);
      tx.connect(boot.alltoall({{}, tx.blob()})[1]);
      hub.attach(tx);
      std::vector<std::uint8_t> tile(4 * kTilePixels);
      for (int t = 0; t < tiles; ++t) {
        gradient(tile, t);
        hub.send(tx, static_cast<std::uint32_t>(t), std::as_bytes(std::span(tile)), deadline);
      }
      boot.barrier();
    } else {
      ChannelReceiver rx(*dev, mesh.to(0), cc);
      rx.connect(boot.alltoall({rx.blob(), {}})[0]);
      hub.attach(rx);
      std::vector<std::uint8_t> framebuffer(4 * kTilePixels, 0), sent(4 * kTilePixels);
      for (int t = 0; t < tiles; ++t) {
        const Message m = hub.receive(rx, deadline);
        // What rank 0 sent, drawn again: the tiles arrive whole and in order.
        gradient(sent, t);
        if (m.tag != static_cast<std::uint32_t>(t) || m.payload.size() != sent.size() ||
            std::memcmp(m.payload.data(), sent.data(), sent.size()) != 0)
          throw tw::Error("tile_stream: tile " + std::to_string(t) + " arrived with tag " +
                          std::to_string(m.tag) + " and other bytes");
        tw::compositor::composite(tw::compositor::Operator::over,
                                  tw::compositor::PixelFormat::rgba8, framebuffer.data(), nullptr,
                                  m.payload.data(), nullptr, m.payload.size() / 4);
        if (rx.release() != Status::ok) throw tw::Error("tile_stream: credit return failed");
      }
      std::printf(
          "tile_stream: composited %d tiles from rank 0 over %s; pixel 0 = (%u, %u, %u, %u)\n",
          tiles, dev->describe().c_str(), framebuffer[0], framebuffer[1], framebuffer[2],
          framebuffer[3]);
      boot.barrier();
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tile_stream: %s\n", e.what());
    return 1;
  }
  return 0;
}
