// Layout files (layout_file.hpp).
#include "tilewire/model/layout_file.hpp"

#include <cerrno>
#include <cstdio>

#include <fstream>

#include "tilewire/core/atomic_file.hpp"
#include "tilewire/core/error.hpp"

namespace tw::model {
namespace {

using Json = LayoutJson;

Json parse_file(const std::string& path, const char* what) {
  std::ifstream in(path);
  if (!in)
    throw Error(std::string("layout file: cannot read the ") + what + " file '" + path + "'");
  try {
    return Json::parse(in);
  } catch (const Json::parse_error& e) {
    throw Error(std::string("layout file: '") + path + "' is not JSON: " + e.what());
  }
}

int integer(const Json& v, const std::string& key, const char* where) {
  if (!v.is_number_integer())
    throw Error(std::string("layout file: ") + where + " key '" + key + "' must be an integer");
  return v.get<int>();
}

routing::Rect rect_of(const LayoutJson& o, const char* where) {
  routing::Rect r;
  r.x = integer(o.at("x"), "x", where);
  r.y = integer(o.at("y"), "y", where);
  r.w = integer(o.at("w"), "w", where);
  r.h = integer(o.at("h"), "h", where);
  return r;
}

void only_keys(const LayoutJson& o, std::initializer_list<const char*> keys, const char* where) {
  if (!o.is_object()) throw Error(std::string("layout file: ") + where + " must be a JSON object");
  for (const auto& [k, v] : o.items()) {
    bool known = false;
    for (const char* key : keys)
      known = known || k == key;
    if (!known)
      throw Error(std::string("layout file: ") + where + " has an unknown key '" + k + "'");
  }
}

}  // namespace

routing::Layout layout_from_json(const LayoutJson& j) {
  only_keys(j, {"width", "height", "tile", "tile_width", "tile_height", "sources", "displays"},
            "the layout");
  routing::Layout l;
  try {
    l.vds_width = integer(j.at("width"), "width", "layout");
    l.vds_height = integer(j.at("height"), "height", "layout");
    if (j.contains("tile")) l.tile_width = l.tile_height = integer(j["tile"], "tile", "layout");
    if (j.contains("tile_width")) l.tile_width = integer(j["tile_width"], "tile_width", "layout");
    if (j.contains("tile_height"))
      l.tile_height = integer(j["tile_height"], "tile_height", "layout");
    if (!j.at("sources").is_array())
      throw Error("layout file: layout key 'sources' must be an array");
    for (const LayoutJson& s : j["sources"]) {
      only_keys(s, {"rank", "x", "y", "w", "h", "layer"}, "a layout source");
      l.sources.push_back({integer(s.at("rank"), "rank", "source"), rect_of(s, "source"),
                           s.contains("layer") ? integer(s["layer"], "layer", "source") : 0});
    }
    if (j.contains("displays")) {
      if (!j["displays"].is_array())
        throw Error("layout file: layout key 'displays' must be an array");
      for (const LayoutJson& d : j["displays"]) {
        only_keys(d, {"rank", "x", "y", "w", "h"}, "a layout display");
        l.displays.push_back({integer(d.at("rank"), "rank", "display"), rect_of(d, "display")});
      }
    }
  } catch (const LayoutJson::out_of_range& e) {
    throw Error(std::string("layout file: the layout lacks a key: ") + e.what());
  }
  l.validate();
  return l;
}

routing::Layout read_layout(const std::string& path) {
  try {
    return layout_from_json(parse_file(path, "layout"));
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + " (in " + path + ")");
  }
}

Json layout_json(const routing::Layout& l) {
  LayoutJson j{{"width", l.vds_width},
               {"height", l.vds_height},
               {"tile_width", l.tile_width},
               {"tile_height", l.tile_height}};
  j["sources"] = LayoutJson::array();
  for (const routing::Source& s : l.sources)
    j["sources"].push_back({{"rank", s.rank},
                            {"x", s.rect.x},
                            {"y", s.rect.y},
                            {"w", s.rect.w},
                            {"h", s.rect.h},
                            {"layer", s.layer}});
  j["displays"] = LayoutJson::array();
  for (const routing::Display& d : l.displays)
    j["displays"].push_back(
        {{"rank", d.rank}, {"x", d.rect.x}, {"y", d.rect.y}, {"w", d.rect.w}, {"h", d.rect.h}});
  return j;
}

void write_layout(const std::string& path, const routing::Layout& l) {
  // Whole or not at all: a full disk leaves no empty layout file behind.
  AtomicFile f(path);
  const std::string text = layout_json(l).dump(1) + "\n";
  if (std::fwrite(text.data(), 1, text.size(), f.get()) != text.size()) f.fail("write", errno);
  f.commit();
}

}  // namespace tw::model
