// One rank's share of the routes (route_for) against the whole table
// (route): the check the router test and the fuzz target both make.
#pragma once

#include <algorithm>
#include <string>

#include "tilewire/routing/router.hpp"

namespace tw::testing {

// Empty when `mine` lists exactly rank `rank`'s stages of `all` (tile,
// position, layer count, neighbours, images, in tile order; a run of the
// rank's images in a chain is one stage) and exactly the tiles its display
// shows that have a source, each with the tile's last stage as tail;
// otherwise what differs first.
inline std::string share_disagreement(const routing::Layout& l, const routing::Routes& all,
                                      std::int32_t rank, const routing::LocalRoutes& mine) {
  const auto at = [](std::int32_t t) { return "tile " + std::to_string(t) + ": "; };
  std::size_t k = 0;
  for (std::int32_t t = 0; t < all.tiles; ++t) {
    const auto st = all.stages(t);
    const std::int32_t* image = all.stage_image.data() + all.stage_offset[t];
    for (std::size_t i = 0; i < st.size(); ++i) {
      if (st[i] != rank) continue;
      std::size_t end = i + 1;
      while (end < st.size() && st[end] == rank)
        ++end;
      if (k == mine.stages.size()) return at(t) + "stage missing from the share";
      const routing::StageRoute& s = mine.stages[k++];
      if (s.tile != t) return at(t) + "share lists tile " + std::to_string(s.tile);
      if (s.position != static_cast<std::int32_t>(i)) return at(t) + "wrong position";
      if (s.layers != static_cast<std::int32_t>(st.size())) return at(t) + "wrong layer count";
      if (s.upstream != (i == 0 ? -1 : st[i - 1])) return at(t) + "wrong upstream";
      if (s.downstream != (end == st.size() ? -1 : st[end])) return at(t) + "wrong downstream";
      if (s.images != static_cast<std::int32_t>(end - i)) return at(t) + "wrong image count";
      for (std::size_t j = i; j < end; ++j)
        if (mine.stage_images[s.image_begin + (j - i)] != image[j]) return at(t) + "wrong images";
      i = end - 1;
    }
  }
  if (k != mine.stages.size()) return "the share runs stages the table does not list";
  std::size_t shown = 0;
  for (const routing::Display& d : l.displays) {
    if (d.rank != rank) continue;
    for (std::int32_t t = 0; t < all.tiles; ++t) {
      const auto ds = all.displays(t);
      if (std::find(ds.begin(), ds.end(), rank) == ds.end() || all.stages(t).empty()) continue;
      if (shown == mine.display_tiles.size()) return at(t) + "display tile missing from the share";
      const routing::DisplayTile& dt = mine.display_tiles[shown++];
      if (dt.tile != t) return at(t) + "share shows tile " + std::to_string(dt.tile);
      if (dt.tail != all.stages(t).back()) return at(t) + "wrong tail";
    }
  }
  if (shown != mine.display_tiles.size()) return "the share shows tiles the table does not";
  return {};
}

}  // namespace tw::testing
