// Layout: the Virtual Display Surface (VDS), its tiles, the image sources
// placed on it at (x, y, height) and the displays that show parts of it
// (docs/ARCHITECTURE.md, "The nouns"). Plain data, validated once, identical on every rank.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace tw::routing {

// A rectangle on the VDS, in pixels: upper-left corner (x, y), size w x h.
struct Rect {
  std::int32_t x = 0, y = 0;
  std::int32_t w = 0, h = 0;

  bool empty() const noexcept { return w <= 0 || h <= 0; }
  std::int64_t area() const noexcept { return empty() ? 0 : std::int64_t{w} * h; }
  std::int32_t right() const noexcept { return x + w; }
  std::int32_t bottom() const noexcept { return y + h; }
  friend bool operator==(const Rect&, const Rect&) = default;
};

// The overlap of two rectangles (empty when they do not meet). Inline: the
// router calls it per source.
inline Rect intersect(const Rect& a, const Rect& b) noexcept {
  const std::int32_t x0 = std::max(a.x, b.x), y0 = std::max(a.y, b.y);
  const std::int32_t x1 = std::min(a.right(), b.right()), y1 = std::min(a.bottom(), b.bottom());
  if (x1 <= x0 || y1 <= y0) return Rect{x0, y0, 0, 0};
  return Rect{x0, y0, x1 - x0, y1 - y0};
}

// Images one rank may hand in per frame (several blocks of a volume): the
// index travels in 7 bits of the routing record and 8 of the order key.
inline constexpr std::int32_t kMaxImagesPerRank = 128;
// Ranks a layout addresses: the order key keeps 24 bits of the rank.
inline constexpr std::int32_t kMaxRanks = 1 << 24;

// One image source: the rank that renders it, where its image lies on the VDS
// and its stacking height (`layer`: larger is nearer the viewer).
struct Source {
  std::int32_t rank = 0;
  Rect rect;               // the image, or only its active bounding box
  std::int32_t layer = 0;  // the "height" of (x, y, height)
  std::int32_t image = 0;  // which of the rank's images, 0..kMaxImagesPerRank-1
};

// One display: the rank that owns its framebuffer and the part of the VDS it
// shows. A tile wall is a grid of displays; a tile may reach several.
struct Display {
  std::int32_t rank = 0;
  Rect rect;
};

struct Layout {
  std::int32_t vds_width = 0, vds_height = 0;
  std::int32_t tile_width = 256, tile_height = 256;
  std::vector<Source> sources;
  std::vector<Display> displays;

  // Throws tw::Error naming the first problem: a zero or negative size, a
  // tile larger than the VDS or too many tiles, a display rectangle that is
  // not inside the VDS, a rank outside [0, ranks) (ranks > 0) or beyond
  // kMaxRanks, an image index outside [0, kMaxImagesPerRank), the same
  // (rank, image) twice among sources or a rank twice among displays. Sources partly or wholly off
  // the VDS are fine (they are clipped); a source of size 0 has no pixels.
  void validate(int ranks = 0) const;

  // The tile grid: tiles_x() * tiles_y() tiles in row-major order; the last
  // column and row may be narrower (the VDS need not be a multiple).
  // (Rounded up without forming vds + tile - 1, which overflows for a VDS
  // near 2^31 pixels; a non-positive size has no tiles.)
  std::int32_t tiles_x() const noexcept {
    return vds_width > 0 && tile_width > 0 ? (vds_width - 1) / tile_width + 1 : 0;
  }
  std::int32_t tiles_y() const noexcept {
    return vds_height > 0 && tile_height > 0 ? (vds_height - 1) / tile_height + 1 : 0;
  }
  std::int32_t tile_count() const noexcept { return tiles_x() * tiles_y(); }
  Rect tile_rect(std::int32_t tile) const noexcept;
  Rect vds() const noexcept { return Rect{0, 0, vds_width, vds_height}; }
  // The tiles a VDS rectangle touches, as a tile-index range [tx0, tx1) x [ty0, ty1).
  struct TileSpan {
    std::int32_t tx0 = 0, ty0 = 0, tx1 = 0, ty1 = 0;
    bool empty() const noexcept { return tx1 <= tx0 || ty1 <= ty0; }
  };
  TileSpan tiles_of(const Rect& r) const noexcept {
    const Rect c = intersect(r, vds());
    if (c.empty()) return TileSpan{};
    return TileSpan{c.x / tile_width, c.y / tile_height, (c.right() - 1) / tile_width + 1,
                    (c.bottom() - 1) / tile_height + 1};
  }
};

// Largest tile grid the pipeline addresses: tile ids travel in 24 bits.
inline constexpr std::int32_t kMaxTiles = 1 << 24;

}  // namespace tw::routing
