// Router: both the whole table (counting sort by tile after one sort of the
// sources) and one rank's share (a neighbour search limited to its tiles).
#include "tilewire/routing/router.hpp"

#include <algorithm>
#include <bit>
#include <limits>
#include <numeric>
#include <span>

#include "candidates.hpp"

namespace tw::routing {

using detail::Candidate;
using detail::Candidates;
using detail::CandidateSearch;

std::uint64_t order_key(const Source& s, Order o) noexcept {
  return detail::key_of(s, o);
}

Routes route(const Layout& layout, Order order) {
  Routes r;
  r.tiles = layout.tile_count();
  const auto tiles = static_cast<std::size_t>(r.tiles);
  const std::int32_t tx = layout.tiles_x();

  std::vector<std::uint32_t> by_order(layout.sources.size());
  std::iota(by_order.begin(), by_order.end(), 0U);
  std::sort(by_order.begin(), by_order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return order_key(layout.sources[a], order) < order_key(layout.sources[b], order);
  });

  r.stage_offset.assign(tiles + 1, 0);
  std::vector<Layout::TileSpan> spans(layout.sources.size());
  for (std::size_t i = 0; i < layout.sources.size(); ++i) {
    spans[i] = layout.tiles_of(layout.sources[i].rect);
    for (std::int32_t ty = spans[i].ty0; ty < spans[i].ty1; ++ty)
      for (std::int32_t x = spans[i].tx0; x < spans[i].tx1; ++x)
        ++r.stage_offset[static_cast<std::size_t>(ty * tx + x) + 1];
  }
  std::partial_sum(r.stage_offset.begin(), r.stage_offset.end(), r.stage_offset.begin());
  r.stage_rank.resize(r.stage_offset.back());
  r.stage_image.resize(r.stage_offset.back());
  std::vector<std::uint32_t> cursor(r.stage_offset.begin(), r.stage_offset.end() - 1);
  for (const std::uint32_t i : by_order) {
    const Layout::TileSpan& sp = spans[i];
    for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
      for (std::int32_t x = sp.tx0; x < sp.tx1; ++x) {
        const std::uint32_t at = cursor[static_cast<std::size_t>(ty * tx + x)]++;
        r.stage_rank[at] = layout.sources[i].rank;
        r.stage_image[at] = layout.sources[i].image;
      }
  }

  r.display_offset.assign(tiles + 1, 0);
  for (const Display& d : layout.displays) {
    const Layout::TileSpan sp = layout.tiles_of(d.rect);
    for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
      for (std::int32_t x = sp.tx0; x < sp.tx1; ++x)
        ++r.display_offset[static_cast<std::size_t>(ty * tx + x) + 1];
  }
  std::partial_sum(r.display_offset.begin(), r.display_offset.end(), r.display_offset.begin());
  r.display_rank.resize(r.display_offset.back());
  cursor.assign(r.display_offset.begin(), r.display_offset.end() - 1);
  for (const Display& d : layout.displays) {  // displays in layout order
    const Layout::TileSpan sp = layout.tiles_of(d.rect);
    for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
      for (std::int32_t x = sp.tx0; x < sp.tx1; ++x)
        r.display_rank[cursor[static_cast<std::size_t>(ty * tx + x)]++] = d.rank;
  }
  return r;
}

namespace {

// The final pass's working memory (extreme_cover).
struct FinalPass {
  std::vector<std::uint32_t> row_begin;  // by row: where its unsettled tiles start in cols
  std::vector<std::int32_t> cols;        // unsettled tiles' columns, row by row
  std::vector<std::uint64_t> best;       // beside cols: the best key so far
  std::vector<std::int32_t> best_rank;
  std::vector<std::int32_t> left;     // prefix sum of unsettled tiles
  std::vector<std::int32_t> count;    // coverage, when the caller did not count
  std::vector<std::uint64_t> sample;  // keys that set the first batch's size
};

// Tile counts over `area` from rectangle increments (a 2-D difference array):
// O(candidates + tiles), however large the rectangles. count[y * (w + 1) + x]
// is tile (x, y)'s; returns how many tiles have at least one candidate.
std::size_t coverage(const Candidates& cands, const Layout::TileSpan& area,
                     std::vector<std::int32_t>& count) {
  const std::int32_t w = area.tx1 - area.tx0, h = area.ty1 - area.ty0;
  count.assign(static_cast<std::size_t>((w + 1) * (h + 1)), 0);
  const auto at = [&](std::int32_t x, std::int32_t y) -> std::int32_t& {
    return count[static_cast<std::size_t>((y - area.ty0) * (w + 1) + (x - area.tx0))];
  };
  for (const Candidate& c : cands.list()) {
    ++at(c.span.tx0, c.span.ty0);
    --at(c.span.tx1, c.span.ty0);
    --at(c.span.tx0, c.span.ty1);
    ++at(c.span.tx1, c.span.ty1);
  }
  for (std::int32_t y = 0; y <= h; ++y)
    for (std::int32_t x = 0; x <= w; ++x) {
      std::int32_t& v = count[static_cast<std::size_t>(y * (w + 1) + x)];
      if (x > 0) v += count[static_cast<std::size_t>(y * (w + 1) + x - 1)];
      if (y > 0) v += count[static_cast<std::size_t>((y - 1) * (w + 1) + x)];
      if (x > 0 && y > 0) v -= count[static_cast<std::size_t>((y - 1) * (w + 1) + x - 1)];
    }
  std::size_t covered = 0;
  for (std::int32_t y = 0; y < h; ++y)
    for (std::int32_t x = 0; x < w; ++x)
      covered += count[static_cast<std::size_t>(y * (w + 1) + x)] > 0;
  return covered;
}

// For `covered` when the caller has not counted the tiles some candidate
// covers: a display needs no counts, and with heavy overlap the first two
// batches leave too few tiles for more batches to pay; only if they leave
// more are the tiles counted (a tenth of a whole-VDS display's routing).
constexpr std::size_t kCoverageUnknown = ~std::size_t{0};
constexpr int kUnknownBatches = 2;

// A search this large starts with one batch of about kFirstBatch (the first
// two batches', 32 + 64) chosen by a sample of kSample keys: one pass over
// the keys and one over the candidates, where two selections over all of
// them (nth_element) cost a sixth of a whole-VDS display's routing. The
// sample only sets the batch's size; the batch is still every key up to a
// bound, so the order of the visits, and so the result, stays the same.
constexpr std::size_t kSample = 256, kSampleFrom = 4 * kSample, kFirstBatch = 96;
std::size_t sampled_first_batch(std::span<Candidate> cands, std::span<std::uint64_t> keys,
                                std::vector<std::uint64_t>& sample) {
  const std::size_t stride = keys.size() / kSample;
  sample.resize(kSample);
  for (std::size_t i = 0; i < kSample; ++i)
    sample[i] = keys[i * stride];
  const auto q = static_cast<std::ptrdiff_t>(kFirstBatch / stride);
  std::nth_element(sample.begin(), sample.begin() + q, sample.end());
  std::uint64_t bound = sample[static_cast<std::size_t>(q)];
  const auto first = [&bound](std::uint64_t k) { return k <= bound; };
  auto size =
      static_cast<std::size_t>(std::partition(keys.begin(), keys.end(), first) - keys.begin());
  if (size > 4 * kFirstBatch) {  // an unlucky sample: select within what it found
    const auto kth = keys.begin() + static_cast<std::ptrdiff_t>(kFirstBatch - 1);
    std::nth_element(keys.begin(), kth, keys.begin() + static_cast<std::ptrdiff_t>(size));
    bound = *kth;
    size = kFirstBatch;
  }
  std::partition(cands.begin(), cands.end(),
                 [bound](const Candidate& c) { return c.key <= bound; });
  return size;
}

// For every tile of `area`, the rank of the covering candidate with the
// smallest (turned) key. Candidates are visited in that key
// order in growing batches (a selection, not a full sort) and each tile is
// settled by the first candidate that covers it; with heavy overlap almost
// every tile is settled after a few dozen sources. The few left (edge tiles
// that few sources reach) are then settled in one pass over the remaining
// candidates, each that reaches one looking only at the unsettled tiles of
// its own rows. Reorders the candidates and their keys.
void extreme_cover(Candidates& found, const Layout::TileSpan& area, std::size_t covered,
                   std::vector<std::int32_t>& out, FinalPass& fp) {
  const std::int32_t w = area.tx1 - area.tx0, h = area.ty1 - area.ty0;
  out.assign(static_cast<std::size_t>(w * h), -1);
  // Each batch is found among the keys alone (the selection moves a quarter
  // of the memory) and its candidates are then moved to the front in one
  // pass; keys are unique.
  const std::span<Candidate> cands = found.list();
  const std::span<std::uint64_t> keys = found.keys();
  const auto by_key = [](const Candidate& a, const Candidate& b) { return a.key < b.key; };
  constexpr std::size_t kFewLeft = 128;  // below this, one final pass beats more batches
  // The tiles a candidate reaches: all of them until counted.
  bool counted = covered != kCoverageUnknown;
  std::size_t reachable = counted ? covered : out.size();
  std::size_t settled = 0, begin = 0, batch = 32;
  int batches = 0;
  while (settled < reachable && begin < cands.size()) {
    if (begin > 0 && reachable - settled <= kFewLeft) break;
    if (!counted && batches >= kUnknownBatches) {
      reachable = coverage(found, area, fp.count);
      counted = true;
      continue;
    }
    std::size_t end = std::min(cands.size(), begin + batch);
    const bool sampled = begin == 0 && cands.size() >= kSampleFrom;
    if (sampled) {
      end = sampled_first_batch(cands, keys, fp.sample);
      batch = 64;
      ++batches;
    }
    const auto b = cands.begin() + static_cast<std::ptrdiff_t>(begin);
    const auto e = cands.begin() + static_cast<std::ptrdiff_t>(end);
    if (!sampled && end < cands.size()) {
      const auto kb = keys.begin() + static_cast<std::ptrdiff_t>(begin);
      const auto kth = keys.begin() + static_cast<std::ptrdiff_t>(end - 1);
      std::nth_element(kb, kth, keys.end());
      const std::uint64_t last = *kth;
      std::partition(b, cands.end(), [last](const Candidate& c) { return c.key <= last; });
    }
    std::sort(b, e, by_key);
    for (auto c = b; c != e && settled < reachable; ++c)
      for (std::int32_t y = c->span.ty0; y < c->span.ty1; ++y) {
        std::int32_t* row = out.data() + static_cast<std::size_t>((y - area.ty0) * w);
        for (std::int32_t x = c->span.tx0 - area.tx0; x < c->span.tx1 - area.tx0; ++x) {
          const bool open = row[x] < 0;  // no branch: which tiles are open is unpredictable
          row[x] = open ? c->rank : row[x];
          settled += open;
        }
      }
    begin = end;
    batch *= 2;
    ++batches;
  }
  if (settled == reachable || begin >= cands.size()) return;

  // Final pass: the unsettled tiles by row, with the best key seen so far.
  std::vector<std::uint32_t>& row_begin = fp.row_begin;
  std::vector<std::int32_t>& cols = fp.cols;
  std::vector<std::uint64_t>& best = fp.best;
  std::vector<std::int32_t>& best_rank = fp.best_rank;
  std::vector<std::int32_t>& left = fp.left;
  row_begin.assign(static_cast<std::size_t>(h) + 1, 0);
  cols.clear();
  for (std::int32_t y = 0; y < h; ++y) {
    for (std::int32_t x = 0; x < w; ++x)
      if (out[static_cast<std::size_t>(y * w + x)] < 0) cols.push_back(x + area.tx0);
    row_begin[static_cast<std::size_t>(y) + 1] = static_cast<std::uint32_t>(cols.size());
  }
  best.assign(cols.size(), ~std::uint64_t{0});
  best_rank.assign(cols.size(), -1);
  // Unsettled tiles counted over any rectangle in O(1) (a 2-D prefix sum):
  // most candidates left reach none of them (the few are at the edges) and
  // are passed over without a look at their rows.
  const auto stride = static_cast<std::size_t>(w) + 1;
  left.assign(stride * (static_cast<std::size_t>(h) + 1), 0);
  const auto at = [stride](std::int32_t x, std::int32_t y) {
    return static_cast<std::size_t>(y) * stride + static_cast<std::size_t>(x);
  };
  for (std::int32_t y = 0; y < h; ++y)
    for (std::int32_t x = 0; x < w; ++x)
      left[at(x + 1, y + 1)] = left[at(x, y + 1)] + left[at(x + 1, y)] - left[at(x, y)] +
                               (out[static_cast<std::size_t>(y * w + x)] < 0);
  for (std::size_t i = begin; i < cands.size(); ++i) {
    const Candidate& c = cands[i];
    const std::int32_t x0 = c.span.tx0 - area.tx0, x1 = c.span.tx1 - area.tx0;
    const std::int32_t y0 = c.span.ty0 - area.ty0, y1 = c.span.ty1 - area.ty0;
    if (left[at(x1, y1)] - left[at(x0, y1)] - left[at(x1, y0)] + left[at(x0, y0)] == 0) continue;
    for (std::int32_t y = c.span.ty0; y < c.span.ty1; ++y) {
      const auto r = static_cast<std::size_t>(y - area.ty0);
      // Only the row's unsettled tiles under the candidate (a row's are in
      // column order): many may be open when the edges are thinly covered.
      const auto row_end = cols.begin() + row_begin[r + 1];
      for (auto j = std::lower_bound(cols.begin() + row_begin[r], row_end, c.span.tx0);
           j != row_end && *j < c.span.tx1; ++j) {
        const auto k = static_cast<std::size_t>(j - cols.begin());
        if (best_rank[k] < 0 || c.key < best[k]) best[k] = c.key, best_rank[k] = c.rank;
      }
    }
  }
  for (std::int32_t y = 0; y < h; ++y)
    for (std::uint32_t j = row_begin[static_cast<std::size_t>(y)];
         j < row_begin[static_cast<std::size_t>(y) + 1]; ++j)
      out[static_cast<std::size_t>(y * w + cols[j] - area.tx0)] = best_rank[j];
}

// One of route_for's stages before the merge of a rank's adjacent images.
struct OwnEntry {
  std::uint64_t key;
  StageRoute route;  // image_begin holds the image index until the merge
};

// route_for's working memory, kept by each thread between calls so that a
// frame's routing allocates nothing once warm.
struct Scratch {
  Candidates before, after;
  std::vector<std::int32_t> count_before, count_after, up, down;
  std::vector<OwnEntry> own;
  FinalPass final_pass;
};
Scratch& scratch_of_this_thread() {
  thread_local Scratch scratch;
  return scratch;
}

}  // namespace

void route_for(const Layout& layout, Order order, std::int32_t rank, LocalRoutes& out) {
  out.stages.clear();
  out.stage_images.clear();
  out.display_tiles.clear();
  const std::int32_t tx = layout.tiles_x();
  Scratch& scratch = scratch_of_this_thread();
  Candidates& before = scratch.before;
  Candidates& after = scratch.after;
  std::vector<std::int32_t>& count_before = scratch.count_before;
  std::vector<std::int32_t>& count_after = scratch.count_after;
  std::vector<std::int32_t>& up = scratch.up;
  std::vector<std::int32_t>& down = scratch.down;
  std::vector<OwnEntry>& own = scratch.own;

  // Own stages: for each of my images, in each of its tiles, upstream is the
  // covering source just before it (largest key below its own), downstream
  // the one just after (either may be another image of mine).
  own.clear();
  int own_sources = 0;
  for (std::size_t index = 0; index < layout.sources.size(); ++index) {
    const Source& me = layout.sources[index];
    if (me.rank != rank) continue;
    const Layout::TileSpan mine = layout.tiles_of(me.rect);
    if (mine.empty()) continue;
    ++own_sources;
    const std::uint64_t my_key = order_key(me, order);
    // The largest key below mine is upstream (turned), the smallest above downstream.
    detail::find_candidates(layout, order, CandidateSearch{mine, index, my_key}, before, &after);
    extreme_cover(before, mine, coverage(before, mine, count_before), up, scratch.final_pass);
    extreme_cover(after, mine, coverage(after, mine, count_after), down, scratch.final_pass);
    const std::int32_t w = mine.tx1 - mine.tx0, h = mine.ty1 - mine.ty0;
    for (std::int32_t y = 0; y < h; ++y)
      for (std::int32_t x = 0; x < w; ++x) {
        const auto i = static_cast<std::size_t>(y * w + x);
        const auto c = static_cast<std::size_t>(y * (w + 1) + x);
        own.push_back(
            OwnEntry{my_key, StageRoute{(mine.ty0 + y) * tx + mine.tx0 + x, count_before[c], up[i],
                                        down[i], count_before[c] + 1 + count_after[c],
                                        static_cast<std::uint32_t>(me.image), 1}});
      }
  }
  // By tile, then chain order (one image's entries already are); an image
  // whose upstream is mine follows my previous one directly: one stage.
  if (own_sources > 1)
    std::sort(own.begin(), own.end(), [](const OwnEntry& a, const OwnEntry& b) {
      return a.route.tile != b.route.tile ? a.route.tile < b.route.tile : a.key < b.key;
    });
  for (const OwnEntry& e : own) {
    const auto image = static_cast<std::int32_t>(e.route.image_begin);
    if (!out.stages.empty() && out.stages.back().tile == e.route.tile && e.route.upstream == rank) {
      StageRoute& merged = out.stages.back();
      merged.downstream = e.route.downstream;
      ++merged.images;
    } else {
      out.stages.push_back(e.route);
      out.stages.back().image_begin = static_cast<std::uint32_t>(out.stage_images.size());
    }
    out.stage_images.push_back(image);
  }

  // Displayed tiles: the last source of each tile sends it.
  for (std::size_t d = 0; d < layout.displays.size(); ++d) {
    if (layout.displays[d].rank != rank) continue;
    const Layout::TileSpan shown = layout.tiles_of(layout.displays[d].rect);
    // The largest key is the tail (turned).
    detail::find_candidates(layout, order, CandidateSearch{shown}, after, nullptr);
    extreme_cover(after, shown, kCoverageUnknown, down, scratch.final_pass);
    const std::int32_t w = shown.tx1 - shown.tx0, h = shown.ty1 - shown.ty0;
    for (std::int32_t y = 0; y < h; ++y)
      for (std::int32_t x = 0; x < w; ++x)
        if (const std::int32_t tail = down[static_cast<std::size_t>(y * w + x)]; tail >= 0)
          out.display_tiles.push_back(DisplayTile{(shown.ty0 + y) * tx + shown.tx0 + x,
                                                  static_cast<std::int32_t>(d), tail});
  }
}

}  // namespace tw::routing
