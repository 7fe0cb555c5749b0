// Predicted layouts (PipelineConfig::predictor): every rank computes every
// rank's declaration, the frame runs without an exchange and is the
// exchanged frame bit for bit; a rank whose prediction differs is named.
#include <gtest/gtest.h>
#include <sys/mman.h>

#include <atomic>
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

constexpr int kW = 256, kH = 192;

// Where rank r's image lands in frame f, and its layer: what a renderer
// knows from its brick and the frame's camera, here an orbit of offsets.
Declaration placement(int rank, std::uint32_t frame) {
  const int w = 120 + 8 * rank, h = 90 + 6 * rank;
  const int x = static_cast<int>((static_cast<unsigned>(rank) * 53U + frame * 29U) % kW) - 40;
  const int y = static_cast<int>((static_cast<unsigned>(rank) * 31U + frame * 17U) % kH) - 30;
  return {{x, y, w, h}, static_cast<std::int32_t>((static_cast<unsigned>(rank) + frame) % 4)};
}

struct Rendered {
  tw::support::SceneLayer layer;
  SourceImage view;
};
Rendered render(int rank, std::uint32_t frame) {
  const Declaration d = placement(rank, frame);
  Rendered r;
  r.layer =
      tw::support::scene_layer(Scene::random, rank + static_cast<int>(frame), d.rect.w, d.rect.h);
  r.view.x = d.rect.x;
  r.view.y = d.rect.y;
  r.view.width = d.rect.w;
  r.view.height = d.rect.h;
  r.view.layer = d.layer;
  r.view.color = r.layer.rgba8.data();
  return r;
}

PipelineConfig config() {
  PipelineConfig cfg;
  cfg.op = Operator::under;
  cfg.vds_width = kW;
  cfg.vds_height = kH;
  cfg.tile_width = cfg.tile_height = 64;
  cfg.packet_bytes = 8192;
  cfg.displays = {{0, {0, 0, kW, kH / 2}}, {3, {0, kH / 2, kW, kH - kH / 2}}};
  return cfg;
}

void predict_all(std::uint32_t frame, std::span<Declaration> out) {
  for (std::size_t r = 0; r < out.size(); ++r)
    out[r] = placement(static_cast<int>(r), frame);
}

TEST(PipelinePredict, PredictedFramesAreTheExchangedFramesBitForBit) {
  constexpr int kRanks = 4, kFrames = 6;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig exchanged_cfg = config();
    exchanged_cfg.trim_to_active = false;  // the prediction is the whole image too
    PipelineConfig predicted_cfg = config();
    predicted_cfg.predictor = predict_all;
    Pipeline exchanged(*ctx.device, ctx.boot, exchanged_cfg);
    Pipeline predicted(*ctx.device, ctx.boot, predicted_cfg);
    for (std::uint32_t f = 0; f < kFrames; ++f) {
      const Rendered img = render(c.rank, f);
      const auto deadline = Deadline::after(std::chrono::seconds(60));
      const Framebuffer* want = exchanged.composite(img.view, deadline);
      std::vector<std::byte> want_color;
      if (want != nullptr) want_color = want->color;
      const Framebuffer* got = predicted.composite(img.view, deadline);
      ASSERT_EQ(got != nullptr, want != nullptr);
      if (got != nullptr) {
        EXPECT_TRUE(got->color == want_color) << "frame " << f << ", rank " << c.rank;
      }
      const FrameStats& st = predicted.stats();
      EXPECT_TRUE(st.predicted);
      EXPECT_EQ(st.exchange_ns, 0);
      EXPECT_FALSE(exchanged.stats().predicted);
      EXPECT_EQ(predicted.layout().sources.size(), exchanged.layout().sources.size());
    }
    ctx.boot.barrier();  // tearing down is collective
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// Rank 1 predicts rank 2 elsewhere: its routes differ from everyone's, and
// the first packet that crosses between the two layouts names it. Every
// rank fails well before its deadline.
TEST(PipelinePredict, ARankWhosePredictionDiffersIsCaught) {
  constexpr int kRanks = 4;
  void* mem = mmap(nullptr, sizeof(std::atomic<int>) * 2, PROT_READ | PROT_WRITE,
                   MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  auto* named = new (mem) std::atomic<int>[2] {};
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = config();
    const int me = c.rank;
    cfg.predictor = [me](std::uint32_t frame, std::span<Declaration> out) {
      predict_all(frame, out);
      if (me == 1) out[2].rect.x += 100;  // a wrong view of rank 2
    };
    Pipeline p(*ctx.device, ctx.boot, cfg);
    const Rendered img = render(c.rank, 0);
    const Deadline deadline = Deadline::after(std::chrono::seconds(30));
    try {
      (void)p.composite(img.view, deadline);
      // A rank can finish a frame the disagreement never reached.
    } catch (const Error& e) {
      EXPECT_FALSE(deadline.expired()) << e.what();
      if (std::string(e.what()).find("predicted layouts disagree") != std::string::npos)
        named[0].fetch_add(1);
      named[1].fetch_add(1);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
  EXPECT_GE(named[0].load(), 1) << "no rank named the disagreement";
  EXPECT_GE(named[1].load(), 2) << "the frame went on for most ranks";
  munmap(mem, sizeof(std::atomic<int>) * 2);
}

TEST(PipelinePredict, DeclareWithAPredictorIsRefused) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = config();
    cfg.displays.clear();
    cfg.predictor = predict_all;
    Pipeline p(*ctx.device, ctx.boot, cfg);
    try {
      p.declare(placement(0, 0), Deadline::after(std::chrono::seconds(10)));
      ADD_FAILURE() << "declare() was accepted beside a predictor";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("predictor declares every rank"), std::string::npos)
          << e.what();
    }
    const Rendered img = render(0, 0);
    (void)p.composite(img.view, Deadline::after(std::chrono::seconds(10)));
    EXPECT_TRUE(p.stats().predicted);
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(1, body));
}

}  // namespace
}  // namespace tw::pipeline
