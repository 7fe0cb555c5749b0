// Depth frames packed on the wire (DepthWire::opaque24) through the frame
// API with real processes: an opaque scene at 24-bit depths gives the float
// path's frame bit for bit on a wall of displays, with threads too; what does
// not fit is counted on the rank that owns it; a bad config is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "tilewire/compositor/depth24.hpp"
#include "tilewire/pipeline/pipeline.hpp"

namespace tw::pipeline {
namespace {

using compositor::Operator;
using compositor::PixelFormat;

struct OpaqueImage {
  SourceImage view;
  std::vector<std::uint8_t> color;
  std::vector<float> depth;
};

// Rank r's opaque image, offset so that the ranks' images partly overlap and
// cross display edges: surfaces at 24-bit depths from a few codes (ties
// between ranks on purpose), background (colour 0, depth 1) in places, and
// `inexact` pixels that do not fit the packing (alpha 200).
OpaqueImage opaque_image(int rank, int frame, int vds_w, int vds_h, std::size_t inexact) {
  std::mt19937 rng(static_cast<unsigned>(rank * 977 + frame * 31 + 5));
  OpaqueImage o;
  SourceImage& v = o.view;
  v.width = vds_w * 3 / 5;
  v.height = vds_h * 3 / 5;
  v.x = (rank % 3) * vds_w / 5;
  v.y = (rank / 3 % 3) * vds_h / 5;
  v.layer = rank;
  const std::size_t n = static_cast<std::size_t>(v.width) * static_cast<std::size_t>(v.height);
  o.color.resize(4 * n);
  o.depth.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* c = o.color.data() + 4 * i;
    if (rng() % 7 == 0) {
      std::memset(c, 0, 4);
      o.depth[i] = 1.0F;
      continue;
    }
    for (int k = 0; k < 3; ++k)
      c[k] = static_cast<std::uint8_t>(rng());
    c[3] = 255;
    o.depth[i] = compositor::depth24_depth(static_cast<std::uint32_t>(rng() % 6) * 2000000U);
  }
  for (std::size_t k = 0; k < inexact; ++k)
    o.color[4 * ((k * 7919) % n) + 3] = 200;  // distinct pixels while 7919 does not divide n
  v.color = o.color.data();
  v.depth = o.depth.data();
  return o;
}

TEST(PipelineDepth24, OpaqueSceneGivesTheFloatFrameBitForBit) {
  constexpr int kRanks = 4, kW = 333, kH = 250;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    for (const int threads : {1, 2}) {
      std::vector<std::uint8_t> color[2];
      std::vector<float> depth[2];
      std::uint64_t inexact[2] = {0, 0}, bytes[2] = {0, 0};
      for (int packed = 0; packed < 2; ++packed) {
        PipelineConfig cfg;
        cfg.op = Operator::depth;
        cfg.vds_width = kW;
        cfg.vds_height = kH;
        // Odd widths and an odd number of rows a packet: packed packets
        // (6 B a pixel) sit unaligned in the tile buffers.
        cfg.tile_width = 95;  // edge tiles narrower
        cfg.tile_height = 64;
        cfg.packet_bytes = 4000;  // 7 rows of 95 packed pixels: several packets per tile
        cfg.channel_slots = 8;
        cfg.threads = threads;
        cfg.depth_wire = packed != 0 ? DepthWire::opaque24 : DepthWire::float32;
        // A 2x2 wall, displays on ranks 3..0.
        for (int d = 0; d < 4; ++d) {
          const int x0 = kW * (d % 2) / 2, x1 = kW * (d % 2 + 1) / 2;
          const int y0 = kH * (d / 2) / 2, y1 = kH * (d / 2 + 1) / 2;
          cfg.displays.push_back({kRanks - 1 - d, {x0, y0, x1 - x0, y1 - y0}});
        }
        Pipeline pipe(*ctx.device, ctx.boot, cfg);
        for (int f = 0; f < 2; ++f) {
          const OpaqueImage img = opaque_image(c.rank, f, kW, kH, 0);
          const Framebuffer* fb =
              pipe.composite(img.view, Deadline::after(std::chrono::seconds(60)));
          ASSERT_NE(fb, nullptr);  // every rank shows a quarter
          inexact[packed] += pipe.stats().depth24_inexact;
          bytes[packed] += pipe.stats().bytes_sent;
          if (f != 1) continue;
          color[packed].resize(fb->color.size());
          std::memcpy(color[packed].data(), fb->color.data(), fb->color.size());
          depth[packed] = fb->depth;
        }
        EXPECT_EQ(pipe.stats().intermediate,
                  packed != 0 ? PixelFormat::rgb8_z24 : PixelFormat::rgba8);
        ctx.boot.barrier();  // tearing down is collective
      }
      EXPECT_EQ(inexact[1], 0U) << "rank " << c.rank;
      EXPECT_EQ(color[0], color[1]) << "rank " << c.rank << ", " << threads << " threads";
      ASSERT_EQ(depth[0].size(), depth[1].size());
      std::size_t diff = 0;
      for (std::size_t i = 0; i < depth[0].size(); ++i) {
        // One background in the packed form: +inf (the float path keeps a
        // background's own depth, 1 here, as does a pixel that never travels).
        const bool background = color[0][4 * i + 3] == 0;
        diff += background ? !std::isinf(depth[1][i]) && depth[1][i] != depth[0][i]
                           : depth[0][i] != depth[1][i];
      }
      EXPECT_EQ(diff, 0U) << "rank " << c.rank << ", " << threads << " threads";
      // 6 bytes a pixel on the wire instead of 8: 3/4 of the bytes, give or
      // take the packet grid (more rows a packet, so a packet that carries
      // one row of content carries more empty ones too).
      if (bytes[0] > 0) {
        EXPECT_LT(bytes[1], bytes[0] * 17 / 20) << "rank " << c.rank;
      }
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

TEST(PipelineDepth24, PixelsThatDoNotFitAreCountedWhereTheyAre) {
  constexpr int kRanks = 3, kW = 200, kH = 160;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.op = Operator::depth;
    cfg.vds_width = kW;
    cfg.vds_height = kH;
    cfg.tile_width = cfg.tile_height = 64;
    cfg.depth_wire = DepthWire::opaque24;
    cfg.trim_to_active = false;  // every pixel of the image is declared (and on the VDS)
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    const std::size_t mine = 10 + 25 * static_cast<std::size_t>(c.rank);
    const OpaqueImage img = opaque_image(c.rank, 0, kW, kH, mine);
    (void)pipe.composite(img.view, Deadline::after(std::chrono::seconds(60)));
    EXPECT_EQ(pipe.stats().depth24_inexact, mine) << "rank " << c.rank;
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

TEST(PipelineDepth24, ABadConfigIsRefused) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = cfg.vds_height = 64;
    cfg.tile_width = cfg.tile_height = 64;
    cfg.op = Operator::under;
    cfg.depth_wire = DepthWire::opaque24;
    try {
      Pipeline pipe(*ctx.device, ctx.boot, cfg);
      ADD_FAILURE() << "opaque24 with the under operator was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("opaque24 needs the depth operator"), std::string::npos)
          << e.what();
    }
    cfg.op = Operator::depth;
    cfg.depth_wire = DepthWire::float32;
    cfg.format = PixelFormat::rgb8_z24;
    try {
      Pipeline pipe(*ctx.device, ctx.boot, cfg);
      ADD_FAILURE() << "rgb8_z24 sources were accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("wire format"), std::string::npos) << e.what();
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(1, body));
}

}  // namespace
}  // namespace tw::pipeline
