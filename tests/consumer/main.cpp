// An out-of-tree program built against the installed package (through
// find_package and through pkg-config): two ranks composite a frame and
// rank 0 checks a pixel against the compositor's own arithmetic.
//   tw-run -n 2 ./tw_consumer
#include <cstdio>
#include <cstring>
#include <vector>

#include "tilewire/compositor/kernels.hpp"
#include "tilewire/tilewire.hpp"

int main() {
  using namespace tw;
  try {
    const BootstrapConfig cfg = BootstrapConfig::from_environment();
    Bootstrap boot(cfg);
    auto device = Device::open("", DeviceOptions{cfg.rank, cfg.job_key});
    PipelineConfig pc;  // under, rgba8; rank 0 shows the VDS
    pc.vds_width = pc.vds_height = 128;
    pc.tile_width = pc.tile_height = 64;
    Pipeline pipe(*device, boot, pc);

    // Rank r: a uniform premultiplied colour over the whole VDS, layer r.
    const auto colour = [](int r) {
      return std::vector<std::uint8_t>{static_cast<std::uint8_t>(40 + 30 * r),
                                       static_cast<std::uint8_t>(90 - 20 * r), 50,
                                       static_cast<std::uint8_t>(120 + 10 * r)};
    };
    const std::vector<std::uint8_t> mine = colour(cfg.rank);
    std::vector<std::uint8_t> rgba(128 * 128 * 4);
    for (std::size_t i = 0; i < rgba.size(); ++i)
      rgba[i] = mine[i % 4];
    SourceImage img;
    img.width = img.height = 128;
    img.color = rgba.data();
    img.layer = cfg.rank;
    const Framebuffer* fb = pipe.composite(img, Deadline::after(std::chrono::seconds(30)));
    boot.barrier();  // every rank's last composite has returned
    if (fb == nullptr) return 0;
    // Front to back: the largest layer first, each next one under it.
    std::vector<std::uint8_t> want = colour(cfg.size - 1);
    for (int r = cfg.size - 2; r >= 0; --r) {
      const std::vector<std::uint8_t> behind = colour(r);
      compositor::composite(Operator::under, PixelFormat::rgba8, want.data(), nullptr,
                            behind.data(), nullptr, 1);
    }
    const auto* got = reinterpret_cast<const std::uint8_t*>(fb->color.data()) + (64 * 128 + 64) * 4;
    if (std::memcmp(got, want.data(), 4) != 0) {
      std::fprintf(stderr, "tw_consumer: pixel (%u, %u, %u, %u), expected (%u, %u, %u, %u)\n",
                   got[0], got[1], got[2], got[3], want[0], want[1], want[2], want[3]);
      return 1;
    }
    std::printf("tw_consumer: %d ranks composited on %s; pixel as expected\n", cfg.size,
                device->describe().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tw_consumer: %s\n", e.what());
    return 1;
  }
  return 0;
}
