// The pixel work of a stage: one packet's rows made from upstream's rows
// and this rank's pixels, in the formats they arrive and leave in (see
// FrameWork::wire and docs/ACCURACY.md, "Mixed precision in the pipeline").
#include <algorithm>
#include <cmath>
#include <cstring>

#include "stage_engine.hpp"
#include "tilewire/compositor/convert.hpp"
#include "tilewire/compositor/depth24.hpp"
#include "tilewire/compositor/detail/kernels.hpp"

namespace tw::pipeline {

namespace {
// Below this many pixels a packet is composited on the progress thread: the
// fork-join would cost more than the share it saves.
constexpr std::size_t kParallelPixels = 8192;

// A packet's rows are independent: a large packet's are shared out among
// the pool's threads, a small one's stay on this one.
template <typename F>
void share_rows(WorkerPool& pool, std::int32_t rows, std::size_t width, const F& rows_of) {
  if (pool.size() > 1 && static_cast<std::size_t>(rows) * width >= kParallelPixels)
    pool.run(rows, rows_of);
  else
    rows_of(0, 0, rows);
}
// One packet's rows of a stage's tile, and where upstream's depth plane
// starts (after its colour rows; null without depth or upstream).
struct PacketRows {
  std::int32_t rows = 0;
  std::size_t tw = 0;  // tile width
  Rect band;           // the rows on the VDS
  const float* up_depth = nullptr;
};
PacketRows packet_rows(const StagePlan& s, int packet, const std::byte* upstream,
                       std::size_t up_bpp, bool depth) noexcept {
  const std::int32_t row0 = packet * s.rows_per_packet;
  const std::int32_t rows = std::min(s.rows_per_packet, s.tile.h - row0);
  const auto tw = static_cast<std::size_t>(s.tile.w);
  return {
      rows, tw, Rect{s.tile.x, s.tile.y + row0, s.tile.w, rows},
      upstream != nullptr && depth
          ? reinterpret_cast<const float*>(upstream + static_cast<std::size_t>(rows) * tw * up_bpp)
          : nullptr};
}
}  // namespace

using compositor::bytes_per_pixel;
using compositor::Operator;

compositor::PixelFormat StageEngine::out_format(const FrameWork& w, const Stage& s) noexcept {
  if (w.wire == compositor::PixelFormat::rgb8_z24) return w.wire;
  // A head of several images has composited already: its rows leave wide,
  // as a middle stage's would, and are rounded once, at the tile's end.
  const bool head = s.route.upstream < 0 && s.route.images == 1, last = s.route.downstream < 0;
  return head || last ? w.format : s.wire;
}

std::int64_t StageEngine::own_pixels(const FrameWork& w, const Stage& s,
                                     const Rect& band) noexcept {
  std::int64_t n = 0;
  for (std::int32_t j = 0; j < s.route.images; ++j) {
    const std::int32_t image =
        w.routes->stage_images[s.route.image_begin + static_cast<std::uint32_t>(j)];
    n += intersect(band, w.declared[static_cast<std::size_t>(image)]).area();
  }
  return n;
}

// Fills one packet's rows at `out` (in the stage's out_format): the upstream
// pixels (`upstream`, in `up_format`; null: background) with this rank's
// pixels composited in. Each row is one pass: upstream copied (widened or
// rounded when the formats differ) where this rank has no pixels,
// composited out of place where it has.
void StageEngine::produce(const FrameWork& w, Stage& s, int packet, const std::byte* upstream,
                          compositor::PixelFormat up_format, const Output& out) const {
  // A packed depth frame packs what travels; a tile's only layer, shown on
  // its own rank, never travels and is shown as it is.
  if (w.wire == compositor::PixelFormat::rgb8_z24 &&
      (upstream != nullptr || out.format == compositor::PixelFormat::rgb8_z24))
    return produce_packed(w, s, packet, upstream, out);
  if (s.route.images > 1) return produce_several(w, s, packet, upstream, up_format, out);
  const std::int32_t image = w.routes->stage_images[s.route.image_begin];
  const Rect& declared = w.declared[static_cast<std::size_t>(image)];
  const SourceImage& img = w.images[static_cast<std::size_t>(image)];
  const compositor::PixelFormat of = out.format;
  const std::size_t up_bpp = bytes_per_pixel(up_format), out_bpp = bytes_per_pixel(of);
  const std::size_t src_bpp = bytes_per_pixel(w.format);  // this rank's image
  const bool depth = w.depth;
  // Named copies, not a structured binding: the row lambdas capture them.
  const PacketRows pr = packet_rows(s, packet, upstream, up_bpp, depth);
  const std::int32_t rows = pr.rows;
  const std::size_t tw = pr.tw;
  const Rect band = pr.band;
  const float* const up_depth = pr.up_depth;
  const Rect o = intersect(band, declared);
  const std::size_t stride = img.row_bytes();
  // Rows are independent: a large packet's rows are shared out among the
  // pool's threads (each with its own scratch), a small one stays here.
  const auto rows_of = [&](int worker, int r_begin, int r_end) {
    Scratch& scratch = scratch_[static_cast<std::size_t>(worker)];
    Span sp;
    sp.out_format = of;
    sp.up_format = up_format;
    for (std::int32_t r = r_begin; r < r_end; ++r) {
      std::byte* oc = out.color + static_cast<std::size_t>(r) * out.color_stride;
      float* oz = depth ? out.depth + static_cast<std::size_t>(r) * out.depth_stride : nullptr;
      const std::byte* uc =
          upstream != nullptr ? upstream + static_cast<std::size_t>(r) * tw * up_bpp : nullptr;
      const float* uz = up_depth != nullptr ? up_depth + static_cast<std::size_t>(r) * tw : nullptr;
      const std::int32_t y = band.y + r;
      const bool mine = y >= o.y && y < o.bottom() && !o.empty();
      const std::size_t x0 = mine ? static_cast<std::size_t>(o.x - s.tile.x) : tw;
      const std::size_t x1 = mine ? static_cast<std::size_t>(o.right() - s.tile.x) : tw;
      // Where this rank has no pixels: upstream, or background.
      const auto pass_through = [&](std::size_t from, std::size_t to) {
        if (to <= from) return;
        if (uc != nullptr) {
          compositor::convert_pixels(up_format, of, uc + from * up_bpp, oc + from * out_bpp,
                                     to - from);
          if (depth) std::memcpy(oz + from, uz + from, (to - from) * sizeof(float));
        } else {
          std::memset(oc + from * out_bpp, 0, (to - from) * out_bpp);
          if (depth) std::fill(oz + from, oz + to, INFINITY);
        }
      };
      pass_through(0, x0);
      pass_through(x1, tw);
      if (!mine) continue;
      sp.out = oc + x0 * out_bpp;
      sp.out_depth = depth ? oz + x0 : nullptr;
      sp.up = uc != nullptr ? uc + x0 * up_bpp : nullptr;
      sp.up_depth = uz != nullptr ? uz + x0 : nullptr;
      sp.src = static_cast<const std::byte*>(img.color) +
               static_cast<std::size_t>(y - img.y) * stride +
               static_cast<std::size_t>(o.x - img.x) * src_bpp;
      sp.src_depth =
          depth ? img.depth +
                      static_cast<std::size_t>(y - img.y) * static_cast<std::size_t>(img.width) +
                      static_cast<std::size_t>(o.x - img.x)
                : nullptr;
      sp.n = x1 - x0;
      composite_span(w, s, sp, scratch);
    }
  };
  share_rows(*pool_, rows, tw, rows_of);
}

// Each row starts as upstream's (or background) in the stage's intermediate,
// takes the stage's images one after another, as the stages of one image
// each would (the same kernels, so the same bits), and leaves converted once.
void StageEngine::produce_several(const FrameWork& w, Stage& s, int packet,
                                  const std::byte* upstream, compositor::PixelFormat up_format,
                                  const Output& out) const {
  const compositor::PixelFormat cf = s.wire, of = out.format;
  const std::size_t up_bpp = bytes_per_pixel(up_format), cf_bpp = bytes_per_pixel(cf);
  const std::size_t src_bpp = bytes_per_pixel(w.format);
  const bool depth = w.depth;
  // Named copies, not a structured binding: the row lambdas capture them.
  const PacketRows pr = packet_rows(s, packet, upstream, up_bpp, depth);
  const std::int32_t rows = pr.rows;
  const std::size_t tw = pr.tw;
  const Rect band = pr.band;
  const float* const up_depth = pr.up_depth;
  const std::int32_t* images = w.routes->stage_images.data() + s.route.image_begin;
  const auto rows_of = [&](int worker, int r_begin, int r_end) {
    Scratch& scratch = scratch_[static_cast<std::size_t>(worker)];
    std::byte* acc = scratch.row.data();
    float* acc_z = depth ? scratch.row_depth.data() : nullptr;
    for (std::int32_t r = r_begin; r < r_end; ++r) {
      const std::int32_t y = band.y + r;
      if (upstream != nullptr) {
        compositor::convert_pixels(up_format, cf,
                                   upstream + static_cast<std::size_t>(r) * tw * up_bpp, acc, tw);
        if (depth) std::memcpy(acc_z, up_depth + static_cast<std::size_t>(r) * tw, tw * 4);
      } else {
        std::memset(acc, 0, tw * cf_bpp);
        if (depth) std::fill(acc_z, acc_z + tw, INFINITY);
      }
      for (std::int32_t j = 0; j < s.route.images; ++j) {
        const auto image = static_cast<std::size_t>(images[j]);
        const Rect o = intersect(band, w.declared[image]);
        if (o.empty() || y < o.y || y >= o.bottom()) continue;
        const SourceImage& img = w.images[image];
        const auto x0 = static_cast<std::size_t>(o.x - s.tile.x);
        Span sp;
        sp.n = static_cast<std::size_t>(o.w);
        sp.up = acc + x0 * cf_bpp;
        sp.up_depth = depth ? acc_z + x0 : nullptr;
        sp.up_format = sp.out_format = cf;
        // A user kernel writes beside its inputs; the built-in ones in place.
        const bool aside = w.user != nullptr;
        sp.out = aside ? scratch.row_out.data() : acc + x0 * cf_bpp;
        sp.out_depth = !depth ? nullptr : aside ? scratch.row_out_depth.data() : acc_z + x0;
        sp.src = static_cast<const std::byte*>(img.color) +
                 static_cast<std::size_t>(y - img.y) * img.row_bytes() +
                 static_cast<std::size_t>(o.x - img.x) * src_bpp;
        sp.src_depth =
            depth ? img.depth +
                        static_cast<std::size_t>(y - img.y) * static_cast<std::size_t>(img.width) +
                        static_cast<std::size_t>(o.x - img.x)
                  : nullptr;
        composite_span(w, s, sp, scratch);
        if (aside) {
          std::memcpy(acc + x0 * cf_bpp, sp.out, sp.n * cf_bpp);
          if (depth) std::memcpy(acc_z + x0, sp.out_depth, sp.n * sizeof(float));
        }
      }
      compositor::convert_pixels(cf, of, acc,
                                 out.color + static_cast<std::size_t>(r) * out.color_stride, tw);
      if (depth)
        std::memcpy(out.depth + static_cast<std::size_t>(r) * out.depth_stride, acc_z,
                    tw * sizeof(float));
    }
  };
  share_rows(*pool_, rows, tw, rows_of);
}

// Packed rows: the zr plane (rows x tile width uint32), then the gb plane
// (uint16). Upstream is always packed here; where this rank has no pixels
// it is copied (or unpacked into the framebuffer), where it has, the depth
// test runs on the codes.
void StageEngine::produce_packed(const FrameWork& w, Stage& s, int packet,
                                 const std::byte* upstream, const Output& out) const {
  const std::int32_t row0 = packet * s.rows_per_packet;
  const std::int32_t rows = std::min(s.rows_per_packet, s.tile.h - row0);
  const auto tw = static_cast<std::size_t>(s.tile.w);
  const bool packed_out = out.format == compositor::PixelFormat::rgb8_z24;
  const auto* up_zr = reinterpret_cast<const std::uint32_t*>(upstream);
  const auto* up_gb =
      upstream != nullptr
          ? reinterpret_cast<const std::uint16_t*>(upstream + static_cast<std::size_t>(rows) * tw *
                                                                  sizeof(std::uint32_t))
          : nullptr;
  const Rect band{s.tile.x, s.tile.y + row0, s.tile.w, rows};
  // One image a stage: the pipeline packs depth only for one image a rank.
  const std::int32_t image = w.routes->stage_images[s.route.image_begin];
  const Rect o = intersect(band, w.declared[static_cast<std::size_t>(image)]);
  const SourceImage& img = w.images[static_cast<std::size_t>(image)];
  const std::size_t stride = img.row_bytes();
  const auto rows_of = [&](int worker, int r_begin, int r_end) {
    std::uint64_t inexact = 0;
    for (std::int32_t r = r_begin; r < r_end; ++r) {
      const std::size_t at = static_cast<std::size_t>(r) * tw;
      const std::uint32_t* uzr = up_zr != nullptr ? up_zr + at : nullptr;
      const std::uint16_t* ugb = up_gb != nullptr ? up_gb + at : nullptr;
      auto* ozr = reinterpret_cast<std::uint32_t*>(out.color +
                                                   static_cast<std::size_t>(r) * out.color_stride);
      std::uint16_t* ogb =
          packed_out ? out.gb + static_cast<std::size_t>(r) * out.gb_stride : nullptr;
      auto* oc = reinterpret_cast<std::uint8_t*>(out.color +
                                                 static_cast<std::size_t>(r) * out.color_stride);
      float* oz = packed_out ? nullptr : out.depth + static_cast<std::size_t>(r) * out.depth_stride;
      const std::int32_t y = band.y + r;
      const bool mine = y >= o.y && y < o.bottom() && !o.empty();
      const std::size_t x0 = mine ? static_cast<std::size_t>(o.x - s.tile.x) : tw;
      const std::size_t x1 = mine ? static_cast<std::size_t>(o.right() - s.tile.x) : tw;
      const auto pass_through = [&](std::size_t from, std::size_t to) {
        if (to <= from) return;
        if (packed_out && uzr != nullptr) {
          std::memcpy(ozr + from, uzr + from, (to - from) * sizeof(std::uint32_t));
          std::memcpy(ogb + from, ugb + from, (to - from) * sizeof(std::uint16_t));
        } else if (packed_out) {
          compositor::depth24_fill_background(ozr + from, ogb + from, to - from);
        } else if (uzr != nullptr) {
          compositor::depth24_unpack(oc + 4 * from, oz + from, uzr + from, ugb + from, to - from);
        } else {
          std::memset(oc + 4 * from, 0, 4 * (to - from));
          std::fill(oz + from, oz + to, INFINITY);
        }
      };
      pass_through(0, x0);
      pass_through(x1, tw);
      if (!mine) continue;
      const auto* src = reinterpret_cast<const std::uint8_t*>(img.color) +
                        static_cast<std::size_t>(y - img.y) * stride +
                        static_cast<std::size_t>(o.x - img.x) * 4;
      const float* src_z =
          img.depth + static_cast<std::size_t>(y - img.y) * static_cast<std::size_t>(img.width) +
          static_cast<std::size_t>(o.x - img.x);
      const std::size_t n = x1 - x0;
      inexact +=
          packed_out
              ? compositor::depth24_pack_to(ozr + x0, ogb + x0, uzr != nullptr ? uzr + x0 : nullptr,
                                            ugb != nullptr ? ugb + x0 : nullptr, src, src_z, n)
              : compositor::depth24_unpack_to(oc + 4 * x0, oz + x0,
                                              uzr != nullptr ? uzr + x0 : nullptr,
                                              ugb != nullptr ? ugb + x0 : nullptr, src, src_z, n);
    }
    scratch_[static_cast<std::size_t>(worker)].depth24_inexact += inexact;
  };
  share_rows(*pool_, rows, tw, rows_of);
}

// This rank's span composited with upstream's. RGBA8 sources with an RGBA16
// intermediate (over/under) take one fused pass whatever the two sides'
// formats; anything else is computed in the wider of the two sides, through
// row scratch, and converted where it leaves.
void StageEngine::composite_span(const FrameWork& w, const Stage& s, const Span& sp,
                                 Scratch& scratch) const {
  using compositor::PixelFormat;
  if (w.user != nullptr) return user_span(w, sp, scratch);
  const auto* s8 = reinterpret_cast<const std::uint8_t*>(sp.src);
  const bool over = w.op == Operator::over;
  if (s.wire == PixelFormat::rgba16 && w.format == PixelFormat::rgba8 &&
      (over || w.op == Operator::under)) {
    const bool wide_in = sp.up_format == PixelFormat::rgba16;
    const bool wide_out = sp.out_format == PixelFormat::rgba16;
    if (sp.up == nullptr) {  // over background: this rank's pixels, as they leave
      compositor::convert_pixels(w.format, sp.out_format, sp.src, sp.out, sp.n);
    } else if (wide_in && wide_out) {
      (over ? compositor::over_rgba16_from8_to : compositor::under_rgba16_from8_to)(
          reinterpret_cast<std::uint16_t*>(sp.out), reinterpret_cast<const std::uint16_t*>(sp.up),
          s8, sp.n);
    } else if (wide_out) {  // after a head
      (over ? compositor::over_rgba16_from8x8_to : compositor::under_rgba16_from8x8_to)(
          reinterpret_cast<std::uint16_t*>(sp.out), reinterpret_cast<const std::uint8_t*>(sp.up),
          s8, sp.n);
    } else if (wide_in) {  // a last stage: the tile's one rounding
      (over ? compositor::over_rgba8_from16_to : compositor::under_rgba8_from16_to)(
          reinterpret_cast<std::uint8_t*>(sp.out), reinterpret_cast<const std::uint16_t*>(sp.up),
          s8, sp.n);
    } else {  // two layers: RGBA8 rounds once already
      compositor::composite_to(w.op, w.format, sp.out, nullptr, sp.up, nullptr, sp.src, nullptr,
                               sp.n);
    }
    return;
  }
  if (w.op == Operator::depth && w.format == PixelFormat::rgba8) {  // one pass, background too
    compositor::depth_rgba8_to(reinterpret_cast<std::uint8_t*>(sp.out), sp.out_depth,
                               reinterpret_cast<const std::uint8_t*>(sp.up), sp.up_depth, s8,
                               sp.src_depth, sp.n);
    return;
  }
  const PixelFormat cf =
      (sp.up != nullptr && sp.up_format == s.wire) || sp.out_format == s.wire ? s.wire : w.format;
  const std::size_t bpp = bytes_per_pixel(cf);
  const std::byte* src = sp.src;
  if (cf != w.format) {  // widen this rank's span first
    compositor::convert_pixels(w.format, cf, src, scratch.widened.data(), sp.n);
    src = scratch.widened.data();
  }
  const std::byte* up = sp.up;
  if (up != nullptr && sp.up_format != cf) {  // a head's rows, widened exactly
    compositor::convert_pixels(sp.up_format, cf, up, scratch.upstream_row.data(), sp.n);
    up = scratch.upstream_row.data();
  }
  std::byte* const oc = sp.out_format == cf ? sp.out : scratch.wide_row.data();
  if (up == nullptr && w.op != Operator::depth && cf != PixelFormat::rgba32f) {
    std::memcpy(oc, src, sp.n * bpp);  // op(background, x) == x exactly here
  } else if (up == nullptr) {
    std::memset(oc, 0, sp.n * bpp);
    if (sp.out_depth != nullptr) std::fill(sp.out_depth, sp.out_depth + sp.n, INFINITY);
    compositor::composite(w.op, cf, oc, sp.out_depth, src, sp.src_depth, sp.n);
  } else {
    compositor::composite_to(w.op, cf, oc, sp.out_depth, up, sp.up_depth, src, sp.src_depth, sp.n);
  }
  if (oc != sp.out)
    compositor::convert_pixels(cf, sp.out_format, oc, sp.out, sp.n);  // the rounding
}

// A user operator's span: its partial composites travel in the sources'
// format, so all three sides are `format`; a head composites over a row of
// background, as a built-in operator does.
void StageEngine::user_span(const FrameWork& w, const Span& sp, const Scratch& scratch) noexcept {
  compositor::UserSpan u;
  u.format = w.format;
  u.out = sp.out;
  u.out_depth = sp.out_depth;
  u.dst = sp.up != nullptr ? static_cast<const void*>(sp.up) : scratch.background.data();
  u.dst_depth = !w.depth           ? nullptr
                : sp.up != nullptr ? sp.up_depth
                                   : scratch.background_depth.data();
  u.src = sp.src;
  u.src_depth = sp.src_depth;
  u.n = sp.n;
  w.user->kernel(u);
}

StageEngine::Output StageEngine::packet_output(const FrameWork& w, const Stage& s, int packet,
                                               std::byte* at) const {
  const std::int32_t rows = std::min(s.rows_per_packet, s.tile.h - packet * s.rows_per_packet);
  Output o;
  o.format = out_format(w, s);
  const std::size_t bpp = o.format == compositor::PixelFormat::rgb8_z24 ? sizeof(std::uint32_t)
                                                                        : bytes_per_pixel(o.format);
  const auto tw = static_cast<std::size_t>(s.tile.w);
  o.color = at;
  o.color_stride = tw * bpp;
  std::byte* const plane2 = at + static_cast<std::size_t>(rows) * tw * bpp;
  o.depth = reinterpret_cast<float*>(plane2);
  o.depth_stride = tw;
  o.gb = reinterpret_cast<std::uint16_t*>(plane2);
  o.gb_stride = tw;
  return o;
}

StageEngine::Output StageEngine::framebuffer_output(const FrameWork& w, const Stage& s,
                                                    int packet) const {
  Framebuffer& fb = *w.framebuffer;
  const std::size_t bpp = bytes_per_pixel(w.format);
  const auto fw = static_cast<std::size_t>(fb.rect.w);
  const std::size_t at =
      static_cast<std::size_t>(s.tile.y + packet * s.rows_per_packet - fb.rect.y) * fw +
      static_cast<std::size_t>(s.tile.x - fb.rect.x);
  Output o;
  o.format = w.format;
  o.color = fb.color.data() + at * bpp;
  o.color_stride = fw * bpp;
  o.depth = fb.depth.empty() ? nullptr : fb.depth.data() + at;
  o.depth_stride = fw;
  return o;
}

}  // namespace tw::pipeline
