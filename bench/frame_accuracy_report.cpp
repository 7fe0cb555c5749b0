// The report of tw-accuracy --frame: the table (text or Markdown), JSON and
// the PNG of frame time against error.
#include <fmt/core.h>

#include <algorithm>
#include <cmath>

#include "canvas.hpp"
#include "frame_accuracy_rows.hpp"
#include "report.hpp"

namespace tw::bench {
namespace {

std::string source_of(const Row& r) {
  return std::string(format_name(support::scene_format(r.job.scene)));
}

std::string note_of(const Row& r) {
  if (support::scene_is_depth(r.job.scene))
    return fmt::format("{} pixels differ from the nearest surface", r.out.mismatched);
  if (r.job.scene == support::Scene::denormal)
    return fmt::format("relative error {:.2g} on results >= FLT_MIN (denormals flush to zero)",
                       r.out.max_relative);
  return {};
}

void plot(const std::vector<Row>& rows, const std::string& path) {
  const int W = 900, H = 600, L = 90, R = 200, T = 40, B = 70;
  support::Canvas cv(W, H);
  const std::uint8_t black[3] = {0, 0, 0}, grey[3] = {210, 210, 210};
  const std::uint8_t colour[2][3] = {{215, 48, 39}, {49, 54, 149}};  // under, over
  double xmax = 1.5, ymax = 0.5;
  for (const Row& r : rows) {
    if (r.job.scene != support::Scene::random) continue;
    xmax = std::max(xmax, std::ceil(r.out.frame_ms_median));
    ymax = std::max(ymax, std::ceil(r.out.max_lsb * 2) / 2);
  }
  const auto X = [&](double ms) { return L + static_cast<int>(ms / xmax * (W - L - R)); };
  const auto Y = [&](double lsb) {
    return T + static_cast<int>((ymax - std::min(lsb, ymax)) / ymax * (H - T - B));
  };
  for (double y = 0; y <= ymax + 1e-9; y += 0.5) {
    cv.rect(L, Y(y), W - R, Y(y), grey);
    cv.text(20, Y(y) - 5, fmt::format("{:.1f}", y), black);
  }
  const double step = xmax > 20 ? 5 : xmax > 8 ? 2 : 1;
  for (double x = 0; x <= xmax + 1e-9; x += step) {
    cv.rect(X(x), T, X(x), H - B, grey);
    cv.text(X(x) - 4, H - B + 10, fmt::format("{:.0f}", x), black);
  }
  cv.rect(L, H - B, W - R, H - B, black);
  cv.rect(L, T, L, H - B, black);
  cv.text(L + 150, H - 30, "frame time ms (median)", black);
  cv.text(8, 12, "max error lsb against float64 (n layers beside each point)", black);
  for (const Row& r : rows) {
    if (r.job.scene != support::Scene::random) continue;
    const int shape = r.job.budget_name == "speed" ? 0 : r.job.budget_name == "0.55" ? 2 : 3;
    const int x = X(r.out.frame_ms_median), y = Y(r.out.max_lsb);
    cv.marker(x, y, shape, colour[r.job.op == Operator::over ? 1 : 0]);
    cv.text(x + 8, y - 4, std::to_string(r.job.ranks), black);
  }
  int ly = T + 10;
  for (int o = 0; o < 2; ++o, ly += 22) {
    cv.rect(W - R + 20, ly, W - R + 30, ly + 10, colour[o]);
    cv.text(W - R + 40, ly, o == 0 ? "under" : "over", black);
  }
  const char* budgets[] = {"speed first", "budget 0.55", "budget 0.501"};
  const int shapes[] = {0, 2, 3};
  for (int b = 0; b < 3; ++b, ly += 22) {
    cv.marker(W - R + 25, ly + 5, shapes[b], black);
    cv.text(W - R + 40, ly, budgets[b], black);
  }
  cv.save_png(path);
}

}  // namespace

void print_frame_accuracy(const FrameAccuracyOptions& o, const std::vector<Row>& rows,
                          std::optional<double> over_vs_under_lsb, double over_vs_under_bound) {
  if (o.json) {
    Json j{{"program", "tw-accuracy"},     {"mode", "frame"},
           {"host", host_line()},          {"width", o.width},
           {"height", o.height},           {"min_frames", o.frames},
           {"min_seconds", o.min_seconds}, {"rounds", o.rounds},
           {"results", Json::array()}};
    for (const Row& r : rows)
      j["results"].push_back({{"op", operator_name(r.job.op)},
                              {"layers", r.job.ranks},
                              {"scene", support::scene_name(r.job.scene)},
                              {"source", source_of(r)},
                              {"intermediate", format_name(r.out.intermediate)},
                              {"display", source_of(r)},
                              {"budget", r.job.budget_name},
                              {"bound_lsb", r.out.bound_lsb},
                              {"max_lsb", r.out.max_lsb},
                              {"mean_lsb", r.out.mean_lsb},
                              {"max_relative", r.out.max_relative},
                              {"mismatched_pixels", r.out.mismatched},
                              {"frame_ms_median", r.out.frame_ms_median},
                              {"frame_ms_min", r.out.frame_ms_min},
                              {"x_speed_first", r.speed_ratio},
                              {"wire_bytes", r.out.wire_bytes}});
    if (over_vs_under_lsb)
      j["over_vs_under"] = {{"layers", o.hard_ranks},
                            {"max_difference_lsb", *over_vs_under_lsb},
                            {"bound_lsb", over_vs_under_bound}};
    fmt::print("{}\n", j.dump());
  } else {
    const bool md = o.markdown;
    const auto cell = [&](const std::string& s, int width, bool left = false) {
      return md     ? " " + s + " |"
             : left ? fmt::format(" {:<{}}", s, width)
                    : fmt::format(" {:>{}}", s, width);
    };
    fmt::print(
        "tw-accuracy --frame: {}x{} full overlap, one rank per layer (layer = rank), RGBA8 "
        "unless said; frame time: median of at least {} frames and {} s per job, median of {} "
        "interleaved rounds | {}\n\n",
        o.width, o.height, o.frames, o.min_seconds, std::max(1, o.rounds), host_line());
    const std::vector<std::pair<std::string, int>> cols = {
        {"op", 6},       {"N", 3},       {"scene", 18},  {"in flight", 9},
        {"budget", 6},   {"bound", 6},   {"max err", 7}, {"mean err", 8},
        {"frame ms", 8}, {"x speed", 7}, {"wire MB", 7}, {"note", 0}};
    std::string head = md ? "|" : "", rule = "|";
    for (const auto& [name, w] : cols) {
      head += cell(name, w, name == "op" || name == "scene" || name == "note");
      rule += "---|";
    }
    fmt::print("{}\n", head);
    if (md) fmt::print("{}\n", rule);
    for (const Row& r : rows) {
      std::string line = md ? "|" : "";
      line += cell(std::string(operator_name(r.job.op)), 6, true);
      line += cell(std::to_string(r.job.ranks), 3);
      line += cell(std::string(support::scene_name(r.job.scene)) +
                       (r.job.scene == support::Scene::denormal ? " (rgba32f)" : ""),
                   18, true);
      line += cell(std::string(format_name(r.out.intermediate)), 9);
      line += cell(r.job.budget_name, 6);
      line += cell(
          support::scene_is_depth(r.job.scene) ? "exact" : fmt::format("{:.4f}", r.out.bound_lsb),
          6);
      line += cell(fmt::format("{:.4f}", r.out.max_lsb), 7);
      line += cell(fmt::format("{:.4f}", r.out.mean_lsb), 8);
      line += cell(fmt::format("{:.2f}", r.out.frame_ms_median), 8);
      line += cell(r.speed_ratio > 0 ? fmt::format("{:.2f}", r.speed_ratio) : "", 7);
      line += cell(fmt::format("{:.1f}", static_cast<double>(r.out.wire_bytes) / 1e6), 7);
      line += cell(note_of(r), 0, true);
      fmt::print("{}\n", line);
    }
    if (over_vs_under_lsb)
      fmt::print(
          "\nover back to front against under front to back, same {} layers (random): "
          "max difference {:.0f} LSB, within the sum of their bounds {:.4f}\n",
          o.hard_ranks, *over_vs_under_lsb, over_vs_under_bound);
    fmt::print(
        "\nerrors in 8-bit LSB against float64; in flight: the widest intermediate of the frame "
        "(a tile's head sends its own pixels, its last stage the display format); x speed: frame "
        "time against speed-first (one format throughout) of the same case; wire MB: pixel bytes "
        "all ranks sent in one frame\n");
  }
  if (!o.plot.empty()) {
    plot(rows, o.plot);
    if (!o.json) fmt::print("tw-accuracy: wrote {}\n", o.plot);
  }
}

}  // namespace tw::bench
