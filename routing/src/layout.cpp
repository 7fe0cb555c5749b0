// Layout validation and tile-grid arithmetic.
#include "tilewire/routing/layout.hpp"

#include <string>
#include <unordered_set>

#include "tilewire/core/error.hpp"

namespace tw::routing {

namespace {
std::string str(const Rect& r) {
  return std::to_string(r.w) + "x" + std::to_string(r.h) + "+" + std::to_string(r.x) + "+" +
         std::to_string(r.y);
}
[[noreturn]] void bad(const std::string& what) {
  throw Error("layout: " + what);
}
// Sums that must not overflow 32 bits (x + w is used everywhere).
bool fits(const Rect& r) {
  return std::int64_t{r.x} + r.w <= INT32_MAX && std::int64_t{r.y} + r.h <= INT32_MAX;
}
}  // namespace

void Layout::validate(int ranks) const {
  if (vds_width <= 0 || vds_height <= 0)
    bad("VDS size " + std::to_string(vds_width) + "x" + std::to_string(vds_height) +
        " must be positive");
  if (tile_width <= 0 || tile_height <= 0)
    bad("tile size " + std::to_string(tile_width) + "x" + std::to_string(tile_height) +
        " must be positive");
  if (tile_width > vds_width || tile_height > vds_height)
    bad("tile size " + std::to_string(tile_width) + "x" + std::to_string(tile_height) +
        " is larger than the VDS " + std::to_string(vds_width) + "x" + std::to_string(vds_height));
  if (std::int64_t{tiles_x()} * tiles_y() > kMaxTiles)
    bad("tile size " + std::to_string(tile_width) + "x" + std::to_string(tile_height) +
        " cuts the VDS into " + std::to_string(std::int64_t{tiles_x()} * tiles_y()) +
        " tiles, more than " + std::to_string(kMaxTiles));
  std::unordered_set<std::int64_t> seen_images;
  for (std::size_t i = 0; i < sources.size(); ++i) {
    const Source& s = sources[i];
    const std::string who = "source " + std::to_string(i) + " (rank " + std::to_string(s.rank) +
                            (s.image != 0 ? " image " + std::to_string(s.image) : "") + ")";
    if (s.rank < 0 || (ranks > 0 && s.rank >= ranks) || s.rank >= kMaxRanks)
      bad(who + ": rank outside 0.." +
          std::to_string((ranks > 0 ? std::min(ranks, kMaxRanks) : kMaxRanks) - 1));
    if (s.image < 0 || s.image >= kMaxImagesPerRank)
      bad(who + ": image index outside 0.." + std::to_string(kMaxImagesPerRank - 1));
    if (s.rect.w < 0 || s.rect.h < 0) bad(who + ": negative size " + str(s.rect));
    if (!fits(s.rect)) bad(who + ": rectangle " + str(s.rect) + " overflows the coordinate range");
    if (!seen_images.insert(std::int64_t{s.rank} * kMaxImagesPerRank + s.image).second)
      bad(who + ": rank " + std::to_string(s.rank) + " has two sources with image index " +
          std::to_string(s.image));
  }
  std::unordered_set<std::int32_t> seen;
  for (std::size_t i = 0; i < displays.size(); ++i) {
    const Display& d = displays[i];
    const std::string who =
        "display " + std::to_string(i) + " (rank " + std::to_string(d.rank) + ")";
    if (d.rank < 0 || (ranks > 0 && d.rank >= ranks))
      bad(who + ": rank outside 0.." + std::to_string(ranks - 1));
    if (d.rect.empty()) bad(who + ": rectangle " + str(d.rect) + " has no pixels");
    if (!fits(d.rect) || intersect(d.rect, vds()) != d.rect)
      bad(who + ": rectangle " + str(d.rect) + " is not inside the VDS " + str(vds()));
    if (!seen.insert(d.rank).second)
      bad(who + ": rank " + std::to_string(d.rank) + " has two displays");
  }
}

Rect Layout::tile_rect(std::int32_t tile) const noexcept {
  const std::int32_t tx = tile % tiles_x(), ty = tile / tiles_x();
  const std::int32_t x = tx * tile_width, y = ty * tile_height;
  return Rect{x, y, std::min(tile_width, vds_width - x), std::min(tile_height, vds_height - y)};
}

}  // namespace tw::routing
