// The pipeline layer end to end with real processes: random layouts, every
// operator and format, 1..4 displays, against a serial reference composite of
// the same inputs; a rank that dies mid-frame. (The router alone:
// test_routing.cpp.)
#include <gtest/gtest.h>
#include <sys/mman.h>

#include <array>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <thread>

#include <unistd.h>

#include "multiprocess.hpp"
#include "rank_context.hpp"
#include "sanitizer.hpp"
#include "scenes.hpp"
#include "tilewire/compositor/kernels.hpp"
#include "tilewire/compositor/precision.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/routing/router.hpp"
#include "tilewire/verbs/host.hpp"

namespace tw::pipeline {
namespace {

using compositor::Operator;
using compositor::PixelFormat;

// ---- end to end ------------------------------------------------------------

// One rank's image for frame `frame` of scene `seed`: deterministic, so the
// display rank regenerates every input for its reference.
struct TestImage {
  SourceImage view;
  std::vector<std::byte> color;
  std::vector<float> depth;
};

void make_image(TestImage& out, std::uint32_t seed, int rank, int frame, PixelFormat f, Operator op,
                int vds_w, int vds_h) {
  std::mt19937 rng(seed * 7919U + static_cast<unsigned>(rank) * 131U +
                   static_cast<unsigned>(frame));
  SourceImage& v = out.view;
  v.format = f;
  v.width = rng() % 10 == 0 ? 0 : 1 + static_cast<int>(rng() % static_cast<unsigned>(vds_w));
  v.height = 1 + static_cast<int>(rng() % static_cast<unsigned>(vds_h));
  v.x =
      static_cast<int>(rng() % static_cast<unsigned>(vds_w + 40)) - 40;  // some partly off the VDS
  v.y = static_cast<int>(rng() % static_cast<unsigned>(vds_h + 40)) - 40;
  v.layer = static_cast<int>(rng() % 3);  // ties on purpose
  const std::size_t n = static_cast<std::size_t>(v.width) * static_cast<std::size_t>(v.height);
  const std::size_t bpp = compositor::bytes_per_pixel(f);
  out.color.assign(n * bpp, std::byte{0});
  out.depth.assign(op == Operator::depth ? n : 0, INFINITY);
  // A transparent margin (trimmed away by the bounding box) around content.
  const int mx = v.width / 5, my = v.height / 5;
  for (int y = my; y < v.height - my; ++y)
    for (int x = mx; x < v.width - mx; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(v.width) +
                            static_cast<std::size_t>(x);
      const double a = rng() % 6 == 0 ? 1.0 : (rng() % 1000) / 999.0;
      double c[4];
      for (int k = 0; k < 3; ++k)
        c[k] = a * (rng() % 1000) / 999.0;
      c[3] = a;
      if (f == PixelFormat::rgba8) {
        for (int k = 0; k < 4; ++k)
          out.color[4 * i + k] = static_cast<std::byte>(std::lround(c[k] * 255));
      } else if (f == PixelFormat::rgba16) {
        std::uint16_t q[4];
        for (int k = 0; k < 4; ++k)
          q[k] = static_cast<std::uint16_t>(std::lround(c[k] * 65535));
        std::memcpy(out.color.data() + 8 * i, q, 8);
      } else {
        float q[4];
        for (int k = 0; k < 4; ++k)
          q[k] = static_cast<float>(c[k]);
        std::memcpy(out.color.data() + 16 * i, q, 16);
      }
      if (op == Operator::depth) {
        const unsigned r = rng() % 16;
        out.depth[i] = r == 0 ? NAN : (r == 1 ? INFINITY : static_cast<float>(r % 5));  // ties
      }
    }
  v.color = out.color.data();
  v.depth = op == Operator::depth ? out.depth.data() : nullptr;
  v.stride = 0;
}

// Serial reference: every source composited into the display rectangle in
// pipeline order (the same grouping the pipeline uses).
Framebuffer reference(std::uint32_t seed, int ranks, int frame, const PipelineConfig& cfg,
                      const Rect& display) {
  std::vector<TestImage> imgs(static_cast<std::size_t>(ranks));
  std::vector<Source> order;
  for (int r = 0; r < ranks; ++r) {
    make_image(imgs[static_cast<std::size_t>(r)], seed, r, frame, cfg.format, cfg.op, cfg.vds_width,
               cfg.vds_height);
    const SourceImage& v = imgs[static_cast<std::size_t>(r)].view;
    order.push_back({r, {v.x, v.y, v.width, v.height}, v.layer});
  }
  const routing::Order o = routing::order_for(cfg.op);
  std::sort(order.begin(), order.end(),
            [&](const Source& a, const Source& b) { return order_key(a, o) < order_key(b, o); });
  Framebuffer fb;
  fb.reset(cfg.format, display, 0, cfg.op == Operator::depth);
  const std::size_t bpp = compositor::bytes_per_pixel(cfg.format);
  for (const Source& s : order) {
    const SourceImage& v = imgs[static_cast<std::size_t>(s.rank)].view;
    const Rect c = intersect(intersect(s.rect, Rect{0, 0, cfg.vds_width, cfg.vds_height}), display);
    for (int y = c.y; y < c.bottom(); ++y) {
      const std::size_t to =
          static_cast<std::size_t>(y - display.y) * static_cast<std::size_t>(display.w) +
          static_cast<std::size_t>(c.x - display.x);
      const std::size_t from =
          static_cast<std::size_t>(y - v.y) * static_cast<std::size_t>(v.width) +
          static_cast<std::size_t>(c.x - v.x);
      compositor::composite(cfg.op, cfg.format, fb.color.data() + to * bpp,
                            fb.depth.empty() ? nullptr : fb.depth.data() + to,
                            static_cast<const std::byte*>(v.color) + from * bpp,
                            v.depth != nullptr ? v.depth + from : nullptr,
                            static_cast<std::size_t>(c.w));
    }
  }
  return fb;
}

// An independent reference, sharing nothing with the library: float64
// pixels, its own sort (larger layer first, then smaller rank), the
// operators written out. Returns the largest difference from `fb` in 8-bit
// LSB beyond the error bound for the number of layers at each pixel (so 0
// when the pipeline is within its bound everywhere).
double excess_over_independent_reference(std::uint32_t seed, int ranks, int frame,
                                         const PipelineConfig& cfg, const Framebuffer& fb,
                                         double frame_bound = -1) {
  std::vector<TestImage> imgs(static_cast<std::size_t>(ranks));
  std::vector<int> front_to_back;
  for (int r = 0; r < ranks; ++r) {
    make_image(imgs[static_cast<std::size_t>(r)], seed, r, frame, cfg.format, cfg.op, cfg.vds_width,
               cfg.vds_height);
    front_to_back.push_back(r);
  }
  std::stable_sort(front_to_back.begin(), front_to_back.end(), [&](int a, int b) {
    return imgs[static_cast<std::size_t>(a)].view.layer >
           imgs[static_cast<std::size_t>(b)].view.layer;
  });
  const double q = cfg.format == PixelFormat::rgba8    ? 255.0
                   : cfg.format == PixelFormat::rgba16 ? 65535.0
                                                       : 1.0;
  const auto value = [&](const std::byte* px, int k) -> double {
    if (cfg.format == PixelFormat::rgba8)
      return static_cast<double>(std::to_integer<int>(px[k])) / q;
    if (cfg.format == PixelFormat::rgba16) {
      std::uint16_t v;
      std::memcpy(&v, px + 2 * k, 2);
      return v / q;
    }
    float v;
    std::memcpy(&v, px + 4 * k, 4);
    return v;
  };
  const std::size_t bpp = compositor::bytes_per_pixel(cfg.format);
  double excess = 0;
  for (int y = fb.rect.y; y < fb.rect.bottom(); ++y)
    for (int x = fb.rect.x; x < fb.rect.right(); ++x) {
      double acc[4] = {0, 0, 0, 0};
      double z = INFINITY;
      int layers = 0;
      for (const int r : front_to_back) {
        const SourceImage& v = imgs[static_cast<std::size_t>(r)].view;
        if (x < std::max(v.x, 0) || x >= std::min(v.x + v.width, cfg.vds_width) ||
            y < std::max(v.y, 0) || y >= std::min(v.y + v.height, cfg.vds_height))
          continue;
        ++layers;
        const std::size_t i =
            static_cast<std::size_t>(y - v.y) * static_cast<std::size_t>(v.width) +
            static_cast<std::size_t>(x - v.x);
        const std::byte* px = static_cast<const std::byte*>(v.color) + i * bpp;
        double s[4];
        for (int k = 0; k < 4; ++k)
          s[k] = value(px, k);
        switch (cfg.op) {
          case Operator::under:  // front to back
          case Operator::over:   // the same image, reached from the other end
            for (int k = 0; k < 3; ++k)
              acc[k] += (1 - acc[3]) * s[k];
            acc[3] += (1 - acc[3]) * s[3];
            break;
          case Operator::depth: {
            const double sz = v.depth[i];
            if (sz < z || (std::isnan(z) && !std::isnan(sz))) {
              z = sz;
              std::copy(s, s + 4, acc);
            }
            break;
          }
          case Operator::max:
            for (int k = 0; k < 4; ++k)
              acc[k] = std::max(acc[k], s[k]);
            break;
          case Operator::add:
            for (int k = 0; k < 4; ++k)
              acc[k] = std::min(1.0, acc[k] + s[k]);
            break;
        }
      }
      const std::size_t o =
          static_cast<std::size_t>(y - fb.rect.y) * static_cast<std::size_t>(fb.rect.w) +
          static_cast<std::size_t>(x - fb.rect.x);
      const double bound =
          frame_bound >= 0 ? frame_bound
                           : compositor::error_bound_lsb(cfg.op, cfg.format, std::max(layers, 1));
      for (int k = 0; k < 4; ++k)
        excess = std::max(excess,
                          255.0 * std::abs(value(fb.color.data() + o * bpp, k) - acc[k]) - bound);
    }
  return excess;
}

struct E2E {
  int ranks;
  Operator op;
  PixelFormat format;
  int displays;
  bool mixed = false;  // default error budget: wider intermediates, not bit-exact
};

std::string e2e_name(const ::testing::TestParamInfo<E2E>& i) {
  return "n" + std::to_string(i.param.ranks) + "_" +
         std::string(compositor::operator_name(i.param.op)) + "_" +
         std::string(compositor::format_name(i.param.format)) + "_d" +
         std::to_string(i.param.displays) + (i.param.mixed ? "_mixed" : "");
}

class PipelineEndToEnd : public ::testing::TestWithParam<E2E> {};

TEST_P(PipelineEndToEnd, EqualsTheSerialReferenceBitForBit) {
  const E2E p = GetParam();
  const int frames = static_cast<int>(std::max<long>(2, tw::testing::scaled(4)));
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    std::mt19937 rng(static_cast<unsigned>(p.ranks * 31 + p.displays));
    PipelineConfig cfg;
    cfg.op = p.op;
    cfg.format = p.format;
    cfg.vds_width = 300 + static_cast<int>(rng() % 200);
    cfg.vds_height = 200 + static_cast<int>(rng() % 100);
    cfg.tile_width = 64 + static_cast<int>(rng() % 64);  // edge tiles narrower
    cfg.tile_height = 48 + static_cast<int>(rng() % 64);
    cfg.packet_bytes = 4096 + (rng() % 3) * 4096;  // several packets per tile
    cfg.channel_slots = 8;                         // small rings: credit stalls happen
    // One format throughout, as the serial reference composites; mixed
    // cases keep the default budget and are held to the frame's bound.
    if (!p.mixed) cfg.error_budget_lsb = PipelineConfig::kSpeedFirst;
    for (int d = 0; d < p.displays; ++d) {  // a 2-row wall when there are 4
      const int cols = p.displays == 4 ? 2 : p.displays, rows = p.displays == 4 ? 2 : 1;
      const int cx = d % cols, cy = d / cols;
      const int x0 = cfg.vds_width * cx / cols, x1 = cfg.vds_width * (cx + 1) / cols;
      const int y0 = cfg.vds_height * cy / rows, y1 = cfg.vds_height * (cy + 1) / rows;
      // Display ranks from the top down, so rank 0 is not always the display.
      cfg.displays.push_back({p.ranks - 1 - d, {x0, y0, x1 - x0, y1 - y0}});
    }
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    const std::uint32_t seed = 1234;
    for (int f = 0; f < frames; ++f) {
      TestImage img;
      make_image(img, seed, c.rank, f, cfg.format, cfg.op, cfg.vds_width, cfg.vds_height);
      const Framebuffer* fb = pipe.composite(img.view, Deadline::after(std::chrono::seconds(60)));
      const bool shows = std::any_of(cfg.displays.begin(), cfg.displays.end(),
                                     [&](const Display& d) { return d.rank == c.rank; });
      ASSERT_EQ(fb != nullptr, shows);
      if (fb == nullptr) continue;
      if (p.mixed) {
        EXPECT_LE(excess_over_independent_reference(seed, p.ranks, f, cfg, *fb,
                                                    pipe.stats().error_bound_lsb),
                  1e-9)
            << "frame " << f << ", display rank " << c.rank;
        continue;
      }
      const Framebuffer want = reference(seed, p.ranks, f, cfg, fb->rect);
      std::size_t diff = 0;
      std::size_t first = want.color.size();
      for (std::size_t i = 0; i < want.color.size(); ++i)
        if (want.color[i] != fb->color[i] && diff++ == 0) first = i;
      if (first < want.color.size() && cfg.format == PixelFormat::rgba32f) {
        float a, b;
        std::memcpy(&a, &want.color[first & ~std::size_t{3}], 4);
        std::memcpy(&b, &fb->color[first & ~std::size_t{3}], 4);
        ADD_FAILURE() << "first difference at byte " << first << ": want " << a << " got " << b;
      }
      for (std::size_t i = 0; i < want.depth.size(); ++i)
        diff += std::memcmp(&want.depth[i], &fb->depth[i], sizeof(float)) != 0;
      EXPECT_EQ(diff, 0U) << "frame " << f << ", display rank " << c.rank << " " << fb->rect.w
                          << "x" << fb->rect.h << "+" << fb->rect.x << "+" << fb->rect.y;
      // And within the error bound of a reference that shares nothing with
      // the library (a shared bug in kernels and order would pass the above).
      EXPECT_LE(excess_over_independent_reference(seed, p.ranks, f, cfg, *fb), 1e-9)
          << "frame " << f << ", display rank " << c.rank;
      const FrameStats& st = pipe.stats();
      EXPECT_EQ(st.frame, static_cast<std::uint32_t>(f));
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(p.ranks, body));
}

// ---- soak -------------------------------------------------------------------

// Open descriptors and resident bytes of this process.
std::size_t open_fds() {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/self/fd"))
    ++n;
  return n;
}
std::size_t resident_bytes() {
  std::ifstream f("/proc/self/statm");
  std::size_t pages = 0, resident = 0;
  f >> pages >> resident;
  return resident * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
}

// Random pipelines (operator, format, tiles, packets, displays) one after
// another at N = 4, each for a few frames of random layouts, every rank
// late by a random 0-2 ms before each frame, pairs closing after one idle
// frame (so the routes' churn connects and closes all the time); every
// frame equals the serial reference bit for bit and is within its bound of
// the independent one. Between pipelines every rank's open descriptors are
// back to where they were and its resident memory stays flat. Short in the
// suite; TW_TEST_SCALE=50 for a long run.
TEST(Soak, RandomPipelinesFramesAndDelaysStayExactAndFlat) {
  constexpr int kRanks = 4;
  const int pipelines = static_cast<int>(std::max<long>(3, tw::testing::scaled(6)));
  constexpr int kFrames = 6;
  auto body = [&](const verbs::BootstrapConfig& c) {
    setenv("TW_IDLE_FRAMES", "1", 1);
    tw::testing::RankContext ctx(c, 64);
    std::mt19937 delays(static_cast<unsigned>(c.rank) * 7919U + 17U);
    std::size_t fds_base = 0, rss_base = 0;
    std::uint64_t frames_checked = 0;
    for (int e = 0; e < pipelines; ++e) {
      std::mt19937 rng(static_cast<unsigned>(e) * 104729U + 5U);  // the same on every rank
      const Operator ops[] = {Operator::under, Operator::over, Operator::depth, Operator::max,
                              Operator::add};
      const PixelFormat fmts[] = {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f};
      PipelineConfig cfg;
      cfg.op = ops[rng() % 5];
      cfg.format = fmts[rng() % 3];
      cfg.vds_width = 160 + static_cast<int>(rng() % 200);
      cfg.vds_height = 120 + static_cast<int>(rng() % 120);
      cfg.tile_width = 32 + static_cast<int>(rng() % 64);
      cfg.tile_height = 32 + static_cast<int>(rng() % 64);
      cfg.packet_bytes = 4096 * (1 + rng() % 3);
      cfg.channel_slots = 8;
      cfg.error_budget_lsb = PipelineConfig::kSpeedFirst;
      const int displays = 1 + static_cast<int>(rng() % 2);
      const int first_display = static_cast<int>(rng() % kRanks);
      for (int d = 0; d < displays; ++d) {
        const int x0 = cfg.vds_width * d / displays, x1 = cfg.vds_width * (d + 1) / displays;
        cfg.displays.push_back({(first_display + d) % kRanks, {x0, 0, x1 - x0, cfg.vds_height}});
      }
      {
        Pipeline pipe(*ctx.device, ctx.boot, cfg);
        const std::uint32_t seed = 900 + static_cast<std::uint32_t>(e);
        for (int f = 0; f < kFrames; ++f) {
          TestImage img;
          make_image(img, seed, c.rank, f, cfg.format, cfg.op, cfg.vds_width, cfg.vds_height);
          // A perturbation, not a synchronisation: ranks arrive in a
          // different order every frame.
          std::this_thread::sleep_for(std::chrono::microseconds(delays() % 2000));
          const Framebuffer* fb =
              pipe.composite(img.view, Deadline::after(std::chrono::seconds(60)));
          if (fb == nullptr) continue;
          const Framebuffer want = reference(seed, kRanks, f, cfg, fb->rect);
          ASSERT_EQ(want.color, fb->color)
              << "pipeline " << e << " (" << compositor::operator_name(cfg.op) << ", "
              << compositor::format_name(cfg.format) << ") frame " << f << ", display rank "
              << c.rank;
          ASSERT_EQ(want.depth.size(), fb->depth.size());
          ASSERT_TRUE(want.depth.empty() || std::memcmp(want.depth.data(), fb->depth.data(),
                                                        want.depth.size() * sizeof(float)) == 0)
              << "pipeline " << e << " frame " << f;
          EXPECT_LE(excess_over_independent_reference(seed, kRanks, f, cfg, *fb), 1e-9)
              << "pipeline " << e << " frame " << f;
          ++frames_checked;
        }
        ctx.boot.barrier();  // no rank tears down while another is in the frame
      }
      ctx.boot.barrier();
      if (e == 0) {
        fds_base = open_fds();
        rss_base = resident_bytes();
        continue;
      }
      EXPECT_EQ(open_fds(), fds_base) << "after pipeline " << e;
      // ASan's quarantine keeps freed memory on purpose.
      if (!test::kAddressSanitizer) {
        EXPECT_LE(resident_bytes(), rss_base + (16U << 20)) << "after pipeline " << e;
      }
    }
    unsetenv("TW_IDLE_FRAMES");
    // Some rank displays in every pipeline: the frames were checked somewhere.
    const auto counts = ctx.boot.allgather(std::as_bytes(std::span(&frames_checked, 1)));
    std::uint64_t total = 0;
    for (const auto& b : counts) {
      std::uint64_t v = 0;
      std::memcpy(&v, b.data(), sizeof(v));
      total += v;
    }
    EXPECT_GE(total, static_cast<std::uint64_t>(pipelines * kFrames));
    if (c.rank == 0)
      std::printf(
          "soak: %d pipelines, %llu frames checked; rank 0: %zu -> %zu descriptors, "
          "%.1f -> %.1f MiB resident\n",
          pipelines, static_cast<unsigned long long>(total), fds_base, open_fds(),
          static_cast<double>(rss_base) / 1048576.0,
          static_cast<double>(resident_bytes()) / 1048576.0);
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

std::vector<E2E> e2e_cases() {
  std::vector<E2E> v;
  const Operator ops[] = {Operator::under, Operator::over, Operator::depth, Operator::max,
                          Operator::add};
  const PixelFormat fmts[] = {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f};
  // Every operator x format at N = 3 with two displays; the rank and display
  // axes with under/rgba8 and over/rgba16.
  for (Operator op : ops)
    for (PixelFormat f : fmts)
      v.push_back({3, op, f, 2});
  for (int n : {1, 2, 4, 5, 8}) {
    v.push_back({n, Operator::under, PixelFormat::rgba8, 1});
    v.push_back({n, Operator::over, PixelFormat::rgba16, std::min(n, 4)});
  }
  v.push_back({8, Operator::depth, PixelFormat::rgba8, 4});
  v.push_back({6, Operator::add, PixelFormat::rgba32f, 3});
  // Mixed precision on random layouts, walls and edge tiles.
  for (Operator op : {Operator::under, Operator::over}) {
    v.push_back({5, op, PixelFormat::rgba8, 4, true});
    v.push_back({3, op, PixelFormat::rgba16, 2, true});
  }
  return v;
}

INSTANTIATE_TEST_SUITE_P(Cases, PipelineEndToEnd, ::testing::ValuesIn(e2e_cases()), e2e_name);

// ---- mixed precision ---------------------------------------------------------

// The hard cases, one scene each (rank r holds layer r): random,
// alternating, saturated, gaps, thin (support/scenes.hpp).
using tw::support::Scene;

// Rank r's full-VDS RGBA8 image in `scene` (support/scenes.hpp draws it;
// the reference below is this test's own).
std::vector<std::uint8_t> full_image(Scene scene, int rank, int w, int h) {
  return tw::support::scene_layer(scene, rank, w, h).rgba8;
}

struct Mixed {
  int ranks;
  Operator op;
  Scene scene = Scene::random;
};

class MixedPrecision : public ::testing::TestWithParam<Mixed> {};

// With the default budget (0.55 LSB) RGBA8 in and out: partial composites
// travel wider, and every pixel of the frame is within 0.55 LSB of float64
// (front to back for under, back to front for over; rank r at layer r).
TEST_P(MixedPrecision, RGBA8FramesAreCorrectlyRoundedUpToAHair) {
  const Mixed m = GetParam();
  constexpr int kW = 160, kH = 96;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.op = m.op;
    cfg.vds_width = kW;
    cfg.vds_height = kH;
    cfg.tile_width = cfg.tile_height = 64;
    cfg.packet_bytes = 64 * 8 * 16;  // 16 rows of RGBA16 a packet
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    const auto pixels = full_image(m.scene, c.rank, kW, kH);
    SourceImage img;
    img.width = kW;
    img.height = kH;
    img.color = pixels.data();
    img.layer = c.rank;
    const Framebuffer* fb = pipe.composite(img, Deadline::after(std::chrono::seconds(60)));
    const FrameStats& mine = pipe.stats();
    // Every tile's chain: the head sends its own pixels as they are, middle
    // stages the wide intermediate, the last stage (rounded) to rank 0. (The
    // scenes with empty layers have shorter chains: those ranks drop out.)
    const bool every_rank_in_chain = m.scene != Scene::alternating && m.scene != Scene::gaps;
    const int head = m.op == Operator::under ? m.ranks - 1 : 0;
    const int last = m.ranks - 1 - head;
    const std::uint64_t narrow = mine.bytes_sent_by_format[static_cast<int>(PixelFormat::rgba8)];
    const std::uint64_t wide = mine.bytes_sent_by_format[static_cast<int>(mine.intermediate)];
    if (every_rank_in_chain && (c.rank == head || c.rank == last)) {
      if (mine.intermediate != PixelFormat::rgba8) {
        EXPECT_EQ(wide, 0U) << "rank " << c.rank;
      }
      if (c.rank != 0) {
        EXPECT_GT(narrow, 0U) << "rank " << c.rank;
      }
    } else if (every_rank_in_chain) {
      EXPECT_EQ(narrow, 0U) << "rank " << c.rank;
      EXPECT_GT(wide, 0U) << "rank " << c.rank;
    }
    if (c.rank == 0) {
      ASSERT_NE(fb, nullptr);
      const FrameStats& st = pipe.stats();
      if (m.ranks > 2) {  // two layers are correctly rounded in RGBA8 already
        EXPECT_NE(st.intermediate, PixelFormat::rgba8) << "the budget needs a wider intermediate";
      }
      EXPECT_LE(st.error_bound_lsb, 0.55);
      std::vector<std::vector<std::uint8_t>> all;
      for (int r = 0; r < m.ranks; ++r)
        all.push_back(full_image(m.scene, r, kW, kH));
      double worst = 0;
      for (std::size_t i = 0; i < static_cast<std::size_t>(kW) * kH * 4; i += 4) {
        double acc[4] = {0, 0, 0, 0};
        for (int r = m.ranks - 1; r >= 0; --r) {  // front (largest layer) to back
          const std::uint8_t* s = all[static_cast<std::size_t>(r)].data() + i;
          const double behind = 1 - acc[3];
          for (int k = 0; k < 4; ++k)
            acc[k] += behind * s[k] / 255.0;
        }
        const auto* got = reinterpret_cast<const std::uint8_t*>(fb->color.data()) + i;
        for (int k = 0; k < 4; ++k)
          worst = std::max(worst, std::abs(got[k] - 255.0 * acc[k]));
      }
      EXPECT_LE(worst, 0.55) << m.ranks << " layers";
      EXPECT_LE(worst, st.error_bound_lsb + 1e-9);
      std::printf(
          "mixed precision, %d layers %s %s: intermediate %s, max error %.4f LSB (bound %.4f)\n",
          m.ranks, std::string(compositor::operator_name(m.op)).c_str(),
          std::string(tw::support::scene_name(m.scene)).c_str(),
          std::string(compositor::format_name(st.intermediate)).c_str(), worst, st.error_bound_lsb);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(m.ranks, body));
}

std::vector<Mixed> mixed_cases() {
  std::vector<Mixed> v;
  for (Operator op : {Operator::under, Operator::over}) {
    for (int n : {2, 4, 8})
      v.push_back({n, op, Scene::random});
    for (Scene sc : {Scene::alternating, Scene::saturated, Scene::gaps, Scene::thin})
      v.push_back({8, op, sc});
  }
  return v;
}

INSTANTIATE_TEST_SUITE_P(Layers, MixedPrecision, ::testing::ValuesIn(mixed_cases()),
                         [](const ::testing::TestParamInfo<Mixed>& i) {
                           return "n" + std::to_string(i.param.ranks) + "_" +
                                  std::string(compositor::operator_name(i.param.op)) + "_" +
                                  std::string(tw::support::scene_name(i.param.scene));
                         });

// Each tile takes the intermediate its own layer count needs: with a tight
// budget (0.51 LSB) a tile of 3 layers travels in RGBA16 and, in the same
// frame, a tile of 6 layers in RGBA32F. Ranks 0-2 cover both tiles, ranks
// 3-5 the right one only; rank 1 is a middle stage of both chains.
TEST(MixedPrecision, EachTileTakesTheIntermediateOfItsOwnDepth) {
  constexpr int kRanks = 6, kT = 64, kBoth = 3;
  constexpr double kBudget = 0.51;
  const PixelFormat shallow =
      compositor::choose_intermediate(Operator::under, PixelFormat::rgba8, kBoth, kBudget)
          .intermediate;
  const PixelFormat deep =
      compositor::choose_intermediate(Operator::under, PixelFormat::rgba8, kRanks, kBudget)
          .intermediate;
  ASSERT_NE(shallow, deep) << "the budget no longer separates 3 from 6 layers";
  const auto image_of = [&](int rank) {
    return full_image(Scene::random, rank, rank < kBoth ? 2 * kT : kT, kT);
  };
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = 2 * kT;
    cfg.vds_height = kT;
    cfg.tile_width = cfg.tile_height = kT;
    cfg.error_budget_lsb = kBudget;
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    const auto pixels = image_of(c.rank);
    SourceImage img;
    img.x = c.rank < kBoth ? 0 : kT;
    img.width = c.rank < kBoth ? 2 * kT : kT;
    img.height = kT;
    img.color = pixels.data();
    img.layer = c.rank;
    const Framebuffer* fb = pipe.composite(img, Deadline::after(std::chrono::seconds(60)));
    const FrameStats& st = pipe.stats();
    if (c.rank == 1) {
      EXPECT_GT(st.bytes_sent_by_format[static_cast<int>(shallow)], 0U);
      EXPECT_GT(st.bytes_sent_by_format[static_cast<int>(deep)], 0U);
      EXPECT_EQ(st.intermediate, deep);
    }
    if (c.rank == 0) {
      ASSERT_NE(fb, nullptr);
      std::vector<std::vector<std::uint8_t>> all;
      for (int r = 0; r < kRanks; ++r)
        all.push_back(image_of(r));
      double worst = 0;
      for (int y = 0; y < kT; ++y)
        for (int x = 0; x < 2 * kT; ++x) {
          double acc[4] = {0, 0, 0, 0};
          for (int r = kRanks - 1; r >= 0; --r) {  // front (largest layer) to back
            const int ix = r < kBoth ? x : x - kT, iw = r < kBoth ? 2 * kT : kT;
            if (ix < 0) continue;
            const std::uint8_t* p = all[static_cast<std::size_t>(r)].data() +
                                    4 * (static_cast<std::size_t>(y) * iw + ix);
            const double behind = 1 - acc[3];
            for (int k = 0; k < 4; ++k)
              acc[k] += behind * p[k] / 255.0;
          }
          const auto* got = reinterpret_cast<const std::uint8_t*>(fb->color.data()) +
                            4 * (static_cast<std::size_t>(y) * 2 * kT + x);
          for (int k = 0; k < 4; ++k)
            worst = std::max(worst, std::abs(got[k] - 255.0 * acc[k]));
        }
      EXPECT_LE(worst, kBudget);
      EXPECT_LE(st.error_bound_lsb, kBudget);
      std::printf("per-tile intermediates %s (3 layers) and %s (6 layers): max error %.4f LSB\n",
                  std::string(compositor::format_name(shallow)).c_str(),
                  std::string(compositor::format_name(deep)).c_str(), worst);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// Content that moves between frames leaves background behind: the
// framebuffer is cleared lazily (only tiles that held pixels), so a tile
// emptied in a later frame must still come out background, and an empty
// frame must show nothing.
TEST(PipelineFrames, MovingContentLeavesBackgroundBehind) {
  constexpr int kT = 32, kW = 4 * kT, kH = kT;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = kW;
    cfg.vds_height = kH;
    cfg.tile_width = cfg.tile_height = kT;
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    std::vector<std::uint8_t> px(static_cast<std::size_t>(kT) * kT * 4, 200);  // opaque-ish grey
    // Frame k: rank 1 shows one tile-sized image at tile kPlace[k] (-1: none).
    constexpr int kPlace[] = {0, 2, -1, 1, 3, -1, 0};
    for (int place : kPlace) {
      SourceImage img;
      if (c.rank == 1 && place >= 0) {
        img.width = kT;
        img.height = kT;
        img.x = place * kT;
        img.color = px.data();
      }
      const Framebuffer* fb = pipe.composite(img, Deadline::after(std::chrono::seconds(30)));
      if (c.rank != 0) continue;
      ASSERT_NE(fb, nullptr);
      for (int x = 0; x < kW; ++x)
        for (int y = 0; y < kH; ++y) {
          const auto v =
              std::to_integer<int>(fb->color[4 * (static_cast<std::size_t>(y) * kW + x)]);
          ASSERT_EQ(v, place >= 0 && x / kT == place ? 200 : 0)
              << "frame with the image at tile " << place << ", pixel " << x << "," << y;
        }
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(2, body));
}

// Two rails (the soft-RoCE suite's rails mode: TW_TEST_TRANSPORT names
// ibverbs:A+B per rank, TW_TEST_RAIL_DOWN a command that takes the pair's
// first rail down): rank 0 takes it down a third of the way through the
// frames, before its own part of that frame and while rank 1 is in it;
// every frame on both displays is the serial reference bit for bit, and
// each rank's connections on that rail moved.
TEST(PipelineRails, FramesAcrossARailTakenDownAreWhole) {
  const std::string down = tw::testing::rail_command("TW_TEST_RAIL_DOWN");
  if (down.empty()) GTEST_SKIP() << "TW_TEST_RAIL_DOWN unset (the soft-RoCE rails mode sets it)";
  constexpr int kRanks = 2, kFrames = 12;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = 320;
    cfg.vds_height = 192;
    cfg.tile_width = cfg.tile_height = 64;
    cfg.packet_bytes = 4096;  // several packets a tile
    cfg.channel_slots = 8;    // credit stalls happen
    cfg.error_budget_lsb = PipelineConfig::kSpeedFirst;
    cfg.displays.push_back({0, {0, 0, 160, 192}});
    cfg.displays.push_back({1, {160, 0, 160, 192}});
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    const std::uint32_t seed = 99;
    for (int f = 0; f < kFrames; ++f) {
      if (c.rank == 0 && f == kFrames / 3) {
        ASSERT_EQ(std::system(down.c_str()), 0) << down;
      }
      TestImage img;
      make_image(img, seed, c.rank, f, cfg.format, cfg.op, cfg.vds_width, cfg.vds_height);
      const Framebuffer* fb = pipe.composite(img.view, Deadline::after(std::chrono::seconds(60)));
      ASSERT_NE(fb, nullptr);
      const Framebuffer want = reference(seed, kRanks, f, cfg, fb->rect);
      EXPECT_TRUE(want.color == fb->color) << "frame " << f << ", display rank " << c.rank;
    }
    EXPECT_GT(pipe.stats().connections_moved, 0U) << "rank " << c.rank;
    ctx.boot.barrier();
    EXPECT_EQ(pipe.stats().connections_moved, ctx.device->connections_moved());
    if (const std::string up = tw::testing::rail_command("TW_TEST_RAIL_UP");
        !up.empty() && c.rank == 0) {
      EXPECT_EQ(std::system(up.c_str()), 0) << up;
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// A rank's threads share out a packet's rows: the frame must be the same
// bits on 1 thread and on 3, for every path through the stage (RGBA8
// speed-first, RGBA16 and RGBA32F intermediates, depth).
TEST(PipelineThreads, ThreeThreadsGiveTheBitsOfOne) {
  constexpr int kW = 256, kH = 256, kRanks = 3;
  struct Case {
    Operator op;
    double budget;
  };
  const Case cases[] = {{Operator::under, PipelineConfig::kSpeedFirst},
                        {Operator::under, 0.55},
                        {Operator::over, 0.501},
                        {Operator::depth, 0.55}};
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    const tw::support::SceneLayer layer = tw::support::scene_layer(Scene::random, c.rank, kW, kH);
    std::vector<float> depth(static_cast<std::size_t>(kW) * kH);
    for (std::size_t i = 0; i < depth.size(); ++i)
      depth[i] = static_cast<float>((i * 7 + static_cast<std::size_t>(c.rank) * 13) % 17);
    for (const Case& k : cases) {
      std::vector<std::byte> frames[2];
      std::vector<float> depths[2];
      for (int t = 0; t < 2; ++t) {
        PipelineConfig cfg;
        cfg.op = k.op;
        cfg.vds_width = kW;
        cfg.vds_height = kH;
        cfg.tile_width = cfg.tile_height = 128;
        cfg.packet_bytes = 256 * 1024;  // rows enough to share out in every format
        cfg.error_budget_lsb = k.budget;
        cfg.threads = t == 0 ? 1 : 3;
        Pipeline pipe(*ctx.device, ctx.boot, cfg);
        SourceImage img;
        img.width = kW;
        img.height = kH;
        img.color = layer.rgba8.data();
        img.depth = k.op == Operator::depth ? depth.data() : nullptr;
        img.layer = c.rank;
        const Framebuffer* fb = pipe.composite(img, Deadline::after(std::chrono::seconds(60)));
        EXPECT_EQ(pipe.stats().threads, static_cast<std::uint32_t>(cfg.threads));
        if (c.rank == 0) {
          ASSERT_NE(fb, nullptr);
          frames[t] = fb->color;
          depths[t] = fb->depth;
        }
        // Tearing a pipeline down is collective: no rank may still be in
        // the frame's display barrier when another closes its channels.
        ctx.boot.barrier();
      }
      if (c.rank == 0) {
        EXPECT_TRUE(frames[0] == frames[1])
            << compositor::operator_name(k.op) << " budget " << k.budget;
        EXPECT_TRUE(depths[0] == depths[1]) << compositor::operator_name(k.op);
      }
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// The footprint tests' job: a 2x2 VDS of 64-px tiles, one tile a rank
// (red 40 (r + 1)), shown by rank 0, TW_IDLE_FRAMES = `idle` for the
// pipeline, 16 KiB packets in 8 slots a channel.
struct QuadJob {
  QuadJob(const verbs::BootstrapConfig& c, int idle) : ctx(c, 64), pixels(64 * 64 * 4) {
    setenv("TW_IDLE_FRAMES", std::to_string(idle).c_str(), 1);
    PipelineConfig cfg;
    cfg.vds_width = cfg.vds_height = 128;
    cfg.tile_width = cfg.tile_height = 64;
    cfg.packet_bytes = 16384;
    cfg.channel_slots = 8;
    pipe = std::make_unique<Pipeline>(*ctx.device, ctx.boot, cfg);
    unsetenv("TW_IDLE_FRAMES");
    for (std::size_t i = 0; i < pixels.size(); i += 4) {
      pixels[i] = static_cast<std::uint8_t>(40 * (c.rank + 1));
      pixels[i + 1] = 7;
      pixels[i + 2] = 9;
      pixels[i + 3] = 255;
    }
    tile.width = tile.height = 64;
    tile.color = pixels.data();
    tile.x = (c.rank % 2) * 64;
    tile.y = (c.rank / 2) * 64;
  }
  // On rank 0: every rank's tile is in the frame.
  static void expect_every_tile(const Framebuffer* fb, int ranks) {
    ASSERT_NE(fb, nullptr);
    for (int r = 0; r < ranks; ++r) {
      const std::size_t at = (static_cast<std::size_t>((r / 2) * 64 + 10) * 128 +
                              static_cast<std::size_t>((r % 2) * 64 + 10)) *
                             4;
      EXPECT_EQ(static_cast<int>(fb->color[at]), 40 * (r + 1)) << "tile of rank " << r;
    }
  }
  tw::testing::RankContext ctx;
  std::unique_ptr<Pipeline> pipe;
  std::vector<std::uint8_t> pixels;
  SourceImage tile;
};

// What a rank holds for the transport is in its FrameStats, and follows its
// routes (connections on demand): four ranks each draw one tile of a 2x2
// VDS that rank 0 shows, so ranks 1-3 connect to rank 0 alone and rank 0 to
// the three of them; rank 0's receive pool holds a slot for each packet a
// sender sends, the others' none; frames that need no pair keep the links
// for TW_IDLE_FRAMES frames, then every rank closes them in the same frame
// and gives its pool back; a frame that needs them again connects anew and
// composites the same image.
TEST(PipelineFootprint, PeersFollowTheRoutesAndIdlePairsClose) {
  constexpr int kRanks = 4;
  constexpr int kIdle = 2;
  auto body = [&](const verbs::BootstrapConfig& c) {
    QuadJob job(c, kIdle);
    Pipeline& pipe = *job.pipe;
    const SourceImage& tile = job.tile;
    SourceImage none;
    // Slots of 16 KiB + headers, rounded up to 32 KiB; 8 staging slots per
    // peer; a link's control words are well under a page.
    constexpr std::uint64_t kSlot = 32768;
    const std::uint32_t peers = c.rank == 0 ? kRanks - 1 : 1;
    // Four sources widen the packet grid to rgba16: a tile is two packets,
    // and each sender is granted a slot for each.
    const std::uint64_t granted = c.rank == 0 ? (kRanks - 1) * 2 * kSlot : 0;
    const auto check_frame = [&](const Framebuffer* fb) {
      if (c.rank == 0) QuadJob::expect_every_tile(fb, kRanks);
    };
    const Deadline d = Deadline::after(std::chrono::seconds(60));
    check_frame(pipe.composite(tile, d));
    const FrameStats& st = pipe.stats();
    EXPECT_EQ(st.connected_peers, peers);
    EXPECT_GT(st.queue_pairs, st.connected_peers);  // and the barrier's
    EXPECT_EQ(st.granted_bytes, granted);
    EXPECT_GE(st.receive_bytes, granted);
    EXPECT_LT(st.receive_bytes, granted + peers * 4096);
    EXPECT_GE(st.registered_bytes, st.receive_bytes + peers * 8 * kSlot);  // and the staging
    for (int f = 1; f <= kIdle; ++f) {  // idle, but not for long enough
      (void)pipe.composite(none, d);
      EXPECT_EQ(pipe.stats().connected_peers, peers) << "frame " << f;
    }
    (void)pipe.composite(none, d);
    EXPECT_EQ(pipe.stats().connected_peers, 0U);
    EXPECT_EQ(pipe.stats().receive_bytes, 0U);
    check_frame(pipe.composite(tile, d));
    EXPECT_EQ(pipe.stats().connected_peers, peers);
    job.ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// A frame whose connected pairs have nothing to send ends as soon as the
// last grant is checked: no wait of the stage engine runs out its liveness
// slice (each such frame slept one, 100 ms, while the check of the frame's
// last grant was not counted as progress). Counted, not timed.
TEST(PipelineFootprint, SilentConnectedPairsEndTheFrameWithoutAWait) {
  constexpr int kRanks = 4;
  constexpr int kIdle = 6;
  auto body = [&](const verbs::BootstrapConfig& c) {
    QuadJob job(c, kIdle);
    Pipeline& pipe = *job.pipe;
    SourceImage none;
    const std::uint32_t peers = c.rank == 0 ? kRanks - 1 : 1;
    const Deadline d = Deadline::after(std::chrono::seconds(60));
    (void)pipe.composite(job.tile, d);
    for (int f = 1; f <= kIdle; ++f) {
      (void)pipe.composite(none, d);
      EXPECT_EQ(pipe.stats().connected_peers, peers) << "frame " << f;
      EXPECT_EQ(pipe.stats().idle_waits, 0U) << "frame " << f << " waited out a slice";
    }
    job.ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// Declared frames connect while the renderer renders: the pairs a declared
// frame meets first are made on the pipeline's own thread before
// composite(), which then connects nothing; ranks that call composite()
// alone (odd ranks here) meet them there, in the same frame. Idle pairs
// close and reconnect the same way, and every frame is the same image.
TEST(PipelineFootprint, DeclaredFramesConnectDuringTheRender) {
  constexpr int kRanks = 4;
  constexpr int kIdle = 1;
  auto body = [&](const verbs::BootstrapConfig& c) {
    QuadJob job(c, kIdle);
    Pipeline& pipe = *job.pipe;
    const SourceImage& tile = job.tile;
    const bool declares = c.rank % 2 == 0;
    const std::uint32_t peers = c.rank == 0 ? kRanks - 1 : 1;
    const Deadline d = Deadline::after(std::chrono::seconds(60));
    const auto frame = [&](bool with_pixels) {
      SourceImage none;
      const SourceImage& img = with_pixels ? tile : none;
      if (declares) {
        const Declaration decl{with_pixels ? Rect{tile.x, tile.y, 64, 64} : Rect{}, 0};
        pipe.declare(std::span(&decl, 1), d);
      }
      const Framebuffer* fb = pipe.composite(img, d);
      if (c.rank == 0 && with_pixels) QuadJob::expect_every_tile(fb, kRanks);
    };
    for (int round = 0; round < 2; ++round) {
      frame(true);
      const FrameStats& st = pipe.stats();
      EXPECT_EQ(st.declared, declares);
      EXPECT_EQ(st.connected_ahead, declares) << "round " << round;
      EXPECT_EQ(st.peers_connected, peers) << "round " << round;
      EXPECT_GT(st.connect_ns, 0);
      EXPECT_EQ(st.connected_peers, peers);
      frame(true);  // connected: nothing new
      EXPECT_EQ(pipe.stats().peers_connected, 0U);
      EXPECT_EQ(pipe.stats().connected_ahead, declares);
      for (int f = 0; f <= kIdle; ++f)
        frame(false);  // idle long enough: every pair closes
      EXPECT_EQ(pipe.stats().connected_peers, 0U);
    }
    job.ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// TW_RING_BUDGET bounds a rank's receive pool, not its frames: rank 0, the
// display, is given a budget of less than a slot, so its pool holds the
// least it may (a slot for each peer it may connect, TW_MAX_PEERS = N - 1)
// and grants each sender one slot, a window of one, where 16 packets a
// tile would have had 8; every tile still arrives whole, frame after frame.
TEST(PipelineFootprint, ARingBudgetBoundsThePoolNotTheFrames) {
  constexpr int kRanks = 4;
  auto body = [&](const verbs::BootstrapConfig& c) {
    if (c.rank == 0) setenv("TW_RING_BUDGET", "4096", 1);
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = cfg.vds_height = 256;
    cfg.tile_width = cfg.tile_height = 128;
    cfg.packet_bytes = 4096;  // 8 rows: 16 packets a tile
    cfg.channel_slots = 8;
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    unsetenv("TW_RING_BUDGET");
    std::vector<std::uint8_t> pixels(128 * 128 * 4);
    SourceImage tile;
    tile.width = tile.height = 128;
    tile.color = pixels.data();
    tile.x = (c.rank % 2) * 128;
    tile.y = (c.rank / 2) * 128;
    const Deadline d = Deadline::after(std::chrono::seconds(60));
    for (int f = 0; f < 3; ++f) {
      for (std::size_t i = 0; i < pixels.size(); i += 4) {
        const std::size_t row = i / 4 / 128;
        pixels[i] = static_cast<std::uint8_t>(40 * (c.rank + 1) + f);
        pixels[i + 1] = static_cast<std::uint8_t>(row);
        pixels[i + 3] = 255;
      }
      const Framebuffer* fb = pipe.composite(tile, d);
      if (c.rank != 0) continue;
      ASSERT_NE(fb, nullptr);
      for (int r = 0; r < kRanks; ++r)
        for (int y = 0; y < 128; y += 7) {
          const std::size_t at = (static_cast<std::size_t>((r / 2) * 128 + y) * 256 +
                                  static_cast<std::size_t>((r % 2) * 128 + 5)) *
                                 4;
          ASSERT_EQ(static_cast<int>(fb->color[at]), 40 * (r + 1) + f)
              << "frame " << f << " tile of rank " << r << " row " << y;
          ASSERT_EQ(static_cast<int>(fb->color[at + 1]), y);
        }
    }
    // Slots of 4 KiB + headers round up to 8 KiB.
    constexpr std::uint64_t kSlot = 8192;
    const FrameStats& st = pipe.stats();
    const std::uint64_t peers = c.rank == 0 ? kRanks - 1 : 1;
    ASSERT_EQ(st.connected_peers, peers);
    const std::uint64_t granted = c.rank == 0 ? (kRanks - 1) * kSlot : 0;
    EXPECT_EQ(st.granted_bytes, granted) << "rank " << c.rank;
    EXPECT_GE(st.receive_bytes, granted) << "rank " << c.rank;
    EXPECT_LT(st.receive_bytes, granted + peers * 4096) << "rank " << c.rank;
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// A frame whose routes need more connected peers than TW_MAX_PEERS fails on
// that rank naming the knob; the peers it was to connect to are told at
// once (not at their deadline) and name it and the reason.
TEST(PipelineFootprint, MorePeersThanTheLimitIsNamed) {
  constexpr int kRanks = 3;
  auto body = [&](const verbs::BootstrapConfig& c) {
    setenv("TW_MAX_PEERS", "1", 1);
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = cfg.vds_height = 64;
    cfg.tile_width = cfg.tile_height = 64;
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    unsetenv("TW_MAX_PEERS");
    std::vector<std::uint8_t> pixels(64 * 64 * 4, 100);
    SourceImage img;  // every image covers the tile: the middle of the chain has two peers
    img.width = img.height = 64;
    img.color = pixels.data();
    img.layer = c.rank;
    const std::int64_t start = now_ns();
    try {
      (void)pipe.composite(img, Deadline::after(std::chrono::seconds(30)));
      ADD_FAILURE() << "rank " << c.rank << ": a frame over the peer limit composited";
    } catch (const Error& e) {
      const std::string m = e.what();
      if (c.rank == 1) {
        EXPECT_NE(m.find("TW_MAX_PEERS"), std::string::npos) << m;
      } else {
        EXPECT_NE(m.find("rank 1 gave up"), std::string::npos) << m;
        EXPECT_NE(m.find("TW_MAX_PEERS"), std::string::npos) << m;
        EXPECT_LT(now_ns() - start, std::chrono::nanoseconds(std::chrono::seconds(20)).count())
            << m;
      }
    }
  };
  const auto results = tw::testing::run_ranks(kRanks, body);
  tw::testing::expect_all_ok(results);
}

// The oversubscribed mode (TW_LOCAL_SIZE above the host's CPUs: waits do
// not spin, the barrier is one flat group on the host) composites the same
// frame; rank 0's queue pairs show the flat group (all five others) where
// the tree of fan-out 2 gives it two children, beside the engine's links.
TEST(PipelineOversubscribed, FlatBarrierAndNoSpinGiveTheSameFrame) {
  constexpr int kRanks = 6;
  const long cpus = sysconf(_SC_NPROCESSORS_ONLN);
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = cfg.vds_height = 128;
    cfg.tile_width = cfg.tile_height = 64;
    cfg.barrier_fanout = 2;
    cfg.exchange = barrier::ExchangeKind::tree;  // the automatic pick differs between the modes
    TestImage img;
    make_image(img, 11, c.rank, 0, cfg.format, cfg.op, 128, 128);
    std::vector<std::byte> frame[2];
    std::uint32_t queue_pairs[2] = {0, 0};
    bool over[2] = {false, false};
    for (int mode = 0; mode < 2; ++mode) {
      if (mode == 1) setenv("TW_LOCAL_SIZE", std::to_string(4 * cpus + kRanks).c_str(), 1);
      over[mode] = verbs::oversubscribed();
      Pipeline pipe(*ctx.device, ctx.boot, cfg);
      const Framebuffer* fb = pipe.composite(img.view, Deadline::after(std::chrono::seconds(60)));
      if (fb != nullptr) frame[mode] = fb->color;
      queue_pairs[mode] = pipe.stats().queue_pairs;
      ctx.boot.barrier();
    }
    unsetenv("TW_LOCAL_SIZE");
    EXPECT_FALSE(over[0]);
    EXPECT_TRUE(over[1]);
    if (c.rank == 0) {
      ASSERT_FALSE(frame[0].empty());
      EXPECT_EQ(frame[0], frame[1]);
      // The engine's links are the same in both modes (the same routes).
      EXPECT_EQ(queue_pairs[1] - queue_pairs[0], static_cast<std::uint32_t>((kRanks - 1) - 2));
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// ---- failures --------------------------------------------------------------

// Ranks whose shared configuration differs (a renderer that passes its own
// sizes on each rank) are refused at construction, every rank with the same
// error naming the first rank that differs, the setting and both values;
// they used to be created and then fail the first frame with a rank "lost".
TEST(PipelineErrors, AConfigThatDiffersIsNamedAtConstruction) {
  struct Case {
    const char* what;
    std::function<void(PipelineConfig&)> on_rank_1;
    const char* named;
  };
  const std::vector<Case> cases = {
      {"format", [](PipelineConfig& c) { c.format = PixelFormat::rgba16; },
       "rank 1 has format rgba16, rank 0 rgba8"},
      {"VDS", [](PipelineConfig& c) { c.vds_width = 96; }, "rank 1 has VDS 96x128, rank 0 128x128"},
      {"tiles", [](PipelineConfig& c) { c.tile_height = 32; },
       "rank 1 has tiles 64x32, rank 0 64x64"},
      {"displays",
       [](PipelineConfig& c) {
         c.displays = {{1, {0, 0, 128, 128}}};
       },
       "rank 1 has displays rank 1 at 0,0 128x128, rank 0 rank 0 at 0,0 128x128"},
      {"budget", [](PipelineConfig& c) { c.error_budget_lsb = 2; },
       "rank 1 has error budget 2, rank 0 0.55"},
      {"packet", [](PipelineConfig& c) { c.packet_bytes = 32768; },
       "rank 1 has packet bytes 32768, rank 0 65536"},
  };
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    const auto base = [] {
      PipelineConfig cfg;
      cfg.vds_width = 128;
      cfg.vds_height = 128;
      cfg.tile_width = cfg.tile_height = 64;
      cfg.packet_bytes = 65536;
      cfg.displays = {{0, {0, 0, 128, 128}}};
      return cfg;
    };
    for (const Case& k : cases) {
      PipelineConfig cfg = base();
      if (c.rank == 1) k.on_rank_1(cfg);
      try {
        Pipeline pipe(*ctx.device, ctx.boot, cfg);
        ADD_FAILURE() << k.what << ": ranks that differ were both created";
      } catch (const Error& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find(k.named), std::string::npos) << k.what << ": " << m;
        EXPECT_EQ(m.find("lost"), std::string::npos) << m;
      }
    }
    // What no rank may use is named before the ranks compare.
    PipelineConfig bad = base();
    if (c.rank == 1) bad.error_budget_lsb = std::nan("");
    EXPECT_THROW(
        {
          try {
            Pipeline pipe(*ctx.device, ctx.boot, bad);
          } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find("rank 1: error_budget_lsb nan"), std::string::npos)
                << e.what();
            throw;
          }
        },
        Error);
    // An image of another format than the pipeline's is refused before
    // anything moves.
    PipelineConfig same = base();
    Pipeline pipe(*ctx.device, ctx.boot, same);
    TestImage img;
    make_image(img, 5, c.rank, 0, same.format, same.op, 128, 128);
    img.view.format = PixelFormat::rgba32f;
    EXPECT_THROW(pipe.composite(img.view, Deadline::after(std::chrono::seconds(5))), Error);
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(2, body));
}

// A deadline that passes is called a deadline, not a loss: rank 0 gives its
// frame no time at all while rank 1, alive, has not come yet; rank 0 must
// not say rank 1 was lost.
TEST(PipelineErrors, APassedDeadlineIsNotCalledALoss) {
  auto body = [](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = 128;
    cfg.vds_height = 128;
    cfg.tile_width = cfg.tile_height = 64;
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    TestImage img;
    make_image(img, 5, c.rank, 0, cfg.format, cfg.op, 128, 128);
    if (c.rank == 1) {
      // A perturbation, not a synchronisation: rank 1 comes late.
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      try {
        pipe.composite(img.view, Deadline::after(std::chrono::seconds(20)));
      } catch (const Error&) {  // told of rank 0's failure: either word is fair here
      }
    } else {
      try {
        pipe.composite(img.view, Deadline::after(std::chrono::nanoseconds(0)));
        ADD_FAILURE() << "a frame with no time went through";
      } catch (const Error& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("deadline passed"), std::string::npos) << m;
        EXPECT_EQ(m.find("was lost"), std::string::npos) << m;
      }
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(2, body));
}

TEST(PipelineErrors, TileRowLargerThanAPacketIsRefused) {
  auto body = [](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = 4096;
    cfg.vds_height = 64;
    cfg.tile_width = 4096;
    cfg.tile_height = 64;
    cfg.format = PixelFormat::rgba32f;
    cfg.packet_bytes = 16384;  // one 4096-pixel row of rgba32f is 64 KiB
    try {
      Pipeline pipe(*ctx.device, ctx.boot, cfg);
      ADD_FAILURE() << "accepted a tile row larger than a packet";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("a tile row of 65536 bytes"), std::string::npos)
          << e.what();
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(1, body));
}

// A display that takes 150 ms a frame (a slow monitor, a busy viewer, a
// sink that compresses): the other ranks wait for it in the next frame's
// barriers, nobody is reported lost or times out, and every frame is the
// frame a prompt display gets, bit for bit.
TEST(PipelineFaults, ASlowDisplayDelaysTheFramesButLosesNothing) {
  struct SlowSink : DisplaySink {
    int frames = 0;
    void present(const Framebuffer&, const FrameStats&) override {
      // Fault injection, not synchronisation: a display this slow.
      std::this_thread::sleep_for(std::chrono::milliseconds(150));
      ++frames;
    }
  };
  constexpr int kRanks = 3, kFrames = 4;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = 256;
    cfg.vds_height = 192;
    cfg.tile_width = cfg.tile_height = 64;
    Pipeline prompt(*ctx.device, ctx.boot, cfg);
    Pipeline slow(*ctx.device, ctx.boot, cfg);
    SlowSink sink;
    if (c.rank == 0) slow.add_sink(sink);
    for (int f = 0; f < kFrames; ++f) {
      TestImage img;
      make_image(img, 5, c.rank, f, cfg.format, cfg.op, 256, 192);
      const auto deadline = Deadline::after(std::chrono::seconds(30));
      const Framebuffer* want = prompt.composite(img.view, deadline);
      std::vector<std::byte> want_color;
      if (want != nullptr) want_color = want->color;
      const Framebuffer* got = slow.composite(img.view, deadline);
      ASSERT_EQ(got != nullptr, want != nullptr);
      if (got != nullptr) {
        EXPECT_TRUE(got->color == want_color) << "frame " << f;
      }
    }
    if (c.rank == 0) {
      EXPECT_EQ(sink.frames, kFrames);
    }
    ctx.boot.barrier();
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

// Shared by the forked ranks: who has reported an error, and its text.
struct Reports {
  std::atomic<int> reported;
  char text[8][256];
};

void rank_dies_mid_frame(barrier::ExchangeKind exchange) {
  constexpr int kRanks = 4, kVictim = 2;
  void* mem =
      mmap(nullptr, sizeof(Reports), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  auto* reports = new (mem) Reports{};
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    PipelineConfig cfg;
    cfg.vds_width = 1024;
    cfg.vds_height = 512;
    cfg.exchange = exchange;
    Pipeline pipe(*ctx.device, ctx.boot, cfg);
    EXPECT_EQ(pipe.exchange_kind(), exchange);
    TestImage img;
    make_image(img, 9, c.rank, 0, cfg.format, cfg.op, 1024, 512);
    if (c.rank == kVictim) {
      // Fault injection, not synchronisation: die at some point inside the
      // frame loop below.
      std::thread([] {
        std::this_thread::sleep_for(std::chrono::milliseconds(30));
        std::raise(SIGKILL);
      }).detach();
    }
    const Deadline deadline = Deadline::after(std::chrono::seconds(20));
    try {
      for (int f = 0; f < 1'000'000; ++f)
        pipe.composite(img.view, deadline);
      ADD_FAILURE() << "frames went on without rank " << kVictim;
    } catch (const Error& e) {
      const std::string m = e.what();
      std::snprintf(reports->text[c.rank], sizeof(reports->text[c.rank]), "%s", m.c_str());
      EXPECT_NE(m.find("rank " + std::to_string(kVictim)), std::string::npos) << m;
      EXPECT_FALSE(deadline.expired()) << "named the lost rank only at the deadline: " << m;
    }
    // Stay alive until every survivor has reported, so no survivor's exit
    // looks like a second death to the others.
    reports->reported.fetch_add(1);
    const Deadline wait = Deadline::after(std::chrono::seconds(30));
    while (reports->reported.load() < kRanks - 1 && !wait.expired())
      std::this_thread::yield();
  };
  const auto results = tw::testing::run_ranks(kRanks, body);
  for (const auto& r : results) {
    if (r.rank == kVictim) {
      EXPECT_EQ(r.signal, SIGKILL);
    } else {
      EXPECT_TRUE(r.ok()) << r.describe() << ": " << reports->text[r.rank];
    }
  }
  munmap(mem, sizeof(Reports));
}

TEST(PipelineErrors, ARankThatDiesMidFrameIsNamedByEveryOther) {
  rank_dies_mid_frame(barrier::ExchangeKind::tree);
}

TEST(PipelineErrors, ARankThatDiesMidFrameIsNamedByEveryOtherWithDissemination) {
  rank_dies_mid_frame(barrier::ExchangeKind::dissemination);
}

// Both exchanges give the same frames, one call or declared ahead.
TEST(PipelineExchange, DisseminationGivesTheTreesFrames) {
  constexpr int kRanks = 5;
  auto body = [&](const verbs::BootstrapConfig& c) {
    tw::testing::RankContext ctx(c, 64);
    std::vector<std::byte> frames[2];
    for (int k = 0; k < 2; ++k) {
      PipelineConfig cfg;
      cfg.vds_width = 300;
      cfg.vds_height = 200;
      cfg.tile_width = cfg.tile_height = 64;
      cfg.packet_bytes = 8192;
      cfg.displays = {{4, {0, 0, 300, 200}}};
      cfg.exchange = k == 0 ? barrier::ExchangeKind::tree : barrier::ExchangeKind::dissemination;
      Pipeline pipe(*ctx.device, ctx.boot, cfg);
      EXPECT_EQ(pipe.exchange_kind(), cfg.exchange);
      for (int f = 0; f < 3; ++f) {
        TestImage img;
        make_image(img, 77, c.rank, f, cfg.format, cfg.op, cfg.vds_width, cfg.vds_height);
        const auto deadline = Deadline::after(std::chrono::seconds(60));
        if (f == 2) {
          const SourceImage& v = img.view;
          pipe.declare({{v.x, v.y, v.width, v.height}, v.layer}, deadline);
        }
        const Framebuffer* fb = pipe.composite(img.view, deadline);
        if (fb != nullptr) frames[k].insert(frames[k].end(), fb->color.begin(), fb->color.end());
      }
      ctx.boot.barrier();  // tearing down is collective
    }
    EXPECT_TRUE(frames[0] == frames[1]) << "rank " << c.rank;
    if (c.rank == 4) {
      EXPECT_FALSE(frames[0].empty());
    }
  };
  tw::testing::expect_all_ok(tw::testing::run_ranks(kRanks, body));
}

}  // namespace
}  // namespace tw::pipeline
