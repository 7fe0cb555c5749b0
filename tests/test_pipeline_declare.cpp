// Declaring a frame before rendering it (Pipeline::declare): the exchange
// and the routes run ahead on the pipeline's thread, and the frame is the
// one-call form's bit for bit; misuse is refused with the reason named.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "scenes.hpp"
#include "tilewire/pipeline/pipeline.hpp"

namespace tw::pipeline {
namespace {

using compositor::Operator;
using tw::support::Scene;

constexpr int kW = 240, kH = 180;

// Rank r's image for frame f: a scene layer that moves from frame to frame,
// partly off the VDS; rank 1 has none in frame 2.
struct MovingImage {
  tw::support::SceneLayer layer;
  SourceImage view;
};
MovingImage moving_image(int rank, int frame) {
  MovingImage m;
  const int w = 150 + 10 * rank, h = 100 + 7 * rank;
  m.layer = tw::support::scene_layer(Scene::random, rank, w, h);
  m.view.width = rank == 1 && frame == 2 ? 0 : w;
  m.view.height = rank == 1 && frame == 2 ? 0 : h;
  m.view.x = (rank * 37 + frame * 23) % kW - 30;
  m.view.y = (rank * 19 + frame * 41) % kH - 20;
  m.view.layer = (rank + frame) % 3;
  m.view.color = m.layer.rgba8.data();
  return m;
}

PipelineConfig config() {
  PipelineConfig cfg;
  cfg.op = Operator::over;
  cfg.vds_width = kW;
  cfg.vds_height = kH;
  cfg.tile_width = cfg.tile_height = 64;
  cfg.packet_bytes = 8192;
  cfg.trim_to_active = false;  // the one-call form declares the whole image too
  cfg.displays = {{0, {0, 0, kW / 2, kH}}, {2, {kW / 2, 0, kW - kW / 2, kH}}};
  return cfg;
}

TEST(PipelineDeclare, DeclaredFramesAreTheOneCallFramesBitForBit) {
  constexpr int kRanks = 3, kFrames = 4;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    Pipeline one_call(*ctx.device, ctx.boot, config());
    Pipeline ahead(*ctx.device, ctx.boot, config());
    const auto deadline = [] { return Deadline::after(std::chrono::seconds(60)); };
    for (int f = 0; f < kFrames; ++f) {
      const MovingImage img = moving_image(c.rank, f);
      const Framebuffer* want = one_call.composite(img.view, deadline());
      std::vector<std::byte> want_color;
      if (want != nullptr) want_color = want->color;
      const SourceImage& v = img.view;
      ahead.declare({{v.x, v.y, v.width, v.height}, v.layer}, deadline());
      // The renderer would render here; the exchange runs meanwhile.
      const MovingImage rendered = moving_image(c.rank, f);
      const Framebuffer* got = ahead.composite(rendered.view, deadline());
      ASSERT_EQ(got != nullptr, want != nullptr);
      if (got != nullptr) {
        EXPECT_TRUE(got->color == want_color) << "frame " << f;
      }
      const FrameStats& st = ahead.stats();
      EXPECT_TRUE(st.declared);
      EXPECT_FALSE(one_call.stats().declared);
      EXPECT_GT(st.exchange_ns, 0);
      EXPECT_GE(st.declared_wait_ns, 0);
      EXPECT_EQ(st.bounds_ns, 0);
      EXPECT_EQ(ahead.layout().sources.size(), one_call.layout().sources.size());
    }
    ctx.boot.barrier();  // tearing down is collective
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

TEST(PipelineDeclare, MisuseIsRefusedWithTheReason) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = config();
    cfg.displays.clear();
    const auto deadline = [] { return Deadline::after(std::chrono::seconds(60)); };
    const MovingImage img = moving_image(0, 0);
    const SourceImage& v = img.view;
    {
      Pipeline p(*ctx.device, ctx.boot, cfg);
      p.declare({{v.x, v.y, v.width, v.height}, 0}, deadline());
      try {
        p.declare({{v.x, v.y, v.width, v.height}, 0}, deadline());
        ADD_FAILURE() << "a second declaration was accepted";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("declare() called again"), std::string::npos)
            << e.what();
      }
      (void)p.composite(v, deadline());  // the first declaration still composites
      EXPECT_TRUE(p.stats().declared);
      try {
        p.declare({{0, 0, -4, 10}, 0}, deadline());
        ADD_FAILURE() << "a negative rectangle was accepted";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("is negative"), std::string::npos) << e.what();
      }
      // An image that does not cover what was declared.
      p.declare({{v.x - 5, v.y, v.width, v.height}, 0}, deadline());
      try {
        (void)p.composite(v, deadline());
        ADD_FAILURE() << "an image short of the declaration was composited";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("does not cover the declared"), std::string::npos)
            << e.what();
      }
    }
    // A declaration never composited: the pipeline still closes.
    Pipeline q(*ctx.device, ctx.boot, cfg);
    q.declare({{0, 0, 10, 10}, 0}, deadline());
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(1, body));
}

}  // namespace
}  // namespace tw::pipeline
