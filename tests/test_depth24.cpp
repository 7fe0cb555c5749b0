// 24-bit depth packing (compositor/depth24.hpp): every code round-trips,
// the AVX2 kernels equal the scalar ones, exact scenes composite as float
// depth does, and what does not fit is counted.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "tilewire/compositor/depth24.hpp"
#include "tilewire/compositor/detail/kernels.hpp"

namespace tw::compositor {
namespace {

TEST(Depth24, EveryCodeRoundTripsAndOrders) {
  const std::uint8_t opaque[4] = {1, 2, 3, 255};
  float previous = -1.0F;
  for (std::uint32_t k = 0; k < kDepth24None; ++k) {
    const float d = depth24_depth(k);
    ASSERT_EQ(depth24_code(d), k) << "code " << k;
    ASSERT_LT(previous, d) << "code " << k;
    ASSERT_TRUE(depth24_exact(opaque, d)) << "code " << k;
    previous = d;
  }
  EXPECT_LT(previous, 1.0F);
  EXPECT_EQ(depth24_code(1.0F), kDepth24None);
  EXPECT_EQ(depth24_code(INFINITY), kDepth24None);
  EXPECT_EQ(depth24_code(NAN), kDepth24None);
  EXPECT_EQ(depth24_code(-0.0F), 0U);
  EXPECT_EQ(depth24_code(-INFINITY), 0U);
  EXPECT_EQ(depth24_code(std::nextafter(1.0F, 0.0F)), kDepth24None - 1);
  EXPECT_TRUE(std::isinf(depth24_depth(kDepth24None)));
}

// Pixels that pack exactly (opaque surfaces at 24-bit depths, background)
// and a few that do not, mixed so that every 8-pixel block sees both.
struct Row {
  std::vector<std::uint8_t> rgba;
  std::vector<float> depth;
};

Row random_row(std::mt19937& rng, std::size_t n, bool exact_only) {
  Row r{std::vector<std::uint8_t>(4 * n), std::vector<float>(n)};
  std::uniform_int_distribution<int> byte(0, 255), kind(0, 9);
  std::uniform_int_distribution<std::uint32_t> code(0, 4000);  // few codes: many ties
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* c = r.rgba.data() + 4 * i;
    for (int k = 0; k < 3; ++k)
      c[k] = static_cast<std::uint8_t>(byte(rng));
    c[3] = 255;
    r.depth[i] = depth24_depth(code(rng) * 4000);
    const int what = exact_only ? kind(rng) % 4 : kind(rng);
    switch (what) {
      case 0:  // background, three ways
        std::memset(c, 0, 4);
        r.depth[i] = std::array<float, 3>{1.0F, INFINITY, NAN}[byte(rng) % 3];
        break;
      case 4:
        c[3] = 128;  // not opaque
        break;
      case 5:
        r.depth[i] = 2.5F;  // beyond the far plane
        break;
      case 6:
        r.depth[i] = -0.25F;
        break;
      case 7:
        r.depth[i] = std::nextafter(r.depth[i], 1.0F);  // between two codes (mostly)
        break;
      case 8:
        r.depth[i] = INFINITY;  // colour without a surface
        break;
      default:
        break;
    }
  }
  return r;
}

TEST(Depth24, VectorKernelsEqualScalar) {
  if (best_kernel_level() == KernelLevel::scalar) GTEST_SKIP() << "no vector kernels here";
  std::mt19937 rng(24);
  for (std::size_t n = 0; n < 70; ++n) {
    const Row up = random_row(rng, n, false), src = random_row(rng, n, false);
    std::vector<std::uint32_t> uzr(n), zr_s(n), zr_v(n);
    std::vector<std::uint16_t> ugb(n), gb_s(n), gb_v(n);
    const std::size_t a = depth24_pack_to(uzr.data(), ugb.data(), nullptr, nullptr, up.rgba.data(),
                                          up.depth.data(), n, KernelLevel::scalar);
    for (const bool with_up : {false, true}) {
      const std::uint32_t* u = with_up ? uzr.data() : nullptr;
      const std::uint16_t* g = with_up ? ugb.data() : nullptr;
      const std::size_t s = depth24_pack_to(zr_s.data(), gb_s.data(), u, g, src.rgba.data(),
                                            src.depth.data(), n, KernelLevel::scalar);
      const std::size_t v = depth24_pack_to(zr_v.data(), gb_v.data(), u, g, src.rgba.data(),
                                            src.depth.data(), n, KernelLevel::avx2);
      ASSERT_EQ(s, v) << "n " << n;
      ASSERT_EQ(zr_s, zr_v) << "n " << n;
      ASSERT_EQ(gb_s, gb_v) << "n " << n;
      std::vector<std::uint8_t> c_s(4 * n), c_v(4 * n);
      std::vector<float> d_s(n), d_v(n);
      depth24_unpack(c_s.data(), d_s.data(), zr_s.data(), gb_s.data(), n, KernelLevel::scalar);
      depth24_unpack(c_v.data(), d_v.data(), zr_s.data(), gb_s.data(), n, KernelLevel::avx2);
      ASSERT_EQ(c_s, c_v) << "n " << n;
      ASSERT_TRUE(n == 0 || std::memcmp(d_s.data(), d_v.data(), n * sizeof(float)) == 0)
          << "n " << n;
    }
    std::size_t expected = 0;
    for (std::size_t i = 0; i < n; ++i)
      expected += depth24_exact(up.rgba.data() + 4 * i, up.depth[i]) ? 0 : 1;
    ASSERT_EQ(a, expected) << "n " << n;
  }
}

// The vector kernel decides exactness without a division: on every float of
// a few whole binades (and around 0 and 1) it agrees with the scalar test.
TEST(Depth24, VectorExactnessEqualsScalarOnWholeBinades) {
  if (best_kernel_level() == KernelLevel::scalar) GTEST_SKIP() << "no vector kernels here";
  const std::uint8_t opaque[4] = {1, 2, 3, 255};
  constexpr std::size_t kChunk = 4096;
  std::vector<std::uint8_t> c(4 * kChunk);
  for (std::size_t i = 0; i < kChunk; ++i)
    std::memcpy(c.data() + 4 * i, opaque, 4);
  std::vector<float> z(kChunk);
  std::vector<std::uint32_t> zr(kChunk);
  std::vector<std::uint16_t> gb(kChunk);
  // [0.5, 1), [2^-9, 2^-8), [2^-24, 2^-23) whole; the smallest normals and
  // denormals in part.
  const std::uint32_t starts[] = {0x3F000000U, 0x3B000000U, 0x33800000U, 0x00000000U, 0x00800000U};
  const std::uint32_t counts[] = {1U << 23, 1U << 23, 1U << 23, 1U << 16, 1U << 16};
  for (std::size_t b = 0; b < std::size(starts); ++b)
    for (std::uint32_t at = 0; at < counts[b]; at += kChunk) {
      std::size_t want = 0;
      for (std::size_t i = 0; i < kChunk; ++i) {
        const std::uint32_t bits = starts[b] + at + static_cast<std::uint32_t>(i);
        std::memcpy(&z[i], &bits, 4);
        want += depth24_exact(opaque, z[i]) ? 0 : 1;
      }
      ASSERT_EQ(depth24_pack_to(zr.data(), gb.data(), nullptr, nullptr, c.data(), z.data(), kChunk,
                                KernelLevel::avx2),
                want)
          << "binade from " << std::hex << starts[b] << " + " << at;
    }
}

// Where the scene fits, packing changes nothing: two stages composited
// through the packed form give the float depth kernel's frame bit for bit.
TEST(Depth24, ExactScenesCompositeAsFloatDepth) {
  std::mt19937 rng(7);
  const std::size_t n = 1000;
  for (const KernelLevel level : {KernelLevel::scalar, KernelLevel::best}) {
    const Row up = random_row(rng, n, true), src = random_row(rng, n, true);
    std::vector<std::uint32_t> uzr(n);
    std::vector<std::uint16_t> ugb(n);
    ASSERT_EQ(depth24_pack_to(uzr.data(), ugb.data(), nullptr, nullptr, up.rgba.data(),
                              up.depth.data(), n, level),
              0U);
    std::vector<std::uint8_t> packed(4 * n), plain(4 * n);
    std::vector<float> packed_z(n), plain_z(n);
    ASSERT_EQ(depth24_unpack_to(packed.data(), packed_z.data(), uzr.data(), ugb.data(),
                                src.rgba.data(), src.depth.data(), n, level),
              0U);
    depth_rgba8_to(plain.data(), plain_z.data(), up.rgba.data(), up.depth.data(), src.rgba.data(),
                   src.depth.data(), n);
    for (std::size_t i = 0; i < n; ++i) {
      ASSERT_EQ(std::memcmp(packed.data() + 4 * i, plain.data() + 4 * i, 4), 0) << "pixel " << i;
      // The float kernel keeps a background's own depth (1, +inf or NaN);
      // the packed form has one background: +inf.
      if (plain[4 * i + 3] == 0)
        ASSERT_TRUE(std::isinf(packed_z[i])) << "pixel " << i;
      else
        ASSERT_EQ(packed_z[i], plain_z[i]) << "pixel " << i;
    }
  }
}

TEST(Depth24, WhatDoesNotFitIsCounted) {
  const float d = depth24_depth(1000);
  std::vector<std::uint8_t> c = {
      9, 9, 9, 255,  // exact
      9, 9, 9, 128,  // not opaque
      9, 9, 9, 255,  // beyond the far plane
      9, 9, 9, 255,  // before the near plane
      9, 9, 9, 255,  // between two codes
      9, 9, 9, 9,    // colour on background
      0, 0, 0, 0,    // background: exact
  };
  std::vector<float> z = {d, d, 3.0F, -1.0F, std::nextafter(d, 1.0F), INFINITY, 1.0F};
  ASSERT_NE(depth24_depth(depth24_code(z[4])), z[4]);  // really between two codes
  const std::vector<std::uint8_t> c1 = c;              // twice: one 8-pixel block and a tail
  const std::vector<float> z1 = z;
  c.insert(c.end(), c1.begin(), c1.end());
  z.insert(z.end(), z1.begin(), z1.end());
  std::vector<std::uint32_t> zr(z.size());
  std::vector<std::uint16_t> gb(z.size());
  for (const KernelLevel level : {KernelLevel::scalar, KernelLevel::best})
    EXPECT_EQ(depth24_pack_to(zr.data(), gb.data(), nullptr, nullptr, c.data(), z.data(), z.size(),
                              level),
              10U);
  // Packed, the far surface and the colour on background are background;
  // the near one is at the near plane.
  EXPECT_EQ(zr[2] >> 8, kDepth24None);
  EXPECT_EQ(zr[5], kDepth24None << 8);
  EXPECT_EQ(gb[5], 0U);
  EXPECT_EQ(zr[3] >> 8, 0U);
}

}  // namespace
}  // namespace tw::compositor
