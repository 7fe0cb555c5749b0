// Layout files: a VDS, its sources and its displays as JSON, what
// tw-demo --layout-out writes and tw-model --layout reads. The reader is
// strict: an unknown key, a value of the wrong type or a layout that does
// not validate throws tw::Error naming it.
//
//   {"width": W, "height": H, "tile": T or "tile_width", "tile_height" (optional),
//    "sources": [{"rank", "x", "y", "w", "h", "layer" (optional)}...],
//    "displays": [{"rank", "x", "y", "w", "h"}...] (optional)}
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "tilewire/routing/layout.hpp"

namespace tw::model {

using LayoutJson = nlohmann::ordered_json;

routing::Layout layout_from_json(const LayoutJson& j);
routing::Layout read_layout(const std::string& path);
LayoutJson layout_json(const routing::Layout& l);
// Throws tw::Error naming the path when it cannot be written.
void write_layout(const std::string& path, const routing::Layout& l);

}  // namespace tw::model
