// Host rates and the frame floor (see pipeline_floor.hpp).
#include "pipeline_floor.hpp"

#include <algorithm>
#include <cstring>
#include <vector>

#include "tilewire/compositor/depth24.hpp"
#include "tilewire/compositor/kernels.hpp"
#include "tilewire/core/clock.hpp"

namespace tw::bench {

namespace {

// Runs `step` until `seconds` have passed; returns the calls per second.
template <typename F>
double rate_of(F&& step, double seconds) {
  step();  // first touch outside the clock
  const std::int64_t t0 = now_ns();
  std::int64_t calls = 0, t = t0;
  while (t - t0 < static_cast<std::int64_t>(seconds * 1e9)) {
    step();
    ++calls;
    t = now_ns();
  }
  return static_cast<double>(calls) * 1e9 / static_cast<double>(t - t0);
}

}  // namespace

HostRates measure_rates(compositor::Operator op, compositor::PixelFormat format,
                        bool packed_depth) {
  HostRates r;
  constexpr std::size_t kBlock = 64 * 1024, kRegion = 64 * 1024 * 1024;  // far beyond the caches
  {
    std::vector<std::byte> from(kRegion, std::byte{1}), to(kRegion, std::byte{2});
    std::size_t at = 0;
    const double blocks = rate_of(
        [&] {
          std::memcpy(to.data() + at, from.data() + at, kBlock);
          at = (at + kBlock) % kRegion;
        },
        0.2);
    r.copy_gbs = blocks * kBlock / 1e9;
  }
  constexpr std::size_t kPixels = 1280 * 1024;  // a frame out of cache, as compositor_bench
  const std::size_t bpp = compositor::bytes_per_pixel(format);
  std::vector<std::byte> out(kPixels * bpp), dst(kPixels * bpp), src(kPixels * bpp);
  for (std::size_t i = 0; i < src.size(); ++i) {  // translucent enough that nothing is skipped
    src[i] = static_cast<std::byte>((i * 37) & 0x7f);
    dst[i] = static_cast<std::byte>((i * 11) & 0x7f);
  }
  const bool depth = op == compositor::Operator::depth;
  std::vector<float> oz(depth ? kPixels : 0), dz(depth ? kPixels : 0), sz(depth ? kPixels : 0);
  for (std::size_t i = 0; i < sz.size(); ++i) {
    sz[i] = static_cast<float>(i % 7);
    dz[i] = static_cast<float>(i % 5);
  }
  if (depth && packed_depth) {  // upstream and out packed, this rank's pixels as they are
    for (std::size_t i = 0; i < src.size(); i += 4)
      src[i + 3] = std::byte{255};
    std::vector<std::uint32_t> ozr(kPixels), dzr(kPixels);
    std::vector<std::uint16_t> ogb(kPixels), dgb(kPixels);
    std::vector<float> dz24(kPixels);
    for (std::size_t i = 0; i < kPixels; ++i)
      dz24[i] = static_cast<float>(i % 5) / 5.0F;
    (void)compositor::depth24_pack_to(dzr.data(), dgb.data(), nullptr, nullptr,
                                      reinterpret_cast<const std::uint8_t*>(dst.data()),
                                      dz24.data(), kPixels);
    for (std::size_t i = 0; i < kPixels; ++i)
      sz[i] = static_cast<float>(i % 7) / 7.0F;
    const double frames = rate_of(
        [&] {
          (void)compositor::depth24_pack_to(ozr.data(), ogb.data(), dzr.data(), dgb.data(),
                                            reinterpret_cast<const std::uint8_t*>(src.data()),
                                            sz.data(), kPixels);
        },
        0.3);
    r.kernel_mpx = frames * kPixels / 1e6;
    r.kernel = "depth rgb8+z24 packed out of place, 1280x1024";
    return r;
  }
  const double frames = rate_of(
      [&] {
        compositor::composite_to(op, format, out.data(), depth ? oz.data() : nullptr, dst.data(),
                                 depth ? dz.data() : nullptr, src.data(),
                                 depth ? sz.data() : nullptr, kPixels);
      },
      0.3);
  r.kernel_mpx = frames * kPixels / 1e6;
  r.kernel = std::string(compositor::operator_name(op)) + " " +
             std::string(compositor::format_name(format)) + " out of place, 1280x1024";
  return r;
}

Floor floor_of(const std::vector<RankWork>& ranks, const HostRates& rates, int cores) {
  Floor f;
  double total = 0;
  for (std::size_t i = 0; i < ranks.size(); ++i) {
    const RankWork& w = ranks[i];
    const double ms =
        static_cast<double>(w.bytes_received + w.bytes_sent) / (rates.copy_gbs * 1e6) +
        static_cast<double>(w.pixels_composited) / (rates.kernel_mpx * 1e3);
    total += ms;
    if (ms > f.busiest_ms) {
      f.busiest_ms = ms;
      f.busiest_rank = static_cast<int>(i);
    }
  }
  f.shared_ms = total / std::max(1, std::min(cores, static_cast<int>(ranks.size())));
  return f;
}

}  // namespace tw::bench
