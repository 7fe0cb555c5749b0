// tw-model --paper: the Sepia-2 paper's two tables recomputed from its own
// parameters, each row beside the published one, and the arithmetic of
// every figure that does not follow from them.
#include <fmt/core.h>

#include <string>

#include "tilewire/model/paper.hpp"
#include "tool.hpp"

namespace tw::model {
namespace {

std::string figure(const Published& p) {
  return fmt::format("{:.{}f}", p.value, p.decimals);
}

// How column c of a row is computed, with the row's numbers.
std::string arithmetic(const PaperRow& r, const PaperTerms& t, const PaperParams& p,
                       PaperColumn c) {
  const double bytes = double(r.width) * r.height * p.bytes_per_pixel;
  const double d = t[PaperColumn::display];
  switch (c) {
    case PaperColumn::sync_max:
      return fmt::format("display / 2 = {:.3f} / 2 = {:.3f} ms", d, d / 2);
    case PaperColumn::acquisition_max:
    case PaperColumn::display:
      return fmt::format("{:.0f} B / {:.2f} MB/s = {:.3f} ms", bytes, p.display_mbs, d);
    case PaperColumn::compositing:
      return fmt::format("(p + N - 1) dt = ({} + {}) x {:.0f} us = {:.3f} ms", t.packets, r.n - 1,
                         p.dt_us, t[c]);
    case PaperColumn::latency_min:
      return fmt::format("compositing + display = {:.3f} + {:.3f} = {:.3f} ms",
                         t[PaperColumn::compositing], d, t[c]);
    case PaperColumn::latency_max:
      return fmt::format(
          "sync + acquisition + compositing + display = {:.3f} + {:.3f} + {:.3f} + {:.3f} = {:.3f} "
          "ms",
          t[PaperColumn::sync_max], d, t[PaperColumn::compositing], d, t[c]);
  }
  return {};
}

}  // namespace

void print_paper(bool json) {
  const PaperFit fit = fit_paper();
  const PaperParams& p = fit.params;
  PaperParams stated = p;
  stated.display_mbs = 495;
  PaperParams small = p;
  small.packet_bytes = 1024;
  const PaperTerms t495 = paper_terms(1280, 1024, 16, stated);
  const PaperTerms t495b = paper_terms(2048, 1536, 16, stated);
  const PaperTerms t1k = paper_terms(1280, 1024, 16, small);
  Json doc{{"program", "tw-model"},
           {"mode", "paper"},
           {"dt_us", p.dt_us},
           {"packet_bytes", p.packet_bytes},
           {"packet_bytes_reproducing", {fit.packet_lo, fit.packet_hi}},
           {"display_mbs", p.display_mbs},
           {"display_mbs_reproducing", {fit.rate_lo_mbs, fit.rate_hi_mbs}},
           {"cells_agreeing", fit.cells_agreeing},
           {"cells", fit.cells},
           {"rows", Json::array()}};
  if (!json) {
    fmt::print("tw-model --paper: the Sepia-2 paper's tables from its own parameters\n");
    fmt::print(
        "  compositing (p + N - 1) dt, dt = {:.0f} us; packets of {} B: sizes {}-{} B of the "
        "stated 1024-4096 B reproduce every compositing figure (1024 B: p = {}, {:.1f} ms "
        "at N = 16 in table 1)\n",
        p.dt_us, p.packet_bytes, fit.packet_lo, fit.packet_hi, t1k.packets,
        t1k[PaperColumn::compositing]);
    fmt::print(
        "  acquisition and display at {:.2f} MB/s: {:.2f}-{:.2f} MB/s reproduce {} of {} "
        "figures; the stated 495 MB/s gives {:.2f} ms and {:.2f} ms, not 8.5 and 20.5 (the "
        "effective rate is {:.3f} of it)\n",
        p.display_mbs, fit.rate_lo_mbs, fit.rate_hi_mbs, fit.cells_agreeing, fit.cells,
        t495[PaperColumn::display], t495b[PaperColumn::display], p.display_mbs / 495);
    fmt::print(
        "  synchronization: half the image's scan-out; latency min = compositing + display, "
        "max = all four at their maxima\n");
  }
  int table = 0;
  for (const PaperRow& r : paper_rows()) {
    const PaperTerms t = paper_terms(r.width, r.height, r.n, p);
    Json row{{"table", r.table}, {"width", r.width},     {"height", r.height},
             {"n", r.n},         {"packets", t.packets}, {"columns", Json::array()}};
    if (!json && r.table != table) {
      table = r.table;
      fmt::print("\nTable {}, {}x{} RGB images ({} packets of {} B)\n", r.table, r.width, r.height,
                 t.packets, p.packet_bytes);
      fmt::print("  {:>5} {:>10}  {:>15} {:>15} {:>15} {:>15} {:>21}\n", "N", "", "sync [ms]",
                 "acquisition", "compositing", "display", "latency [ms]");
    }
    for (int c = 0; c < kPaperColumns; ++c) {
      const bool ok = r.ms[c].agrees(t.ms[c]);
      row["columns"].push_back({{"name", column_name(static_cast<PaperColumn>(c))},
                                {"published", r.ms[c].value},
                                {"computed", t.ms[c]},
                                {"agrees", ok}});
    }
    if (json) {
      doc["rows"].push_back(row);
      continue;
    }
    const auto cell = [&](int c, bool range) {
      const std::string v = fmt::format("{:.{}f}", t.ms[c], r.ms[c].decimals + 1);
      return (range ? "0-" + v : v) + (r.ms[c].agrees(t.ms[c]) ? "  " : " x");
    };
    fmt::print("  {:>5} {:>10}  {:>15} {:>15} {:>15} {:>15} {:>21}\n", r.n, "published",
               "0-" + figure(r.ms[0]), "0-" + figure(r.ms[1]), figure(r.ms[2]), figure(r.ms[3]),
               figure(r.ms[4]) + "-" + figure(r.ms[5]));
    fmt::print("  {:>5} {:>10}  {:>15} {:>15} {:>15} {:>15} {:>21}\n", "", "computed",
               cell(0, true), cell(1, true), cell(2, false), cell(3, false),
               fmt::format("{:.2f}-{:.2f}{}", t.ms[4], t.ms[5],
                           r.ms[4].agrees(t.ms[4]) && r.ms[5].agrees(t.ms[5]) ? "  " : " x"));
    for (int c = 0; c < kPaperColumns; ++c) {
      if (r.ms[c].agrees(t.ms[c])) continue;
      const auto col = static_cast<PaperColumn>(c);
      fmt::print("        x {} does not follow: {}; published {} ms ({:+.2f} ms)\n",
                 column_name(col), arithmetic(r, t, p, col), figure(r.ms[c]),
                 r.ms[c].value - t.ms[c]);
    }
  }
  if (json) fmt::print("{}\n", doc.dump());
}

}  // namespace tw::model
