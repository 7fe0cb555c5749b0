// composite_image: the frame API in its smallest form (the README's example).
// Every rank renders a translucent disc at its own place on a 512x512 VDS,
// hands it to the pipeline at (x, y, layer) and rank 0 writes the composite.
//   tw-run -n 4 examples/composite_image out.png
#include <cmath>
#include <cstdio>
#include <vector>

#include "tilewire/tilewire.hpp"

int main(int argc, char** argv) {
  using namespace tw;
  try {
    const BootstrapConfig cfg = BootstrapConfig::from_environment();
    Bootstrap boot(cfg);
    auto device = Device::open("", DeviceOptions{cfg.rank, cfg.job_key});

    PipelineConfig pc;  // under, rgba8, 256x256 tiles, rank 0 shows the VDS
    pc.vds_width = pc.vds_height = 512;
    Pipeline pipe(*device, boot, pc);  // collective, once
    PngSink png(argc > 1 ? argv[1] : "composite_image.png");
    if (cfg.rank == 0) pipe.add_sink(png);

    // Render: a premultiplied disc of radius 100 in a 200x200 image.
    std::vector<std::uint8_t> rgba(200 * 200 * 4, 0);
    for (int y = 0; y < 200; ++y)
      for (int x = 0; x < 200; ++x) {
        if (std::hypot(x - 99.5, y - 99.5) > 100) continue;
        const int a = 160;
        std::uint8_t* p =
            &rgba[(static_cast<std::size_t>(y) * 200 + static_cast<std::size_t>(x)) * 4];
        p[0] = static_cast<std::uint8_t>(a * ((cfg.rank & 1) ? 1 : 0.2));
        p[1] = static_cast<std::uint8_t>(a * ((cfg.rank & 2) ? 1 : 0.2));
        p[2] = static_cast<std::uint8_t>(a * 0.6);
        p[3] = static_cast<std::uint8_t>(a);
      }
    SourceImage img;
    img.width = img.height = 200;
    img.color = rgba.data();
    img.x = 60 + 70 * cfg.rank;  // overlapping discs along the diagonal
    img.y = 60 + 50 * cfg.rank;
    img.layer = cfg.rank;  // a larger layer is nearer the viewer

    const Framebuffer* fb = pipe.composite(img, Deadline::after(std::chrono::seconds(30)));
    if (fb != nullptr) {
      const auto* c = reinterpret_cast<const std::uint8_t*>(fb->color.data());
      const std::size_t mid = (256 * 512 + 256) * 4;  // the VDS centre
      // The centre in float64: every rank's disc that covers it, nearest first.
      double want[4] = {0, 0, 0, 0};
      for (int r = cfg.size - 1; r >= 0; --r) {
        const int px = 256 - (60 + 70 * r), py = 256 - (60 + 50 * r);
        if (px < 0 || py < 0 || px >= 200 || py >= 200 || std::hypot(px - 99.5, py - 99.5) > 100)
          continue;
        const double a = 160 / 255.0, rgb[3] = {(r & 1) ? 1 : 0.2, (r & 2) ? 1 : 0.2, 0.6};
        const double t = 1 - want[3];
        for (int k = 0; k < 3; ++k)
          want[k] += t * static_cast<std::uint8_t>(160 * rgb[k]) / 255.0;
        want[3] += t * a;
      }
      for (int k = 0; k < 4; ++k)
        if (std::abs(c[mid + k] - want[k] * 255) >= 1) {
          std::fprintf(stderr, "composite_image: centre channel %d is %u, float64 says %.2f\n", k,
                       c[mid + k], want[k] * 255);
          return 1;
        }
      std::printf(
          "composite_image: %d ranks composited on %s into %dx%d; centre pixel (%u, %u, %u, %u); "
          "wrote %s\n",
          cfg.size, device->describe().c_str(), fb->rect.w, fb->rect.h, c[mid], c[mid + 1],
          c[mid + 2], c[mid + 3], png.last_path().c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "composite_image: %s\n", e.what());
    return 1;
  }
  return 0;
}
