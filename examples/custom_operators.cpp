// custom_operators: two user-defined operators through the frame API (the
// README's "Custom operators"). A volume of Gaussian blobs is cut into slabs
// along the view, one slab per rank, and composited twice:
//  - maximum-intensity projection that keeps the depth of the maximum (a
//    span kernel on RGBA8 with a depth plane; commutative, so the chains
//    follow rank order and no layers are needed);
//  - front to back through a transfer function (a per-pixel functor on
//    RGBA32F): each rank hands in its slab's mean density, the operator maps
//    it to colour and opacity as it composites.
// Rank 0 checks every pixel against the same volume marched in one piece and
// writes both images.
//   tw-run -n 4 examples/custom_operators out
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "tilewire/compositor/user_operator.hpp"
#include "tilewire/pipeline/pipeline.hpp"

namespace {

using tw::compositor::PixelFormat;
using tw::compositor::UserOperator;
using tw::compositor::UserPixel;
using tw::compositor::UserSpan;

constexpr int kSize = 256, kSamples = 96;  // the VDS and the samples along a whole ray

double density(double x, double y, double z) {
  const double blobs[3][4] = {{0.35, 0.4, 0.3, 0.9}, {0.6, 0.55, 0.6, 0.7}, {0.5, 0.3, 0.8, 0.5}};
  double d = 0;
  for (const auto& b : blobs)
    d += b[3] *
         std::exp(-((x - b[0]) * (x - b[0]) + (y - b[1]) * (y - b[1]) + (z - b[2]) * (z - b[2])) /
                  0.02);
  return std::min(d, 1.0);
}
double sample_z(int i) {
  return (i + 0.5) / kSamples;
}
std::uint8_t quantized(int px, int py, int i) {
  return static_cast<std::uint8_t>(
      std::lround(255 * density((px + 0.5) / kSize, (py + 0.5) / kSize, sample_z(i))));
}

// MIP with depth on opaque grey pixels (intensity in R, G and B; background
// is intensity 0): the brighter wins, on a tie the nearer (an order of its
// own, so any order of the stages gives the same pixel).
void mip_depth(const UserSpan& s) {
  const auto* d = static_cast<const std::uint8_t*>(s.dst);
  const auto* x = static_cast<const std::uint8_t*>(s.src);
  auto* o = static_cast<std::uint8_t*>(s.out);
  for (std::size_t i = 0; i < s.n; ++i) {
    const bool src =
        x[4 * i] > d[4 * i] || (x[4 * i] == d[4 * i] && s.src_depth[i] < s.dst_depth[i]);
    std::memcpy(o + 4 * i, (src ? x : d) + 4 * i, 4);
    s.out_depth[i] = src ? s.src_depth[i] : s.dst_depth[i];
  }
}

// The transfer function: density to premultiplied colour and opacity.
std::array<double, 4> transfer(double s) {
  const double a = std::min(1.0, 1.6 * s);
  return {a * (0.3 + 0.7 * s), a * (0.9 - 0.6 * s), a * (1.0 - s), a};
}

int run(const tw::verbs::BootstrapConfig& cfg, const std::string& out) {
  using namespace tw;
  verbs::Bootstrap boot(cfg);
  auto device = verbs::Device::open("", verbs::DeviceOptions{cfg.rank, cfg.job_key});
  const int first = kSamples * cfg.rank / cfg.size, last = kSamples * (cfg.rank + 1) / cfg.size;

  auto mip = std::make_shared<UserOperator>();
  mip->name = "mip_depth";
  mip->formats = {PixelFormat::rgba8};
  mip->commutative = true;
  mip->uses_depth = true;
  mip->kernel = mip_depth;

  auto tf = std::make_shared<UserOperator>();
  tf->name = "transfer_under";
  tf->formats = {PixelFormat::rgba32f};
  tf->order = compositor::UserOrder::front_to_back;
  tf->kernel =
      compositor::per_pixel<float>([](const UserPixel<float>& d, const UserPixel<float>& x) {
        const std::array<double, 4> c = transfer(x.c[0]);
        const float w = x.c[3] * (1 - d.c[3]);  // coverage 0: no sample, nothing added
        UserPixel<float> r = d;
        for (int k = 0; k < 4; ++k)
          r.c[k] += w * static_cast<float>(c[static_cast<std::size_t>(k)]);
        return r;
      });

  // This rank's slab, rendered both ways.
  constexpr std::size_t kPixels = std::size_t{kSize} * kSize;
  std::vector<std::uint8_t> grey(kPixels * 4, 0);
  std::vector<float> depth(kPixels, INFINITY);
  std::vector<float> mean(kPixels * 4, 0.0F);
  for (int py = 0; py < kSize; ++py)
    for (int px = 0; px < kSize; ++px) {
      const std::size_t k = static_cast<std::size_t>(py) * kSize + static_cast<std::size_t>(px);
      int best = -1;
      double sum = 0;
      for (int i = first; i < last; ++i) {
        const std::uint8_t q = quantized(px, py, i);
        if (q > 0 && q > (best < 0 ? 0 : grey[4 * k])) {
          best = i;
          std::memset(&grey[4 * k], q, 3);
          grey[4 * k + 3] = 255;
        }
        sum += density((px + 0.5) / kSize, (py + 0.5) / kSize, sample_z(i));
      }
      if (best >= 0) depth[k] = static_cast<float>(sample_z(best));
      const double m = last > first ? sum / (last - first) : 0;
      if (m > 0.01) mean[4 * k] = static_cast<float>(m), mean[4 * k + 3] = 1.0F;
    }

  pipeline::PipelineConfig pc;  // rank 0 shows the VDS
  pc.vds_width = pc.vds_height = kSize;
  pc.user_operator = mip;
  pipeline::Pipeline mip_pipe(*device, boot, pc);
  pc.user_operator = tf;
  pc.format = PixelFormat::rgba32f;
  pipeline::Pipeline tf_pipe(*device, boot, pc);
  pipeline::PngSink mip_png(out + "-mip.png"), tf_png(out + "-transfer.png");
  if (cfg.rank == 0) {
    mip_pipe.add_sink(mip_png);
    tf_pipe.add_sink(tf_png);
  }

  pipeline::SourceImage img;  // the whole VDS: every slab covers it
  img.width = img.height = kSize;
  img.color = grey.data();
  img.depth = depth.data();
  const pipeline::Framebuffer* m =
      mip_pipe.composite(img, Deadline::after(std::chrono::seconds(60)));
  img.format = PixelFormat::rgba32f;
  img.color = mean.data();
  img.depth = nullptr;
  img.layer = cfg.size - 1 - cfg.rank;  // the first slab is nearest the viewer
  const pipeline::Framebuffer* t =
      tf_pipe.composite(img, Deadline::after(std::chrono::seconds(60)));
  boot.barrier();  // every rank's frames are done before the pipelines close
  if (m == nullptr) return 0;

  // The whole ray in one piece: the brightest sample, the nearest of equals;
  // and the slabs' means through the transfer function, front to back.
  long wrong_mip = 0;
  double worst_tf = 0;
  for (int py = 0; py < kSize; ++py)
    for (int px = 0; px < kSize; ++px) {
      const std::size_t k = static_cast<std::size_t>(py) * kSize + static_cast<std::size_t>(px);
      int best = 0;
      float z = INFINITY;
      for (int i = 0; i < kSamples; ++i)
        if (const int q = quantized(px, py, i); q > best)
          best = q, z = static_cast<float>(sample_z(i));
      const auto* got = reinterpret_cast<const std::uint8_t*>(m->color.data()) + 4 * k;
      if (got[0] != best || got[3] != (best > 0 ? 255 : 0) || m->depth[k] != z) ++wrong_mip;
      double acc[4] = {0, 0, 0, 0};
      for (int r = 0; r < cfg.size; ++r) {
        const int a = kSamples * r / cfg.size, b = kSamples * (r + 1) / cfg.size;
        double sum = 0;
        for (int i = a; i < b; ++i)
          sum += density((px + 0.5) / kSize, (py + 0.5) / kSize, sample_z(i));
        const double mean_r = b > a ? sum / (b - a) : 0;
        if (mean_r <= 0.01) continue;  // the slab handed in no sample here
        const std::array<double, 4> c = transfer(static_cast<float>(mean_r));
        const double w = 1 - acc[3];
        for (int ch = 0; ch < 4; ++ch)
          acc[ch] += w * c[static_cast<std::size_t>(ch)];
      }
      const auto* f = reinterpret_cast<const float*>(t->color.data()) + 4 * k;
      for (int ch = 0; ch < 4; ++ch)
        worst_tf = std::max(worst_tf, std::abs(f[ch] - acc[ch]));
    }
  std::printf(
      "custom_operators: %d slabs on %s; mip_depth: %ld of %d pixels differ from the whole "
      "ray; transfer_under: largest error %.2e against float64; wrote %s and %s\n",
      cfg.size, device->describe().c_str(), wrong_mip, kSize * kSize, worst_tf,
      mip_png.last_path().c_str(), tf_png.last_path().c_str());
  return wrong_mip == 0 && worst_tf < 1e-5 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(tw::verbs::BootstrapConfig::from_environment(),
               argc > 1 ? argv[1] : "custom_operators");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "custom_operators: %s\n", e.what());
    return 1;
  }
}
