// Router solve time (Google Benchmark): the case of 4096 sources of
// 2048x1536 on an 8192x6144 VDS with 256x256 tiles, and 16,384 sources; the
// whole table, one rank's share, and a display rank that shows the whole VDS.
// The architecture's budget is 166 us per frame at 60 fps for a serial
// fraction under 1%.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "tilewire/routing/router.hpp"

namespace {

using namespace tw::routing;

Layout scene(int sources, int wall = 1) {
  Layout l;
  l.vds_width = 8192;
  l.vds_height = 6144;
  l.tile_width = l.tile_height = 256;
  std::mt19937 rng(42);
  for (int r = 0; r < sources; ++r)
    l.sources.push_back({r,
                         {static_cast<int>(rng() % (8192 - 2048)),
                          static_cast<int>(rng() % (6144 - 1536)), 2048, 1536},
                         static_cast<int>(rng() % 1024)});
  // A wall x wall grid of displays on ranks 0, 1, ...
  for (int d = 0; d < wall * wall; ++d)
    l.displays.push_back(
        {d, {8192 / wall * (d % wall), 6144 / wall * (d / wall), 8192 / wall, 6144 / wall}});
  return l;
}

void BM_RouteWholeTable(benchmark::State& st) {
  const Layout l = scene(static_cast<int>(st.range(0)));
  std::size_t stages = 0;
  for (auto _ : st) {
    Routes r = route(l, Order::front_to_back);
    stages = r.stage_rank.size();
    benchmark::DoNotOptimize(r.stage_rank.data());
  }
  st.counters["stages"] = static_cast<double>(stages);
}

void BM_RouteOneRank(benchmark::State& st) {
  const Layout l = scene(static_cast<int>(st.range(0)), static_cast<int>(st.range(2)));
  LocalRoutes mine;
  const int rank = static_cast<int>(st.range(1));
  for (auto _ : st) {
    route_for(l, Order::front_to_back, rank, mine);
    benchmark::DoNotOptimize(mine.stages.data());
  }
  // The (tile, source) pairs the rank's tiles hold: what route_for walks
  // beside its pass over every source (tw-model's routing cost).
  const Routes all = route(l, Order::front_to_back);
  std::vector<bool> seen(static_cast<std::size_t>(all.tiles));
  double overlaps = 0;
  const auto count = [&](std::int32_t t) {
    if (seen[static_cast<std::size_t>(t)]) return;
    seen[static_cast<std::size_t>(t)] = true;
    overlaps += static_cast<double>(all.stages(t).size());
  };
  for (const StageRoute& s : mine.stages)
    count(s.tile);
  for (const DisplayTile& d : mine.display_tiles)
    count(d.tile);
  st.counters["overlaps"] = overlaps;
  st.counters["own_stages"] = static_cast<double>(mine.stages.size());
  st.counters["display_tiles"] = static_cast<double>(mine.display_tiles.size());
}

// wall 1: rank 0 shows the whole VDS and rank 1 only composites; wall 4: a
// 4x4 tile wall, rank 0 shows one sixteenth (2048x1536) of it.
BENCHMARK(BM_RouteWholeTable)->Arg(4096)->Arg(16384)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RouteOneRank)
    ->Args({4096, 1000, 1})
    ->Args({4096, 0, 1})
    ->Args({4096, 0, 4})
    ->Args({16384, 1000, 1})
    ->Args({16384, 0, 1})
    ->Args({16384, 0, 4})
    ->ArgNames({"sources", "rank", "wall"})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
