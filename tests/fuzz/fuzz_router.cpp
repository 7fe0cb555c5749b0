// libFuzzer target: layout validation and the router. Bytes become a layout
// (sizes and positions from small ranges so the VDS stays cheap to route);
// a layout validate() accepts must route without crashing, and every rank's
// share (route_for) must agree with the whole table (route). A disagreement
// traps, which libFuzzer reports with the input that caused it.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "route_agreement.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/routing/router.hpp"

namespace {

struct Reader {
  const std::uint8_t* p;
  std::size_t n;
  std::int32_t next(std::int32_t lo, std::int32_t hi) {  // in [lo, hi]
    std::uint16_t v = 0;
    if (n >= 2) {
      std::memcpy(&v, p, 2);
      p += 2, n -= 2;
    } else if (n == 1) {
      v = *p++, n = 0;
    }
    return lo + static_cast<std::int32_t>(v % static_cast<std::uint32_t>(hi - lo + 1));
  }
};

void check(bool ok) {
  if (!ok) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tw::routing;
  Reader in{data, size};
  Layout l;
  l.vds_width = in.next(-2, 2048);
  l.vds_height = in.next(-2, 2048);
  l.tile_width = in.next(-2, 600);
  l.tile_height = in.next(-2, 600);
  const int ranks = in.next(1, 24);
  const int sources = in.next(0, 24);
  for (int i = 0; i < sources; ++i)
    l.sources.push_back(
        {in.next(-1, 25),
         {in.next(-3000, 3000), in.next(-3000, 3000), in.next(-2, 3000), in.next(-2, 3000)},
         in.next(-3, 3)});
  const int displays = in.next(0, 5);
  for (int i = 0; i < displays; ++i)
    l.displays.push_back(
        {in.next(-1, 25),
         {in.next(-10, 2048), in.next(-10, 2048), in.next(-2, 2048), in.next(-2, 2048)}});
  try {
    l.validate(ranks);
  } catch (const tw::Error&) {
    return 0;  // refused with a message: fine
  }
  // Keep each input cheap: the grid must stay small.
  if (l.tile_count() > 4096) return 0;
  for (Order o : {Order::front_to_back, Order::back_to_front}) {
    const Routes all = route(l, o);
    check(all.tiles == l.tile_count());
    LocalRoutes mine;
    for (int r = 0; r < ranks; ++r) {
      route_for(l, o, r, mine);
      check(tw::testing::share_disagreement(l, all, r, mine).empty());
    }
  }
  return 0;
}
