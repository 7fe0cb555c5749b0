// User-defined operators through the whole pipeline (forked ranks on the
// test transport): a commutative maximum-intensity projection that keeps the
// depth of the maximum (a span kernel) and a front-to-back operator through a
// transfer function (a per-pixel functor), each against a reference written
// here from the operator's definition; ranks that register different
// operators are named on every rank before any pixel moves.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "tilewire/compositor/user_operator.hpp"
#include "tilewire/pipeline/pipeline.hpp"

namespace tw::pipeline {
namespace {

using compositor::PixelFormat;
using compositor::UserOperator;
using compositor::UserPixel;
using compositor::UserSpan;

constexpr int kW = 200, kH = 150, kRanks = 3;

// Rank r's image: a disc (background outside it, so bounds trim) of
// hash-noise values at a place and layer that depend on the frame.
struct Placement {
  int x, y, w, h, layer;
};
Placement placement(int rank, int frame) {
  return {(rank * 53 + frame * 17) % kW - 30, (rank * 29 + frame * 11) % kH - 20, 110 + 9 * rank,
          90 + 7 * rank, (rank * 2 + frame) % 3};
}
std::uint32_t noise(int rank, int x, int y) {
  std::uint32_t h = static_cast<std::uint32_t>(rank) * 73856093U ^
                    static_cast<std::uint32_t>(x) * 19349663U ^
                    static_cast<std::uint32_t>(y) * 83492791U;
  h ^= h >> 13;
  h *= 0x5bd1e995U;
  return h ^ (h >> 15);
}
bool inside(const Placement& p, int x, int y) {
  const double dx = x - (p.w - 1) / 2.0, dy = y - (p.h - 1) / 2.0;
  return dx * dx / (p.w * p.w / 4.0) + dy * dy / (p.h * p.h / 4.0) <= 1.0;
}

PipelineConfig base_config() {
  PipelineConfig cfg;
  cfg.vds_width = kW;
  cfg.vds_height = kH;
  cfg.tile_width = cfg.tile_height = 64;
  cfg.packet_bytes = 16384;
  cfg.displays = {{0, {0, 0, 120, kH}}, {2, {120, 0, kW - 120, kH}}};
  return cfg;
}

// ---- Maximum-intensity projection keeping the depth of the maximum -------

// Grey premultiplied intensity; the brighter wins, on a tie the nearer, on
// a tie of both each channel's maximum: the same whatever the order.
void mip_depth_kernel(const UserSpan& s) {
  const auto* d = static_cast<const std::uint8_t*>(s.dst);
  const auto* x = static_cast<const std::uint8_t*>(s.src);
  auto* o = static_cast<std::uint8_t*>(s.out);
  for (std::size_t i = 0; i < s.n; ++i) {
    const std::uint8_t da = d[4 * i + 3], xa = x[4 * i + 3];
    const float dz = s.dst_depth[i], xz = s.src_depth[i];
    const bool tie = da == xa && (dz == xz || (std::isnan(dz) && std::isnan(xz)));
    const bool src_wins = xa > da || (xa == da && xz < dz);
    for (int c = 0; c < 4; ++c) {
      const auto k = 4 * i + static_cast<std::size_t>(c);
      o[k] = tie ? std::max(d[k], x[k]) : src_wins ? x[k] : d[k];
    }
    s.out_depth[i] = src_wins ? xz : dz;
  }
}

std::shared_ptr<const UserOperator> mip_depth(std::string name = "mip_depth") {
  auto op = std::make_shared<UserOperator>();
  op->name = std::move(name);
  op->formats = {PixelFormat::rgba8};
  op->commutative = true;
  op->uses_depth = true;
  op->kernel = mip_depth_kernel;
  return op;
}

struct MipImage {
  std::vector<std::uint8_t> rgba;
  std::vector<float> depth;
};
MipImage mip_image(int rank, const Placement& p) {
  MipImage m;
  m.rgba.assign(static_cast<std::size_t>(p.w) * p.h * 4, 0);
  m.depth.assign(static_cast<std::size_t>(p.w) * p.h, INFINITY);
  for (int y = 0; y < p.h; ++y)
    for (int x = 0; x < p.w; ++x) {
      if (!inside(p, x, y)) continue;
      const std::uint32_t h = noise(rank, x, y);
      // Few intensities, so ties (and ties of depth too) happen often.
      const auto a = static_cast<std::uint8_t>(40 + 40 * (h % 5));
      const std::size_t k = static_cast<std::size_t>(y) * p.w + x;
      for (int c = 0; c < 4; ++c)
        m.rgba[4 * k + static_cast<std::size_t>(c)] =
            c == 3 ? a : static_cast<std::uint8_t>(a - ((h >> (8 + 4 * c)) % 16));
      m.depth[k] = static_cast<float>((h >> 20) % 3) * 0.25F + 0.1F * static_cast<float>(rank % 2);
    }
  return m;
}

TEST(PipelineUserOperator, MaximumIntensityWithDepthMatchesItsDefinition) {
  constexpr int kFrames = 3;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = base_config();
    cfg.user_operator = mip_depth();
    Pipeline p(*ctx.device, ctx.boot, cfg);
    for (int f = 0; f < kFrames; ++f) {
      const Placement me = placement(c.rank, f);
      const MipImage img = mip_image(c.rank, me);
      SourceImage v;
      v.width = me.w;
      v.height = me.h;
      v.x = me.x;
      v.y = me.y;
      v.layer = me.layer;
      v.color = img.rgba.data();
      v.depth = img.depth.data();
      const Framebuffer* fb = p.composite(v, Deadline::after(std::chrono::seconds(60)));
      EXPECT_TRUE(p.stats().user_operator);
      if (fb == nullptr) continue;
      // The definition, pixel by pixel: the largest intensity among the
      // sources covering it, of those the nearest depth, of those the
      // maximum of each channel; background where none has pixels.
      std::vector<MipImage> all;
      std::vector<Placement> at;
      for (int r = 0; r < c.size; ++r) {
        at.push_back(placement(r, f));
        all.push_back(mip_image(r, at.back()));
      }
      int wrong = 0;
      for (int y = fb->rect.y; y < fb->rect.bottom(); ++y)
        for (int x = fb->rect.x; x < fb->rect.right(); ++x) {
          int best_a = 0;
          float best_z = INFINITY;
          std::uint8_t want[4] = {0, 0, 0, 0};
          for (int r = 0; r < c.size; ++r) {
            const int ix = x - at[r].x, iy = y - at[r].y;
            if (ix < 0 || iy < 0 || ix >= at[r].w || iy >= at[r].h) continue;
            const std::size_t k = static_cast<std::size_t>(iy) * at[r].w + ix;
            const std::uint8_t* px = &all[r].rgba[4 * k];
            const float z = all[r].depth[k];
            if (px[3] > best_a || (px[3] == best_a && z < best_z)) {
              best_a = px[3];
              best_z = z;
              std::memcpy(want, px, 4);
            } else if (px[3] == best_a && z == best_z) {
              for (int ch = 0; ch < 4; ++ch)
                want[ch] = std::max(want[ch], px[ch]);
            }
          }
          const std::size_t k =
              static_cast<std::size_t>(y - fb->rect.y) * fb->rect.w + (x - fb->rect.x);
          const auto* got = reinterpret_cast<const std::uint8_t*>(fb->color.data()) + 4 * k;
          if (std::memcmp(got, want, 4) != 0 || fb->depth[k] != best_z) ++wrong;
        }
      EXPECT_EQ(wrong, 0) << "frame " << f << ", display " << fb->display;
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// ---- Front to back through a transfer function -----------------------------

// A source pixel carries a scalar sample s in channel 0 and its coverage in
// channel 3 (0: no sample); the operator maps s to a premultiplied colour
// and composites it under what is in front.
UserPixel<float> transfer(float s) {
  const float a = 0.15F + 0.7F * s;
  return {{a * s, a * (1 - s), a * 0.5F, a}, INFINITY};
}
std::shared_ptr<const UserOperator> transfer_under() {
  auto op = std::make_shared<UserOperator>();
  op->name = "transfer_under";
  op->formats = {PixelFormat::rgba32f};
  op->order = compositor::UserOrder::front_to_back;
  op->kernel =
      compositor::per_pixel<float>([](const UserPixel<float>& d, const UserPixel<float>& x) {
        const UserPixel<float> t = transfer(x.c[0]);
        const float w = x.c[3] * (1 - d.c[3]);
        return UserPixel<float>{
            {d.c[0] + w * t.c[0], d.c[1] + w * t.c[1], d.c[2] + w * t.c[2], d.c[3] + w * t.c[3]},
            INFINITY};
      });
  return op;
}
std::vector<float> samples(int rank, const Placement& p) {
  std::vector<float> v(static_cast<std::size_t>(p.w) * p.h * 4, 0.0F);
  for (int y = 0; y < p.h; ++y)
    for (int x = 0; x < p.w; ++x) {
      if (!inside(p, x, y)) continue;
      const std::size_t k = static_cast<std::size_t>(y) * p.w + x;
      v[4 * k] = static_cast<float>(noise(rank, x, y) % 1024) / 1023.0F;
      v[4 * k + 3] = 1.0F;
    }
  return v;
}

TEST(PipelineUserOperator, TransferFunctionFrontToBackMatchesFloat64) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = base_config();
    cfg.format = PixelFormat::rgba32f;
    cfg.user_operator = transfer_under();
    Pipeline p(*ctx.device, ctx.boot, cfg);
    for (int f = 0; f < 2; ++f) {
      const Placement me = placement(c.rank, f);
      const std::vector<float> img = samples(c.rank, me);
      SourceImage v;
      v.format = PixelFormat::rgba32f;
      v.width = me.w;
      v.height = me.h;
      v.x = me.x;
      v.y = me.y;
      v.layer = me.layer;
      v.color = img.data();
      const Framebuffer* fb = p.composite(v, Deadline::after(std::chrono::seconds(60)));
      if (fb == nullptr) continue;
      // Front to back in float64: larger layer first, equal layers by rank.
      std::vector<int> order(static_cast<std::size_t>(c.size));
      for (int r = 0; r < c.size; ++r)
        order[static_cast<std::size_t>(r)] = r;
      std::stable_sort(order.begin(), order.end(),
                       [&](int a, int b) { return placement(a, f).layer > placement(b, f).layer; });
      std::vector<std::vector<float>> all;
      all.reserve(static_cast<std::size_t>(c.size));
      for (int r = 0; r < c.size; ++r)
        all.push_back(samples(r, placement(r, f)));
      double worst = 0;
      for (int y = fb->rect.y; y < fb->rect.bottom(); ++y)
        for (int x = fb->rect.x; x < fb->rect.right(); ++x) {
          double acc[4] = {0, 0, 0, 0};
          for (const int r : order) {
            const Placement q = placement(r, f);
            const int ix = x - q.x, iy = y - q.y;
            if (ix < 0 || iy < 0 || ix >= q.w || iy >= q.h) continue;
            const std::size_t k = static_cast<std::size_t>(iy) * q.w + ix;
            const double s = all[static_cast<std::size_t>(r)][4 * k];
            const double cover = all[static_cast<std::size_t>(r)][4 * k + 3];
            const double a = 0.15 + 0.7 * s, t[4] = {a * s, a * (1 - s), a * 0.5, a};
            const double w = cover * (1 - acc[3]);
            for (int ch = 0; ch < 4; ++ch)
              acc[ch] += w * t[ch];
          }
          const std::size_t k =
              static_cast<std::size_t>(y - fb->rect.y) * fb->rect.w + (x - fb->rect.x);
          const auto* got = reinterpret_cast<const float*>(fb->color.data()) + 4 * k;
          for (int ch = 0; ch < 4; ++ch)
            worst = std::max(worst, std::abs(got[ch] - acc[ch]));
        }
      // float32 against float64 over at most three layers: a few ulps of 1.
      EXPECT_LT(worst, 1e-5) << "frame " << f << ", display " << fb->display;
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// ---- Ranks that disagree ---------------------------------------------------

// Rank `odd` is configured by `spoil`; every rank's constructor must throw
// an error containing each of `want`, and none may hang.
void expect_named_everywhere(int odd, void (*spoil)(PipelineConfig&),
                             const std::vector<std::string>& want) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = base_config();
    cfg.user_operator = mip_depth();
    if (c.rank == odd) spoil(cfg);
    try {
      Pipeline p(*ctx.device, ctx.boot, cfg);
      ADD_FAILURE() << "rank " << c.rank << " built a pipeline with a mismatched operator";
    } catch (const Error& e) {
      for (const std::string& w : want)
        EXPECT_NE(std::string(e.what()).find(w), std::string::npos) << e.what();
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

TEST(PipelineUserOperator, AnotherOperatorsNameIsNamedOnEveryRank) {
  expect_named_everywhere(
      2, [](PipelineConfig& c) { c.user_operator = mip_depth("mip_nearest"); },
      {"rank 2 composites with user operator mip_nearest", "rank 0 with user operator mip_depth",
       "every rank must register the same operator"});
}

TEST(PipelineUserOperator, AnotherOperatorsPropertiesAreNamedOnEveryRank) {
  expect_named_everywhere(
      1,
      [](PipelineConfig& c) {
        auto op = std::make_shared<UserOperator>(*mip_depth());
        op->commutative = false;  // same name, other properties
        c.user_operator = op;
      },
      {"rank 1 composites with user operator mip_depth (rgba8; front to back; depth)",
       "rank 0 with user operator mip_depth (rgba8; commutative; depth)"});
}

TEST(PipelineUserOperator, ABuiltInOperatorBesideAUserOneIsNamed) {
  expect_named_everywhere(
      1, [](PipelineConfig& c) { c.user_operator.reset(); },
      {"rank 1 composites with built-in operator under", "rank 0 with user operator mip_depth"});
}

TEST(PipelineUserOperator, AFormatTheOperatorRefusesIsNamedOnEveryRank) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = base_config();
    cfg.format = PixelFormat::rgba16;
    cfg.user_operator = mip_depth();
    EXPECT_THROW(
        {
          try {
            Pipeline p(*ctx.device, ctx.boot, cfg);
          } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find("rank 0: user operator mip_depth (rgba8; "
                                                 "commutative; depth) does not accept the "
                                                 "pipeline's rgba16"),
                      std::string::npos)
                << e.what();
            throw;
          }
        },
        Error);
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(2, body));
}

TEST(PipelineUserOperator, AnOperatorWithoutAKernelOrNameIsRefused) {
  auto nameless = std::make_shared<UserOperator>(*mip_depth());
  nameless->name = "";
  EXPECT_NE(nameless->check().find("must have 1-47 characters"), std::string::npos);
  auto spaced = std::make_shared<UserOperator>(*mip_depth("mip depth"));
  EXPECT_NE(spaced->check().find("printable ASCII without spaces"), std::string::npos);
  auto no_kernel = std::make_shared<UserOperator>(*mip_depth());
  no_kernel->kernel = nullptr;
  EXPECT_EQ(no_kernel->check(), "user operator 'mip_depth' has no kernel");
  auto packed = std::make_shared<UserOperator>(*mip_depth());
  packed->formats = {PixelFormat::rgb8_z24};
  EXPECT_NE(packed->check().find("only rgba8, rgba16 and rgba32f"), std::string::npos);
  EXPECT_EQ(mip_depth()->check(), "");
}

TEST(PipelineUserOperator, AnImageWithoutTheDepthItNeedsIsRefused) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = base_config();
    cfg.displays.clear();
    cfg.user_operator = mip_depth();
    Pipeline p(*ctx.device, ctx.boot, cfg);
    const MipImage img = mip_image(0, placement(0, 0));
    SourceImage v;
    v.width = 8;
    v.height = 8;
    v.color = img.rgba.data();
    try {
      (void)p.composite(v, Deadline::after(std::chrono::seconds(30)));
      ADD_FAILURE() << "an image without depth was composited";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("user operator 'mip_depth' needs the image's depth"),
                std::string::npos)
          << e.what();
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(1, body));
}

}  // namespace
}  // namespace tw::pipeline
