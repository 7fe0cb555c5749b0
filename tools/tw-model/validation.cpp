// tw-model --validate: tw-pipeline's measured frames
// beside the model's prediction for the same layout, image and packet
// size, term by term where the pipeline measures the term on its own.
#include <fmt/core.h>

#include <algorithm>
#include <cstdio>
#include <utility>

#include "tilewire/core/error.hpp"
#include "tool.hpp"

namespace tw::model {
namespace {

double field(const Json& j, const char* key, int line) {
  if (!j.contains(key) || !j[key].is_number())
    throw Error(fmt::format("tw-model: validation line {} has no number '{}'", line, key));
  return j[key].get<double>();
}

}  // namespace

std::vector<Validation> validate(const std::string& path, const Machine& m) {
  // Launches of one configuration are grouped; the model meets their medians.
  std::vector<std::pair<std::string, std::vector<Json>>> groups;
  for (Json& j : read_reports(path, "tw-model --validate")) {
    const int line = j["line"].get<int>();
    if (j.value("program", "") != "tw-pipeline" || j.value("mode", "") != "frame")
      throw Error(
          fmt::format("tw-model: validation line {} of {} is not a tw-pipeline frame "
                      "report",
                      line, path));
    for (const char* key : {"ranks", "width", "height", "tile", "packet_bytes", "frame_us_median",
                            "exchange_us_median", "empty_exchange_us_median", "route_us_median",
                            "composite_us_median", "display_us_median"})
      (void)field(j, key, line);
    const std::string key = fmt::format(
        "{} {} {} {} {} {} {} {} {} {}", j["ranks"].get<double>(), j.value("layout", "full"),
        j.value("displays", "1x1"), j.value("op", "under"), j.value("depth_wire", ""),
        j["width"].get<double>(), j["height"].get<double>(), j["tile"].get<double>(),
        j["packet_bytes"].get<double>(), j.value("predicted", false));
    auto it =
        std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == key; });
    if (it == groups.end()) it = groups.insert(groups.end(), {key, {}});
    it->second.push_back(std::move(j));
  }
  std::vector<Validation> out;
  for (const auto& group : groups) {
    const std::vector<Json>& runs = group.second;  // (a lambda may not capture a binding)
    const Json& j = runs.front();
    const int line = j["line"].get<int>();
    const auto median = [&](const char* f) {
      std::vector<double> v;
      v.reserve(runs.size());
      for (const Json& r : runs)
        v.push_back(r[f].get<double>());
      return median_of(std::move(v));
    };
    Scene s;
    LayoutChoice c;
    try {
      s = scene_of_report(j);
      c = layout_of_report(j);
    } catch (const Error& e) {
      throw Error(fmt::format("{} (validation line {} of {})", e.what(), line, path));
    }
    const std::string op = j.value("op", "under");
    Validation v;
    v.ranks = static_cast<int>(field(j, "ranks", line));
    v.layout = c.name;
    v.op = op;
    v.launches = static_cast<int>(runs.size());
    v.model = predict(m, s, shape_for(c, v.ranks, s));
    if (j.value("predicted", false)) v.model.exchange_us = 0;
    v.frame_us = median("frame_us_median");
    v.queue_pairs = j.value("queue_pairs_max", 0.0);
    v.registered_bytes = j.value("registered_bytes_max", 0.0);
    v.exchange_us = median("empty_exchange_us_median");
    v.frame_exchange_us = median("exchange_us_median");
    v.route_us = median("route_us_median");
    v.composite_us = median("composite_us_median");
    v.display_us = median("display_us_median");
    out.push_back(v);
  }
  return out;
}

void print_validation(const std::vector<Validation>& v, bool json, Json* out) {
  const auto err = [](double model, double measured) {
    return measured > 0 ? (model - measured) / measured : 0.0;
  };
  if (!json) {
    fmt::print(
        "\nValidation: tw-pipeline's measured medians over launches (run), us: measured / "
        "model (model / measured - 1)\n"
        "  (the exchange of an empty frame, whose ranks arrive together as the model's do; "
        "the measured routes also\n"
        "  solve the layout and plan the frame, the model's are route_for alone; the "
        "display barrier as rank 0, its tree's root, sees it)\n");
    fmt::print("  {:>3} {:>6} {:>5} {:>3}  {:>23} {:>23} {:>25} {:>23} {:>25} {:>9} {:>17}\n", "N",
               "layout", "op", "run", "exchange (empty frame)", "routes (+ plan)",
               "composite + display", "display barrier", "frame", "QPs", "registered MiB");
  }
  for (const Validation& x : v) {
    const Prediction& p = x.model;
    const double composite = p.compositing_us + p.display_us;
    const double frame = p.exchange_us + p.routing_us + composite + p.barrier_us;
    if (json) {
      out->push_back({{"ranks", x.ranks},
                      {"launches", x.launches},
                      {"layout", x.layout},
                      {"op", x.op},
                      {"exchange_us", {x.exchange_us, p.exchange_us}},
                      {"frame_exchange_us", x.frame_exchange_us},
                      {"routing_us", {x.route_us, p.routing_us}},
                      {"composite_us", {x.composite_us, composite}},
                      {"display_barrier_us", {x.display_us, p.barrier_us}},
                      {"frame_us", {x.frame_us, frame}},
                      {"frame_error", err(frame, x.frame_us)},
                      {"queue_pairs", {x.queue_pairs, p.qps_mesh}},
                      {"registered_bytes", {x.registered_bytes, p.registered_mesh_bytes}}});
      continue;
    }
    const auto cell = [&](double measured, double model) {
      return fmt::format("{:.1f} / {:.1f} ({:+.0f}%)", measured, model, 100 * err(model, measured));
    };
    fmt::print("  {:>3} {:>6} {:>5} {:>3}  {:>23} {:>23} {:>25} {:>23} {:>25} {:>9} {:>17}\n",
               x.ranks, x.layout, x.op, x.launches, cell(x.exchange_us, p.exchange_us),
               cell(x.route_us, p.routing_us), cell(x.composite_us, composite),
               cell(x.display_us, p.barrier_us), cell(x.frame_us, frame),
               fmt::format("{:.0f} / {}", x.queue_pairs, p.qps_mesh),
               fmt::format("{:.1f} / {:.1f}", x.registered_bytes / 1048576,
                           p.registered_mesh_bytes / 1048576));
  }
}

}  // namespace tw::model
