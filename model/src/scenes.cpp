// The layouts tw-model predicts (scenes.hpp).
#include "tilewire/model/scenes.hpp"

#include <algorithm>
#include <cstdio>
#include <string>

#include "tilewire/core/error.hpp"

namespace tw::model {
namespace {

// The generated layouts stay below this many (tile, source) pairs; a
// larger full overlap is computed in closed form (the same figures).
constexpr double kMaxRoutedPairs = 4e6;

routing::Layout generated(LayoutKind kind, int n, int cols, int rows, const Scene& s) {
  routing::Layout l;
  l.vds_width = s.width;
  l.vds_height = s.height;
  l.tile_width = l.tile_height = std::min({s.tile, s.width, s.height});
  for (int r = 0; r < n; ++r)
    l.sources.push_back({r, placement(kind, r, n, s.width, s.height), r});
  l.displays = display_grid(cols, rows, s.width, s.height, n);
  return l;
}

double field(const Json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_number())
    throw Error(std::string("tw-model: a tw-pipeline report has no number '") + key + "'");
  return j[key].get<double>();
}

}  // namespace

Scene scene_of_report(const Json& j) {
  Scene s;
  s.width = static_cast<int>(field(j, "width"));
  s.height = static_cast<int>(field(j, "height"));
  s.tile = static_cast<int>(field(j, "tile"));
  s.packet_bytes = static_cast<std::size_t>(field(j, "packet_bytes"));
  const std::string op = j.value("op", "under"), wire = j.value("depth_wire", "");
  s.wire_bpp = op != "depth" ? 4 : wire == "opaque24" ? 6 : 8;
  // The pipeline's mixed precision: its operator and budget (before the
  // budget was reported, the default).
  s.mixed = true;
  s.op = op == "over"    ? compositor::Operator::over
         : op == "depth" ? compositor::Operator::depth
                         : compositor::Operator::under;
  s.budget_lsb = j.value("budget_lsb", 0.55);
  s.acquire_bpp = 0;
  s.vsync = false;
  return s;
}

LayoutChoice layout_of_report(const Json& j) {
  LayoutChoice c;
  c.name = j.value("layout", "full");
  const std::string d = j.value("displays", "1x1");
  if (std::sscanf(d.c_str(), "%dx%d", &c.display_cols, &c.display_rows) != 2 ||
      c.display_cols < 1 || c.display_rows < 1)
    throw Error("tw-model: a tw-pipeline report's displays '" + d + "' is not CxR");
  return c;
}

LayoutShape shape_for(const LayoutChoice& c, int n, const Scene& s) {
  if (c.from_file) return shape_of(c.file, s);
  const LayoutKind kind = layout_kind(c.name);
  const std::int64_t tiles =
      std::int64_t{(s.width + s.tile - 1) / s.tile} * ((s.height + s.tile - 1) / s.tile);
  if (kind == LayoutKind::full && c.display_cols * c.display_rows == 1 &&
      static_cast<double>(tiles) * n > kMaxRoutedPairs)
    return full_overlap_shape(n, s);
  return shape_of(generated(kind, n, c.display_cols, c.display_rows, s), s);
}

}  // namespace tw::model
