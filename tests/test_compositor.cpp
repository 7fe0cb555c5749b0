// Compositor arithmetic on hard cases: exhaustive RGBA8 over, SIMD == scalar
// on every tail, long nearly transparent chains per format against the
// float64 reference and the derived bounds, invalid premultiplied input,
// depth ties and NaN/inf, denormals, associativity, format choice.
#include <gtest/gtest.h>
#include <xmmintrin.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "tilewire/compositor/convert.hpp"
#include "tilewire/compositor/detail/kernels.hpp"
#include "tilewire/compositor/precision.hpp"
#include "tilewire/compositor/reference.hpp"
#include "tilewire/compositor/simd.hpp"
#include "tilewire/compositor/sparse.hpp"

namespace tw::compositor {
namespace {

using Rgba8Kernel = void (*)(std::uint8_t*, const std::uint8_t*, std::size_t, KernelLevel) noexcept;

// Every level this CPU can run (not only the one best_kernel_level picks).
std::vector<KernelLevel> levels_here() {
  return runnable_kernel_levels();
}

// Every (source, alpha, destination) triple, in all four channels, on every
// level: `over` is the exactly rounded s + d (255 - a_s) / 255 and `under`
// the exactly rounded d + s (255 - a_d) / 255, saturated.
void expect_exactly_rounded(Operator op) {
  std::vector<std::uint8_t> src(4 * 65536), dst(4 * 65536), out(4 * 65536);
  double max_err = 0;
  for (int s = 0; s < 256; ++s) {
    // Pixel i = (a, d): over takes its alpha from the source, under from
    // the destination; the other side's alpha channel is `s` or `d`.
    for (int i = 0; i < 65536; ++i) {
      const int a = i >> 8, d = i & 255;
      for (int c = 0; c < 3; ++c) {
        src[4 * i + c] = static_cast<std::uint8_t>(s);
        dst[4 * i + c] = static_cast<std::uint8_t>(d);
      }
      src[4 * i + 3] = static_cast<std::uint8_t>(op == Operator::over ? a : s);
      dst[4 * i + 3] = static_cast<std::uint8_t>(op == Operator::over ? d : a);
    }
    for (KernelLevel l : levels_here()) {
      out = dst;
      (op == Operator::over ? over_rgba8 : under_rgba8)(out.data(), src.data(), 65536, l);
      for (int i = 0; i < 65536; ++i) {
        const int a = i >> 8;
        for (int c = 0; c < 4; ++c) {
          const double sv = src[4 * i + c], dv = dst[4 * i + c];
          const double exact =
              op == Operator::over ? sv + dv * (255.0 - a) / 255.0 : dv + sv * (255.0 - a) / 255.0;
          const int want = static_cast<int>(std::min(255.0, std::round(exact)));
          ASSERT_EQ(out[4 * i + c], want)
              << operator_name(op) << " channel " << c << " s=" << sv << " a=" << a << " d=" << dv
              << " level " << kernel_level_name(l);
          if (exact <= 255.0) max_err = std::max(max_err, std::abs(out[4 * i + c] - exact));
        }
      }
    }
  }
  EXPECT_LT(max_err, 0.5);
  ::testing::Test::RecordProperty("max_error_lsb", std::to_string(max_err));
}

TEST(CompositorRgba8, OverIsExactlyRoundedForEveryTriple) {
  expect_exactly_rounded(Operator::over);
}

TEST(CompositorRgba8, UnderIsExactlyRoundedForEveryTriple) {
  expect_exactly_rounded(Operator::under);
}

// SIMD equals scalar for every operator, every tail 0..63, unaligned, and
// never writes past the end.
TEST(CompositorRgba8, SimdEqualsScalarOnEveryTailUnaligned) {
  std::mt19937 rng(7);
  const Rgba8Kernel kernels[] = {over_rgba8, under_rgba8, max_rgba8, add_rgba8};
  for (Rgba8Kernel k : kernels) {
    for (std::size_t n = 0; n < 64; ++n) {
      for (std::size_t misalign = 0; misalign < 4; ++misalign) {
        std::vector<std::uint8_t> s(4 * n + 64), d(4 * n + 64);
        for (auto& b : s)
          b = static_cast<std::uint8_t>(rng());
        for (auto& b : d)
          b = static_cast<std::uint8_t>(rng());
        // A sprinkling of opaque destination pixels for under's early exit.
        for (std::size_t i = 0; i < n; i += 3)
          d[misalign + 4 * i + 3] = 255;
        std::vector<std::uint8_t> want = d;
        k(want.data() + misalign, s.data() + misalign, n, KernelLevel::scalar);
        for (KernelLevel l : levels_here()) {
          std::vector<std::uint8_t> got = d;
          k(got.data() + misalign, s.data() + misalign, n, l);
          ASSERT_EQ(got, want) << "n=" << n << " misalign=" << misalign << " level "
                               << kernel_level_name(l);
        }
      }
    }
  }
}

// Out of place (out = op(dst, src), out distinct from dst) gives the same
// bytes as in place, on every level, tail length and misalignment; dst is
// left untouched.
TEST(CompositorRgba8, OutOfPlaceEqualsInPlace) {
  using ToKernel = void (*)(std::uint8_t*, const std::uint8_t*, const std::uint8_t*, std::size_t,
                            KernelLevel) noexcept;
  const Rgba8Kernel in_place[] = {over_rgba8, under_rgba8, max_rgba8, add_rgba8};
  const ToKernel to[] = {over_rgba8_to, under_rgba8_to, max_rgba8_to, add_rgba8_to};
  std::mt19937 rng(11);
  for (int k = 0; k < 4; ++k)
    for (std::size_t n : {0, 1, 7, 15, 16, 17, 31, 33, 63, 64, 257}) {
      const std::size_t misalign = n % 4;
      std::vector<std::uint8_t> s(4 * n + 8), d(4 * n + 8);
      for (auto& b : s)
        b = static_cast<std::uint8_t>(rng());
      for (auto& b : d)
        b = static_cast<std::uint8_t>(rng());
      for (std::size_t i = 0; i < n; i += 2)
        d[misalign + 4 * i + 3] = 255;  // opaque runs for under
      for (std::size_t i = 0; i + 16 <= n; i += 40)
        for (std::size_t j = 0; j < 16; ++j)
          d[misalign + 4 * (i + j) + 3] = 255;
      std::vector<std::uint8_t> want = d;
      in_place[k](want.data() + misalign, s.data() + misalign, n, KernelLevel::scalar);
      for (KernelLevel l : levels_here()) {
        std::vector<std::uint8_t> out(d.size(), 0xAB), dst = d;
        to[k](out.data() + misalign, dst.data() + misalign, s.data() + misalign, n, l);
        ASSERT_TRUE(std::equal(want.begin() + static_cast<std::ptrdiff_t>(misalign),
                               want.begin() + static_cast<std::ptrdiff_t>(misalign + 4 * n),
                               out.begin() + static_cast<std::ptrdiff_t>(misalign)))
            << "kernel " << k << " n=" << n << " level " << kernel_level_name(l);
        ASSERT_EQ(dst, d) << "the out-of-place kernel wrote its input";
      }
    }
}

// The run-time dispatch reaches every (operator, format) pair and its out of
// place form agrees with copying and compositing in place.
TEST(CompositorDispatch, CompositeToEqualsCopyThenComposite) {
  std::mt19937 rng(5);
  const Operator ops[] = {Operator::over, Operator::under, Operator::depth, Operator::max,
                          Operator::add};
  const PixelFormat fmts[] = {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f};
  constexpr std::size_t n = 77;
  for (Operator op : ops)
    for (PixelFormat f : fmts) {
      const std::size_t bytes = n * bytes_per_pixel(f);
      std::vector<std::uint8_t> s(bytes), d(bytes);
      for (auto& b : s)
        b = static_cast<std::uint8_t>(rng() & 0x3F);  // small floats, valid ints
      for (auto& b : d)
        b = static_cast<std::uint8_t>(rng() & 0x3F);
      std::vector<float> sz(n), dz(n);
      for (std::size_t i = 0; i < n; ++i)
        sz[i] = static_cast<float>(rng() % 4), dz[i] = static_cast<float>(rng() % 4);
      std::vector<std::uint8_t> want = d;
      std::vector<float> want_z = dz;
      composite(op, f, want.data(), want_z.data(), s.data(), sz.data(), n);
      std::vector<std::uint8_t> out(bytes);
      std::vector<float> out_z(n);
      composite_to(op, f, out.data(), out_z.data(), d.data(), dz.data(), s.data(), sz.data(), n);
      EXPECT_EQ(out, want) << operator_name(op) << " " << format_name(f);
      if (op == Operator::depth) {
        EXPECT_EQ(out_z, want_z) << format_name(f);
      } else {
        EXPECT_NE(want, d) << "the kernel did nothing: " << operator_name(op);
      }
    }
}

TEST(Sparse, BoundingBoxRunsAndTransparency) {
  constexpr int w = 40, h = 30;
  std::vector<std::uint8_t> img(static_cast<std::size_t>(w * h * 4), 0);
  EXPECT_TRUE(
      active_bounds(Operator::over, PixelFormat::rgba8, img.data(), nullptr, w, h, w * 4).empty());
  EXPECT_TRUE(is_transparent(PixelFormat::rgba8, img.data(), w * h));
  // Two pixels: alpha-only at (3, 5); colour with alpha 0 (still active) at (30, 21).
  img[(5 * w + 3) * 4 + 3] = 1;
  img[(21 * w + 30) * 4 + 0] = 9;
  const Bounds b =
      active_bounds(Operator::over, PixelFormat::rgba8, img.data(), nullptr, w, h, w * 4);
  EXPECT_EQ(b.x0, 3);
  EXPECT_EQ(b.y0, 5);
  EXPECT_EQ(b.x1, 31);
  EXPECT_EQ(b.y1, 22);
  EXPECT_FALSE(is_transparent(PixelFormat::rgba8, img.data(), w * h));
  // Runs in row 21 after adding pixels 10..12.
  for (int x = 10; x < 13; ++x)
    img[(21 * w + x) * 4 + 3] = 200;
  compositor::Run runs[4];
  const std::size_t nr = active_runs(PixelFormat::rgba8, img.data() + 21 * w * 4, w, runs);
  ASSERT_EQ(nr, 2U);
  EXPECT_EQ(runs[0].begin, 10U);
  EXPECT_EQ(runs[0].end, 13U);
  EXPECT_EQ(runs[1].begin, 30U);
  EXPECT_EQ(runs[1].end, 31U);
  // Depth: only depth below +inf is active, whatever the colour.
  std::vector<float> z(static_cast<std::size_t>(w * h), INFINITY);
  z[7 * w + 2] = NAN;
  EXPECT_TRUE(active_bounds(Operator::depth, PixelFormat::rgba8, img.data(), z.data(), w, h, w * 4)
                  .empty());
  z[8 * w + 39] = 0.5F;
  const Bounds bz =
      active_bounds(Operator::depth, PixelFormat::rgba8, img.data(), z.data(), w, h, w * 4);
  EXPECT_EQ(bz.x0, 39);
  EXPECT_EQ(bz.y0, 8);
  EXPECT_EQ(bz.width(), 1);
  EXPECT_EQ(bz.height(), 1);
}

// mul_un16 in 32-bit arithmetic is exactly rounded (checked on every y for a
// spread of x, including the extremes), and the AVX2 RGBA16 kernels equal a
// scalar loop of it on every tail length and misalignment.
TEST(CompositorRgba16, ExactProductsAndSimdEqualsScalar) {
  for (std::uint32_t x : {0U, 1U, 2U, 255U, 256U, 32767U, 32768U, 40000U, 65534U, 65535U})
    for (std::uint32_t y = 0; y <= 65535; ++y)
      ASSERT_EQ(mul_un16(x, y),
                static_cast<std::uint32_t>(std::floor(x * double(y) / 65535.0 + 0.5)))
          << x << " * " << y;
  // The SIMD product on every multiplier for the same spread: over with a
  // colourless source of alpha a leaves mul_un16(dst, 65535 - a) in the colour.
  {
    const std::uint32_t xs[] = {0U, 1U, 2U, 255U, 256U, 32767U, 32768U, 40000U, 65534U, 65535U};
    std::vector<std::uint16_t> d(4 * 65536), s(4 * 65536, 0);
    for (std::uint32_t x : xs) {
      for (std::uint32_t a = 0; a <= 65535; ++a) {
        for (int c = 0; c < 4; ++c)
          d[4 * a + static_cast<std::size_t>(c)] = static_cast<std::uint16_t>(x);
        s[4 * a + 3] = static_cast<std::uint16_t>(a);
      }
      over_rgba16(d.data(), s.data(), 65536);
      for (std::uint32_t a = 0; a <= 65535; ++a)
        ASSERT_EQ(d[4 * a], mul_un16(x, 65535U - a)) << x << " * " << (65535U - a);
    }
  }
  std::mt19937 rng(3);
  for (int op = 0; op < 2; ++op)
    for (std::size_t n = 0; n < 20; ++n)
      for (std::size_t mis = 0; mis < 2; ++mis) {
        std::vector<std::uint16_t> s(4 * n + 8), d(4 * n + 8);
        for (auto& v : s)
          v = static_cast<std::uint16_t>(rng() % 3 == 0 ? 65535 : rng());
        for (auto& v : d)
          v = static_cast<std::uint16_t>(rng() % 3 == 0 ? 65535 : rng());
        for (std::size_t i = 0; i + 4 <= n; i += 8)  // whole opaque groups for under's skip
          for (std::size_t j = 0; j < 4; ++j)
            d[mis + 4 * (i + j) + 3] = 65535;
        std::vector<std::uint16_t> want = d, got = d;
        for (std::size_t i = 0; i < n; ++i) {
          std::uint16_t* w = want.data() + mis + 4 * i;
          const std::uint16_t* sp = s.data() + mis + 4 * i;
          const std::uint32_t inv = 65535U - (op == 0 ? sp[3] : w[3]);
          for (int c = 0; c < 4; ++c) {
            const std::uint32_t v =
                op == 0 ? sp[c] + mul_un16(w[c], inv) : w[c] + mul_un16(sp[c], inv);
            w[c] = static_cast<std::uint16_t>(v > 65535U ? 65535U : v);
          }
        }
        (op == 0 ? over_rgba16 : under_rgba16)(got.data() + mis, s.data() + mis, n);
        ASSERT_EQ(got, want) << (op == 0 ? "over" : "under") << " n=" << n << " misalign=" << mis;
      }
}

// max and add for RGBA16 and RGBA32F, and RGBA32F under, against formulas
// written here: max per channel, add saturated at the format's maximum, under
// as d + s * (1 - a_d) in float32 (one rounding of each operation), clamped
// at 1.
TEST(CompositorWide, MaxAddAndUnderAgainstAReference) {
  std::mt19937 rng(21);
  constexpr std::size_t n = 1000;
  std::vector<std::uint16_t> s16(4 * n), d16(4 * n);
  std::vector<float> s32(4 * n), d32(4 * n);
  for (std::size_t i = 0; i < 4 * n; ++i) {
    s16[i] = static_cast<std::uint16_t>(rng() % 4 == 0 ? 65535 : rng());
    d16[i] = static_cast<std::uint16_t>(rng() % 4 == 0 ? 0 : rng());
    s32[i] = static_cast<float>(rng() % 100001) / 100000.0F;
    d32[i] = static_cast<float>(rng() % 100001) / 100000.0F;
  }
  for (Operator op : {Operator::max, Operator::add}) {
    std::vector<std::uint16_t> g16 = d16;
    std::vector<float> g32 = d32;
    composite(op, PixelFormat::rgba16, g16.data(), nullptr, s16.data(), nullptr, n);
    composite(op, PixelFormat::rgba32f, g32.data(), nullptr, s32.data(), nullptr, n);
    for (std::size_t i = 0; i < 4 * n; ++i) {
      const std::uint32_t w16 = op == Operator::max
                                    ? std::max(s16[i], d16[i])
                                    : std::min<std::uint32_t>(65535U, s16[i] + d16[i]);
      const float w32 =
          op == Operator::max ? std::max(s32[i], d32[i]) : std::min(1.0F, s32[i] + d32[i]);
      ASSERT_EQ(g16[i], w16) << operator_name(op) << " rgba16 value " << i;
      ASSERT_EQ(g32[i], w32) << operator_name(op) << " rgba32f value " << i;
    }
  }
  std::vector<float> g = d32;
  under_rgba32f(g.data(), s32.data(), n);
  for (std::size_t p = 0; p < n; ++p) {
    const float inv = 1.0F - d32[4 * p + 3];
    for (std::size_t c = 0; c < 4; ++c) {
      const float prod = s32[4 * p + c] * inv;
      const float want = std::min(1.0F, d32[4 * p + c] + prod);
      ASSERT_EQ(g[4 * p + c], want) << "rgba32f under pixel " << p << " channel " << c;
    }
  }
}

// The SIMD float kernels (2 pixels per step) and their scalar tails (one
// pixel at a time) give the same bits, including sums that saturate at 1.
TEST(CompositorFloat, SimdEqualsScalarTail) {
  std::mt19937 rng(9);
  constexpr std::size_t n = 37;
  for (int op = 0; op < 2; ++op) {
    std::vector<float> s(4 * n), d(4 * n);
    for (auto& v : s)
      v = static_cast<float>(rng() % 100000) / 70000.0F;  // some above 1: invalid on purpose
    for (auto& v : d)
      v = static_cast<float>(rng() % 100000) / 99999.0F;
    std::vector<float> bulk = d, one = d;
    (op == 0 ? over_rgba32f : under_rgba32f)(bulk.data(), s.data(), n);
    for (std::size_t i = 0; i < n; ++i)
      (op == 0 ? over_rgba32f : under_rgba32f)(one.data() + 4 * i, s.data() + 4 * i, 1);
    EXPECT_EQ(std::memcmp(bulk.data(), one.data(), bulk.size() * sizeof(float)), 0)
        << (op == 0 ? "over" : "under");
    EXPECT_LE(*std::max_element(bulk.begin(), bulk.end()), 1.0F);
  }
}

template <typename T>
T quantize(double v, PixelFormat f) {
  if (f == PixelFormat::rgba8) return static_cast<T>(std::lround(v * 255.0));
  if (f == PixelFormat::rgba16) return static_cast<T>(std::lround(v * 65535.0));
  return static_cast<T>(v);
}

// 256 nearly transparent layers (alpha 1..3 of 255, colour <= alpha) blended
// in order: the error against float64 stays within the derived bound for
// every format, and RGBA16 stays under 1 LSB at 8-bit output.
template <typename T>
ErrorStats chain_error(PixelFormat f, int layers, std::size_t pixels,
                       double* rgba16_at_8bit = nullptr) {
  std::mt19937 rng(11);
  std::vector<T> acc(4 * pixels, T{0});
  std::vector<double> ref(4 * pixels, 0.0);
  std::vector<T> layer(4 * pixels);
  for (int k = 0; k < layers; ++k) {
    for (std::size_t i = 0; i < pixels; ++i) {
      const double a = (1 + rng() % 3) / 255.0;
      for (int c = 0; c < 3; ++c)
        layer[4 * i + c] = quantize<T>(a * (rng() % 1001) / 1000.0, f);
      layer[4 * i + 3] = quantize<T>(a, f);
    }
    const std::vector<double> ld = to_double(f, layer.data(), pixels);
    reference_composite(Operator::over, ref.data(), ld.data(), pixels);
    if constexpr (std::is_same_v<T, std::uint8_t>) over_rgba8(acc.data(), layer.data(), pixels);
    if constexpr (std::is_same_v<T, std::uint16_t>) over_rgba16(acc.data(), layer.data(), pixels);
    if constexpr (std::is_same_v<T, float>) over_rgba32f(acc.data(), layer.data(), pixels);
  }
  if (rgba16_at_8bit != nullptr) {  // the intermediate rounded once to 8 bits
    std::vector<std::uint8_t> out8(4 * pixels);
    convert_pixels(f, PixelFormat::rgba8, acc.data(), out8.data(), pixels);
    *rgba16_at_8bit = compare(PixelFormat::rgba8, out8.data(), ref.data(), pixels).max_lsb;
  }
  return compare(f, acc.data(), ref.data(), pixels);
}

TEST(CompositorChain, NearlyTransparent256LayersStayWithinTheBound) {
  constexpr int kLayers = 256;
  constexpr std::size_t kPixels = 4096;
  const ErrorStats e8 = chain_error<std::uint8_t>(PixelFormat::rgba8, kLayers, kPixels);
  double at8 = 0;
  const ErrorStats e16 = chain_error<std::uint16_t>(PixelFormat::rgba16, kLayers, kPixels, &at8);
  double at8_32 = 0;
  const ErrorStats e32 = chain_error<float>(PixelFormat::rgba32f, kLayers, kPixels, &at8_32);
  EXPECT_LE(e8.max_lsb, error_bound_lsb(Operator::over, PixelFormat::rgba8, kLayers));
  EXPECT_LE(e16.max_lsb, error_bound_lsb(Operator::over, PixelFormat::rgba16, kLayers));
  EXPECT_LE(e32.max_lsb, error_bound_lsb(Operator::over, PixelFormat::rgba32f, kLayers));
  EXPECT_LT(at8, 1.0) << "RGBA16 at 8-bit output";
  // What the pipeline's default budget picks for 256 layers: an RGBA32F
  // intermediate rounded once to RGBA8, within its mixed bound (< 0.55 LSB).
  EXPECT_LE(at8_32, mixed_error_bound_lsb(Operator::over, PixelFormat::rgba8, PixelFormat::rgba32f,
                                          kLayers));
  EXPECT_EQ(choose_intermediate(Operator::over, PixelFormat::rgba8, kLayers, 0.55).intermediate,
            PixelFormat::rgba32f);
  EXPECT_LT(e16.max_lsb, e8.max_lsb);  // the wider format is the more accurate, as it must be
  std::printf(
      "256-layer chain, max/mean LSB: rgba8 %.2f/%.2f  rgba16 %.4f/%.4f (8-bit out %.3f)  rgba32f "
      "%.6f/%.6f (8-bit out %.3f)\n",
      e8.max_lsb, e8.mean_lsb, e16.max_lsb, e16.mean_lsb, at8, e32.max_lsb, e32.mean_lsb, at8_32);
}

TEST(CompositorRgba8, InvalidAndEdgeAlphasHaveDefinedResults) {
  for (KernelLevel l : levels_here()) {
    // Alpha 0 with colour (not premultiplied-valid): the colour adds, saturating.
    std::uint8_t d[4] = {200, 10, 0, 100};
    const std::uint8_t s[4] = {100, 20, 0, 0};
    over_rgba8(d, s, 1, l);
    EXPECT_EQ(d[0], 255);
    EXPECT_EQ(d[1], 30);
    EXPECT_EQ(d[3], 100);
    // Alpha 255: the source replaces the destination exactly.
    std::uint8_t d2[4] = {1, 2, 3, 4};
    const std::uint8_t s2[4] = {9, 8, 7, 255};
    over_rgba8(d2, s2, 1, l);
    EXPECT_EQ(std::memcmp(d2, s2, 4), 0);
    // Alpha 254: the destination shows through at 1/255.
    std::uint8_t d3[4] = {255, 255, 255, 255};
    const std::uint8_t s3[4] = {0, 0, 0, 254};
    over_rgba8(d3, s3, 1, l);
    EXPECT_EQ(d3[0], 1);
    EXPECT_EQ(d3[3], 255);
    // Under on an opaque destination leaves it untouched whatever is behind.
    std::uint8_t d4[4] = {10, 20, 30, 255};
    const std::uint8_t s4[4] = {255, 255, 255, 255};
    under_rgba8(d4, s4, 1, l);
    EXPECT_EQ(d4[0], 10);
  }
  // A coloured background under a half-transparent front pixel.
  std::uint8_t front[4] = {64, 0, 0, 128};
  const std::uint8_t background[4] = {0, 0, 200, 255};
  under_rgba8(front, background, 1);
  EXPECT_EQ(front[2], mul_un8(200, 127));
  EXPECT_EQ(front[3], 255);
}

TEST(CompositorDepth, TiesNanAndInfinity) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // dst depth, src depth, whether src wins
  const struct {
    float dz, sz;
    bool src_wins;
  } cases[] = {{1.0F, 0.5F, true}, {0.5F, 1.0F, false}, {0.5F, 0.5F, false}, {nan, 0.5F, true},
               {0.5F, nan, false}, {nan, nan, false},   {inf, 3.0F, true},   {inf, inf, false},
               {2.0F, inf, false}, {-0.0F, 0.0F, false}};
  for (const auto& c : cases) {
    std::uint8_t d[4] = {1, 1, 1, 1};
    const std::uint8_t s[4] = {9, 9, 9, 9};
    float dz = c.dz;
    depth_rgba8(d, &dz, s, &c.sz, 1);
    EXPECT_EQ(d[0] == 9, c.src_wins) << "dst depth " << c.dz << " src depth " << c.sz;
    float fd[4] = {0.1F, 0.1F, 0.1F, 0.1F};
    const float fs[4] = {0.9F, 0.9F, 0.9F, 0.9F};
    float fdz = c.dz;
    depth_rgba32f(fd, &fdz, fs, &c.sz, 1);
    EXPECT_EQ(fd[0] == 0.9F, c.src_wins);
  }
  // The same cases side by side, 3 x 10 + 3 pixels, so the SIMD body and its
  // tail both see every one of them.
  constexpr std::size_t n = 33, k = sizeof(cases) / sizeof(cases[0]);
  std::vector<std::uint8_t> d(4 * n, 1), s(4 * n, 9);
  std::vector<float> dz(n), sz(n);
  for (std::size_t i = 0; i < n; ++i)
    dz[i] = cases[i % k].dz, sz[i] = cases[i % k].sz;
  depth_rgba8(d.data(), dz.data(), s.data(), sz.data(), n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& c = cases[i % k];
    EXPECT_EQ(d[4 * i] == 9 && d[4 * i + 3] == 9, c.src_wins)
        << "pixel " << i << ": dst " << c.dz << " src " << c.sz;
    const float want = c.src_wins ? c.sz : c.dz;
    EXPECT_TRUE(std::memcmp(&dz[i], &want, 4) == 0) << "pixel " << i;
  }
  // Out of place in one pass: the same winners into a third buffer, the
  // inputs untouched; with no destination, against background (0, +inf).
  {
    std::vector<std::uint8_t> d0(4 * n, 1), o(4 * n), o_bg(4 * n);
    std::vector<float> dz0(n), oz(n), oz_bg(n);
    for (std::size_t i = 0; i < n; ++i)
      dz0[i] = cases[i % k].dz;
    const auto d_in = d0;
    const auto dz_in = dz0;
    depth_rgba8_to(o.data(), oz.data(), d0.data(), dz0.data(), s.data(), sz.data(), n);
    depth_rgba8_to(o_bg.data(), oz_bg.data(), nullptr, nullptr, s.data(), sz.data(), n);
    EXPECT_EQ(d0, d_in);
    EXPECT_TRUE(std::memcmp(dz0.data(), dz_in.data(), n * sizeof(float)) == 0);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& c = cases[i % k];
      EXPECT_EQ(o[4 * i] == 9 && o[4 * i + 3] == 9, c.src_wins) << "to, pixel " << i;
      const float want = c.src_wins ? c.sz : c.dz;
      EXPECT_TRUE(std::memcmp(&oz[i], &want, 4) == 0) << "to, pixel " << i;
      const bool bg_wins = c.sz < inf;  // NaN and +inf never beat the background
      EXPECT_EQ(o_bg[4 * i], bg_wins ? 9 : 0) << "background, pixel " << i;
      EXPECT_EQ(oz_bg[i], bg_wins ? c.sz : inf) << "background, pixel " << i;
    }
  }
  // And the wide formats' SIMD depth kernels.
  std::vector<std::uint16_t> d16(4 * n, 1), s16(4 * n, 9);
  std::vector<float> d32(4 * n, 0.1F), s32(4 * n, 0.9F), z16(n), z32(n);
  for (std::size_t i = 0; i < n; ++i)
    z16[i] = z32[i] = cases[i % k].dz;
  depth_rgba16(d16.data(), z16.data(), s16.data(), sz.data(), n);
  depth_rgba32f(d32.data(), z32.data(), s32.data(), sz.data(), n);
  for (std::size_t i = 0; i < n; ++i) {
    const bool wins = cases[i % k].src_wins;
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(d16[4 * i + static_cast<std::size_t>(c)] == 9, wins) << "rgba16 pixel " << i;
      EXPECT_EQ(d32[4 * i + static_cast<std::size_t>(c)] == 0.9F, wins) << "rgba32f pixel " << i;
    }
    EXPECT_TRUE(std::memcmp(&z16[i], &dz[i], 4) == 0 && std::memcmp(&z32[i], &dz[i], 4) == 0)
        << "pixel " << i;
  }
}

TEST(CompositorFloat, DenormalInputsCompositeToExactZero) {
  constexpr std::size_t n = 1024;
  std::vector<float> d(4 * n), s(4 * n);
  for (std::size_t i = 0; i < 4 * n; ++i) {
    d[i] = std::numeric_limits<float>::denorm_min() * static_cast<float>(i % 97 + 1);
    s[i] = (i % 4 == 3) ? 1e-39F : 5e-40F;
  }
  std::vector<double> ref = to_double(PixelFormat::rgba32f, d.data(), n);
  const std::vector<double> sd = to_double(PixelFormat::rgba32f, s.data(), n);
  reference_composite(Operator::over, ref.data(), sd.data(), n);
  over_rgba32f(d.data(), s.data(), n);
  // Every input is a denormal, which the kernels count as zero (DAZ): the
  // result is exactly zero, and within 1e-36 LSB of the float64 result.
  for (float v : d)
    ASSERT_EQ(v, 0.0F);
  EXPECT_LE(compare(PixelFormat::rgba32f, d.data(), ref.data(), n).max_lsb, 1e-30);
}

// Documented behaviour: the RGBA32F kernels count denormal inputs as zero and
// flush denormal results (FTZ and DAZ for the call, so no microcode assists),
// in the SIMD body and the scalar tail alike, and the caller's MXCSR is back
// afterwards.
TEST(CompositorFloat, DenormalsCountAsZeroAndTheCallersModeIsKept) {
  constexpr std::size_t n = 37;  // SIMD pairs and a scalar tail
  const float tiny = std::numeric_limits<float>::denorm_min() * 1000.0F;
  const unsigned before = _mm_getcsr();
  for (Operator op : {Operator::over, Operator::under, Operator::add}) {
    std::vector<float> d(4 * n, tiny), s(4 * n, 0.0F);
    for (std::size_t i = 0; i < n; i += 3)
      d[4 * i] = 0.25F;  // normal values pass through unchanged
    composite(op, PixelFormat::rgba32f, d.data(), nullptr, s.data(), nullptr, n);
    for (std::size_t i = 0; i < 4 * n; ++i) {
      const float want = (i % 12 == 0) ? 0.25F : 0.0F;
      ASSERT_EQ(d[i], want) << "op " << static_cast<int>(op) << " value " << i;
    }
  }
  EXPECT_EQ(_mm_getcsr(), before);
}

// (a over b) over c against a over (b over c): a tree grouping and the
// pipeline's sequential grouping differ by a bounded amount.
TEST(CompositorAssociativity, TreeAndSequentialGroupingsAgreeWithinBounds) {
  std::mt19937 rng(3);
  int max8 = 0;
  double max32 = 0;
  for (int t = 0; t < 200000; ++t) {
    std::uint8_t p[3][4];
    float f[3][4];
    for (auto& px : p) {
      px[3] = static_cast<std::uint8_t>(rng());
      for (int c = 0; c < 3; ++c)
        px[c] = static_cast<std::uint8_t>(px[3] == 0 ? 0 : rng() % (px[3] + 1));
    }
    for (int k = 0; k < 3; ++k) {
      for (int c = 0; c < 4; ++c)
        f[k][c] = p[k][c] / 255.0F;
    }
    // sequential: c, then b over it, then a over it  == (a over (b over c))
    std::uint8_t seq[4], tree[4], ab[4];
    std::memcpy(seq, p[2], 4);
    over_rgba8(seq, p[1], 1);
    over_rgba8(seq, p[0], 1);
    std::memcpy(ab, p[1], 4);
    over_rgba8(ab, p[0], 1);  // a over b
    std::memcpy(tree, p[2], 4);
    over_rgba8(tree, ab, 1);  // (a over b) over c
    for (int c = 0; c < 4; ++c)
      max8 = std::max(max8, std::abs(seq[c] - tree[c]));
    float fs[4], ft[4], fab[4];
    std::memcpy(fs, f[2], 16);
    over_rgba32f(fs, f[1], 1);
    over_rgba32f(fs, f[0], 1);
    std::memcpy(fab, f[1], 16);
    over_rgba32f(fab, f[0], 1);
    std::memcpy(ft, f[2], 16);
    over_rgba32f(ft, fab, 1);
    for (int c = 0; c < 4; ++c)
      max32 = std::max(max32, static_cast<double>(std::abs(fs[c] - ft[c])));
  }
  EXPECT_LE(max8, 2);
  EXPECT_LE(max32, 4.0 * 0x1p-24);
  std::printf("associativity: rgba8 max %d LSB, rgba32f max %.3g\n", max8, max32);
}

TEST(Precision, CheapestFormatMeetsTheBudget) {
  EXPECT_EQ(cheapest_format(Operator::over, 2, 0.5).format, PixelFormat::rgba8);
  EXPECT_EQ(cheapest_format(Operator::over, 256, 1.0).format, PixelFormat::rgba16);
  EXPECT_EQ(cheapest_format(Operator::over, 256, 0.001).format, PixelFormat::rgba32f);
  EXPECT_EQ(cheapest_format(Operator::max, 10000, 0.0).format, PixelFormat::rgba8);
  EXPECT_EQ(cheapest_format(Operator::depth, 10000, 0.0).format, PixelFormat::rgba8);
  const FormatChoice impossible = cheapest_format(Operator::over, 1 << 30, 1e-9);
  EXPECT_FALSE(impossible.meets_budget);
  for (PixelFormat f : {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f}) {
    EXPECT_LE(error_bound_lsb(Operator::over, f, 1), 0.0);  // one layer: copied, exact
  }
}

// Widening RGBA8 to RGBA16 is exact and narrowing back returns it; narrowing
// every 16-bit value is the exactly rounded v * 255 / 65535; the float
// conversions round to nearest and clamp.
TEST(Convert, ExactWideningAndExactlyRoundedNarrowing) {
  std::vector<std::uint8_t> b(4 * 64), back(4 * 64);
  for (std::size_t i = 0; i < b.size(); ++i)
    b[i] = static_cast<std::uint8_t>(i);
  std::vector<std::uint16_t> w(b.size());
  convert_pixels(PixelFormat::rgba8, PixelFormat::rgba16, b.data(), w.data(), 64);
  for (std::size_t i = 0; i < b.size(); ++i)
    ASSERT_EQ(w[i], b[i] * 257U);
  convert_pixels(PixelFormat::rgba16, PixelFormat::rgba8, w.data(), back.data(), 64);
  EXPECT_EQ(back, b);
  std::vector<std::uint16_t> all(65536);
  for (std::size_t v = 0; v < all.size(); ++v)
    all[v] = static_cast<std::uint16_t>(v);
  std::vector<std::uint8_t> out(all.size());
  convert_pixels(PixelFormat::rgba16, PixelFormat::rgba8, all.data(), out.data(), all.size() / 4);
  for (std::size_t v = 0; v < all.size(); ++v)
    ASSERT_EQ(out[v], static_cast<int>(std::lround(v * 255.0 / 65535.0))) << v;
  const float f[4] = {-0.5F, 0.5F / 255.0F, 1.0F, 7.0F};
  std::uint8_t q[4];
  convert_pixels(PixelFormat::rgba32f, PixelFormat::rgba8, f, q, 1);
  EXPECT_EQ(q[0], 0);
  EXPECT_EQ(q[1], 1);  // a half rounds away from zero
  EXPECT_EQ(q[2], 255);
  EXPECT_EQ(q[3], 255);
}

// RGBA8 <-> RGBA32F: every byte widens to the float nearest v / 255; floats
// narrow to round(clamp(v, 0, 1) * 255) with halves away from zero and NaN
// to 0, on the rounding edges (k + 0.5) / 255 and the floats either side,
// the specials and random values, at every length.
TEST(Convert, Rgba8AndFloatConvertExactly) {
  std::vector<std::uint8_t> bytes(256);
  for (int v = 0; v < 256; ++v)
    bytes[static_cast<std::size_t>(v)] = static_cast<std::uint8_t>(v);
  std::vector<float> f(256);
  convert_pixels(PixelFormat::rgba8, PixelFormat::rgba32f, bytes.data(), f.data(), 64);
  for (int v = 0; v < 256; ++v)
    ASSERT_EQ(f[static_cast<std::size_t>(v)], static_cast<float>(v / 255.0)) << v;
  std::vector<float> in = {std::nanf(""), INFINITY, -INFINITY, -0.0F, 0.0F,
                           1.0F,          2.0F,     -1.0F,     1e-39F};
  for (int k = 0; k < 255; ++k) {
    const float edge = static_cast<float>((k + 0.5) / 255.0);
    in.insert(in.end(), {edge, std::nextafter(edge, 0.0F), std::nextafter(edge, 1.0F)});
  }
  std::mt19937 rng(11);
  for (int i = 0; i < 99; ++i)
    in.push_back(static_cast<float>(rng() % 100000) / 99999.0F);
  in.resize(in.size() / 4 * 4);
  for (std::size_t n = 0; n <= in.size() / 4; ++n) {
    std::vector<std::uint8_t> out(4 * n);
    convert_pixels(PixelFormat::rgba32f, PixelFormat::rgba8, in.data(), out.data(), n);
    for (std::size_t i = 0; i < 4 * n; ++i) {
      const double v = std::isnan(in[i]) ? 0.0 : std::clamp(static_cast<double>(in[i]), 0.0, 1.0);
      ASSERT_EQ(out[i], static_cast<int>(std::floor(v * 255.0 + 0.5))) << in[i] << " n=" << n;
    }
  }
}

// The fused mixed-precision kernels give the bits of widening then the
// RGBA16 kernel, in place and out of place, on every tail length.
TEST(Convert, FusedWidenAndCompositeEqualsTheTwoSteps) {
  std::mt19937 rng(5);
  for (const bool over : {true, false})
    for (std::size_t n = 0; n < 41; ++n) {  // vector steps of 8 and every tail
      std::vector<std::uint8_t> s8(4 * n);
      std::vector<std::uint16_t> d(4 * n), s16(4 * n), out(4 * n);
      for (std::size_t p = 0; p < n; ++p) {
        const unsigned a = rng() % 3 == 0 ? 255U : rng() % 256;
        for (int c = 0; c < 3; ++c)
          s8[4 * p + c] = static_cast<std::uint8_t>(rng() % (a + 1));
        s8[4 * p + 3] = static_cast<std::uint8_t>(a);
        const unsigned da = rng() % 3 == 0 ? 65535U : rng() % 65536;
        for (int c = 0; c < 3; ++c)
          d[4 * p + c] = static_cast<std::uint16_t>(rng() % (da + 1));
        d[4 * p + 3] = static_cast<std::uint16_t>(da);
      }
      convert_pixels(PixelFormat::rgba8, PixelFormat::rgba16, s8.data(), s16.data(), n);
      std::vector<std::uint16_t> want = d;
      (over ? over_rgba16 : under_rgba16)(want.data(), s16.data(), n);
      (over ? over_rgba16_from8_to : under_rgba16_from8_to)(out.data(), d.data(), s8.data(), n);
      ASSERT_EQ(out, want) << (over ? "over" : "under") << " n=" << n;
      std::vector<std::uint16_t> in_place = d;
      (over ? over_rgba16_from8_to : under_rgba16_from8_to)(in_place.data(), in_place.data(),
                                                            s8.data(), n);
      ASSERT_EQ(in_place, want) << (over ? "over" : "under") << " in place, n=" << n;
      // A last stage: the same, rounded once to RGBA8.
      std::vector<std::uint8_t> want8(4 * n), out8(4 * n);
      convert_pixels(PixelFormat::rgba16, PixelFormat::rgba8, want.data(), want8.data(), n);
      (over ? over_rgba8_from16_to : under_rgba8_from16_to)(out8.data(), d.data(), s8.data(), n);
      ASSERT_EQ(out8, want8) << (over ? "over" : "under") << " to rgba8, n=" << n;
      // After a head: the partial result still RGBA8, widened in the pass.
      std::vector<std::uint8_t> d8(4 * n);
      for (std::size_t v = 0; v < d8.size(); ++v)
        d8[v] = static_cast<std::uint8_t>(d[v] >> 8);  // premultiplied still: c <= a
      std::vector<std::uint16_t> want_w(4 * n);
      convert_pixels(PixelFormat::rgba8, PixelFormat::rgba16, d8.data(), want_w.data(), n);
      (over ? over_rgba16 : under_rgba16)(want_w.data(), s16.data(), n);
      (over ? over_rgba16_from8x8_to : under_rgba16_from8x8_to)(out.data(), d8.data(), s8.data(),
                                                                n);
      ASSERT_EQ(out, want_w) << (over ? "over" : "under") << " from rgba8, n=" << n;
    }
}

}  // namespace
}  // namespace tw::compositor
