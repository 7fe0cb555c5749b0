// The layouts tw-model predicts: tw-pipeline's kinds (full, wall, random)
// generated for any N, or a layout file's.
#pragma once

#include <string>

#include "tilewire/model/frame_model.hpp"
#include "tilewire/model/model_config.hpp"
#include "tilewire/model/scene_layouts.hpp"

namespace tw::model {

// The layout of one N: a kind of tw-pipeline's with `display_cols` x
// `display_rows` displays, or a file's (whose N is its own).
struct LayoutChoice {
  std::string name = "full";  // full | wall | random | a file's path
  int display_cols = 1, display_rows = 1;
  bool from_file = false;
  routing::Layout file;
};
// Throws tw::Error naming a kind that is none of these.
LayoutShape shape_for(const LayoutChoice& c, int n, const Scene& s);

// The scene and layout a tw-pipeline frame report (--json) ran: its VDS,
// tile, packet and formats, nothing acquired (the images are in memory)
// and no scan-out. Throws tw::Error naming a missing field.
Scene scene_of_report(const Json& report);
LayoutChoice layout_of_report(const Json& report);

}  // namespace tw::model
