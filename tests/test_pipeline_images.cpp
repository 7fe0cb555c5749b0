// Several images a rank (Pipeline::composite with a list): a job where rank 0
// holds three blocks (two next to each other in the chains, one further
// down, so it runs two stages of one tile), rank 1 none and rank 2 one must
// give the frame of a job with one image a rank, bit for bit, for each
// operator, in the one-call and the declared form; misuse is refused.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "scenes.hpp"
#include "tilewire/compositor/user_operator.hpp"
#include "tilewire/pipeline/pipeline.hpp"

namespace tw::pipeline {
namespace {

using compositor::Operator;
using compositor::PixelFormat;
using tw::support::Scene;

constexpr int kW = 200, kH = 150;

// The blocks A, B, C, D: front to back A (layer 5), B (4), D (3), C (1);
// placed so that some tiles have all four, some fewer.
struct Block {
  int x, y, w, h, layer;
};
constexpr Block kBlocks[4] = {
    {-10, 5, 150, 120, 5}, {30, -20, 160, 130, 4}, {40, 40, 170, 120, 1}, {0, 30, 190, 100, 3}};

struct BlockImage {
  tw::support::SceneLayer pixels;
  SourceImage view;
};
BlockImage block_image(int b, int frame) {
  BlockImage m;
  const Block& k = kBlocks[b];
  m.pixels = tw::support::scene_layer(Scene::random, 11 * b + frame, k.w, k.h);
  m.view.width = k.w;
  m.view.height = k.h;
  m.view.x = k.x + 7 * frame;
  m.view.y = k.y + 3 * frame;
  m.view.layer = k.layer;
  m.view.color = m.pixels.rgba8.data();
  // Depth: a plane per block, so the depth operator has a definite answer.
  m.pixels.depth.assign(static_cast<std::size_t>(k.w) * k.h,
                        0.1F * static_cast<float>(6 - k.layer));
  m.view.depth = m.pixels.depth.data();
  return m;
}

// A user operator with the built-in max's definition, so its frame can be
// held against the built-in one's.
std::shared_ptr<const compositor::UserOperator> user_max() {
  auto op = std::make_shared<compositor::UserOperator>();
  op->name = "channel_max";
  op->formats = {PixelFormat::rgba8};
  op->commutative = true;
  op->kernel =
      compositor::per_pixel<std::uint8_t>([](const compositor::UserPixel<std::uint8_t>& d,
                                             const compositor::UserPixel<std::uint8_t>& s) {
        compositor::UserPixel<std::uint8_t> r = d;
        for (int c = 0; c < 4; ++c)
          r.c[c] = std::max(d.c[c], s.c[c]);
        return r;
      });
  return op;
}

PipelineConfig config(Operator op, bool user) {
  PipelineConfig cfg;
  cfg.op = op;
  if (user) cfg.user_operator = user_max();
  cfg.vds_width = kW;
  cfg.vds_height = kH;
  cfg.tile_width = cfg.tile_height = 64;
  cfg.packet_bytes = 8192;
  cfg.max_images_per_rank = 4;
  cfg.displays = {{1, {0, 0, kW / 2, kH}}, {0, {kW / 2, 0, kW - kW / 2, kH}}};
  return cfg;
}

std::string frame_file(const std::string& tag, int frame, int display) {
  return ::testing::TempDir() + "tw-images-" + tag + "-" + std::to_string(frame) + "-" +
         std::to_string(display);
}

// Which blocks rank r holds in the job `several`: rank 0 A, B and C (B and
// A follow each other, C comes after rank 2's D), rank 1 none, rank 2 D;
// otherwise block r on rank r.
std::vector<int> blocks_of(int rank, bool several) {
  if (!several) return {rank};
  if (rank == 0) return {0, 1, 2};
  if (rank == 2) return {3};
  return {};
}

// One job: with one block a rank it writes its display frames under `tag`;
// with several it compares its own with those.
void run_job(Operator op, bool user, bool several, const std::string& tag) {
  constexpr int kFrames = 2;  // frame 0 one call, frame 1 declared
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    Pipeline p(*ctx.device, ctx.boot, config(op, user));
    for (int f = 0; f < kFrames; ++f) {
      std::vector<BlockImage> held;
      for (const int b : blocks_of(c.rank, several))
        held.push_back(block_image(b, f));
      std::vector<SourceImage> views;
      views.reserve(held.size());
      for (const BlockImage& h : held)
        views.push_back(h.view);
      const auto deadline = Deadline::after(std::chrono::seconds(60));
      if (f == 1) {
        std::vector<Declaration> decl;
        decl.reserve(views.size());
        for (const SourceImage& v : views)
          decl.push_back({{v.x, v.y, v.width, v.height}, v.layer});
        p.declare(decl, deadline);
      }
      const Framebuffer* fb = p.composite(views, deadline);
      if (fb == nullptr) continue;
      const std::string path = frame_file(tag, f, fb->display);
      if (!several) {
        std::ofstream(path, std::ios::binary)
            .write(reinterpret_cast<const char*>(fb->color.data()),
                   static_cast<std::streamsize>(fb->color.size()));
        continue;
      }
      std::ifstream in(path, std::ios::binary);
      const std::vector<char> want{std::istreambuf_iterator<char>(in), {}};
      ASSERT_EQ(want.size(), fb->color.size()) << path;
      std::size_t differ = 0;
      for (std::size_t i = 0; i < want.size(); ++i)
        differ += static_cast<std::byte>(want[i]) != fb->color[i];
      EXPECT_EQ(differ, 0U) << "frame " << f << " display " << fb->display << ": " << differ
                            << " bytes differ from one image a rank";
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(several ? 3 : 4, body));
}

struct Case {
  Operator op;
  bool user;
  const char* name;
};
void PrintTo(const Case& c, std::ostream* os) {
  *os << c.name;
}
class SeveralImages : public ::testing::TestWithParam<Case> {};

void remove_frames(const std::string& tag) {
  for (int f = 0; f < 2; ++f)
    for (int d = 0; d < 2; ++d)
      std::remove(frame_file(tag, f, d).c_str());
}

TEST_P(SeveralImages, ARanksBlocksGiveTheFrameOfOneBlockARankBitForBit) {
  const std::string tag = GetParam().name;
  run_job(GetParam().op, GetParam().user, false, tag);
  run_job(GetParam().op, GetParam().user, true, tag);
  remove_frames(tag);
}

INSTANTIATE_TEST_SUITE_P(Operators, SeveralImages,
                         ::testing::Values(Case{Operator::under, false, "under"},
                                           Case{Operator::over, false, "over"},
                                           Case{Operator::depth, false, "depth"},
                                           Case{Operator::max, true, "user_max"}),
                         [](const auto& p) { return std::string(p.param.name); });

// The user operator's frame (several images through its kernel, written
// beside its inputs) against the built-in max, which it defines again.
TEST(SeveralImagesUser, AUserOperatorMatchesTheBuiltInItRestates) {
  run_job(Operator::max, false, false, "max_against_user");  // built-in, one block a rank
  run_job(Operator::max, true, true, "max_against_user");    // the user's, several
  remove_frames("max_against_user");
}

TEST(SeveralImagesMisuse, TooManyImagesOrDeclarationsAreRefusedWithTheReason) {
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg = config(Operator::under, false);
    cfg.max_images_per_rank = 2;
    cfg.displays.clear();
    Pipeline p(*ctx.device, ctx.boot, cfg);
    const BlockImage a = block_image(0, 0), b = block_image(1, 0), d = block_image(2, 0);
    const SourceImage three[] = {a.view, b.view, d.view};
    const auto deadline = [] { return Deadline::after(std::chrono::seconds(30)); };
    try {
      (void)p.composite(three, deadline());
      ADD_FAILURE() << "three images were taken by a pipeline of two a rank";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("3 images handed in, more than max_images_per_rank 2"),
                std::string::npos)
          << e.what();
    }
    const Declaration two[] = {{{0, 0, 10, 10}, 0}, {{5, 5, 10, 10}, 1}};
    p.declare(two, deadline());
    try {
      (void)p.composite(std::span(three, 1), deadline());
      ADD_FAILURE() << "one image was taken for two declared";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("1 images for 2 declared"), std::string::npos)
          << e.what();
    }
    // Zero images: a rank with nothing to show this frame still composites.
    EXPECT_NO_THROW((void)p.composite(std::span<const SourceImage>{}, deadline()));
    cfg.max_images_per_rank = tw::routing::kMaxImagesPerRank + 1;
    try {
      Pipeline q(*ctx.device, ctx.boot, cfg);
      ADD_FAILURE() << "a pipeline of 129 images a rank was built";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("max_images_per_rank 129 is outside 1..128"),
                std::string::npos)
          << e.what();
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(1, body));
}

}  // namespace
}  // namespace tw::pipeline
