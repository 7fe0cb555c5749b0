// tw-model: the latency of a whole frame at any N, from the architecture
// paper's four terms and tilewire's own (frame_model.hpp), for a machine
// measured here (bench/model_measure.sh) or described by parameters.
//
//   tw-model --paper                                   # the paper's tables, recomputed
//   tw-model --machine cluster -W 3840 -H 2160 -N 16,1024,4096,65536
//   tw-model --fit DIR --transport shm --cores 2 > shm.json   # a machine from benchmark reports
//   tw-model --machine shm.json --layout wall --validate DIR/frames.jsonl --plot model.png
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <vector>

#include "cli.hpp"
#include "tilewire/compositor/pixel.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/model/measured_fit.hpp"
#include "tool.hpp"

namespace {

using namespace tw::model;

std::string mib(double bytes) {
  return bytes >= 1024.0 * 1024 * 1024 ? fmt::format("{:.1f} GiB", bytes / (1024.0 * 1024 * 1024))
                                       : fmt::format("{:.1f} MiB", bytes / (1024.0 * 1024));
}
std::string pct(double us, double interval) {
  return fmt::format("{:.1f} ({:.3f}%{})", us, 100 * us / interval,
                     us <= interval / 100 ? "" : "!");
}

void print_text(const Machine& m, const Scene& s, const std::string& layout,
                const std::vector<LayoutShape>& shapes, const std::vector<Prediction>& ps) {
  fmt::print("tw-model: {}\n", m.name);
  fmt::print(
      "  network: hop {:.2f} us, post {:.2f} us, link {:.1f} GB/s{}; compositing {:.0f} "
      "Mpx/s a stage{}; routing {:.1f} ns a source + {:.2f} ns a (tile, source)\n",
      m.net.hop_us, m.net.overhead_us, m.net.bw_gbs,
      m.net.cores > 0 ? fmt::format(", {} cores shared (wake-up {:.1f} us a barrier hop, "
                                    "{:.1f} us a received packet)",
                                    m.net.cores, m.net.switch_us, m.wake_us)
                      : "",
      m.compose_mpx, m.dt_us > 0 ? fmt::format(", measured dt {:.2f} us", m.dt_us) : "",
      m.route_ns_per_source, m.route_ns_per_overlap);
  fmt::print(
      "  scene: {}x{} VDS, tiles {}, packets of {} B, {} B/px on the wire{}, {} "
      "acquired ({}), {} displayed ({}), {:.0f} fps ({:.0f} us), layout {}\n",
      s.width, s.height, s.tile, s.packet_bytes, s.wire_bpp,
      s.mixed
          ? fmt::format(
                " (mixed precision: {} {}, budget {} LSB)", tw::compositor::operator_name(s.op),
                tw::compositor::format_name(s.format),
                s.budget_lsb > 1e299 ? std::string("none") : fmt::format("{:.2f}", s.budget_lsb))
          : "",
      s.acquire_bpp, s.acquire_cut_through ? "cut-through" : "in series", s.display_bpp,
      s.display_cut_through ? "cut-through" : "in series", s.fps, 1e6 / s.fps, layout);
  fmt::print(
      "\nFrame terms (us; latency in ms: min without, max with the display's "
      "synchronization)\n");
  fmt::print("  {:>6} {:>5} {:>6} {:>5} {:>20} {:>9} {:>9} {:>20} {:>9} {:>9} {:>15}\n", "N",
             "chain", "pkts", "B/px", "exchange", "routing", "acquire", "compositing", "display",
             "barrier", "latency [ms]");
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Prediction& p = ps[i];
    fmt::print(
        "  {:>6} {:>5} {:>6} {:>5} {:>20} {:>9.1f} {:>9.1f} {:>20} {:>9.1f} {:>9.1f} {:>15}\n",
        p.ranks, shapes[i].chain_max, shapes[i].packets_max, shapes[i].widest_bpp,
        fmt::format("{:.1f} ({})", p.exchange_us, tw::barrier::exchange_name(p.exchange)),
        p.routing_us, p.acquisition_us,
        fmt::format("{:.1f}{}", p.compositing_us, p.shared_cores ? " (cores)" : ""), p.display_us,
        p.barrier_us, fmt::format("{:.2f}-{:.2f}", p.latency_min_us / 1e3, p.latency_max_us / 1e3));
  }
  fmt::print(
      "\nSerial part of the frame (us and % of the {:.0f} us interval; ! over the 1% "
      "target)\n",
      1e6 / s.fps);
  fmt::print("  {:>6} {:>24} {:>24} {:>24}\n", "N", "one call", "declared before render",
             "predicted (no exchange)");
  for (const Prediction& p : ps)
    fmt::print("  {:>6} {:>24} {:>24} {:>24}\n", p.ranks, pct(p.serial_us, p.interval_us),
               pct(p.serial_declared_us, p.interval_us), pct(p.serial_predicted_us, p.interval_us));
  fmt::print(
      "\nTransport per rank: every pair connected (a full mesh) / only the peers the routes "
      "need (connections on demand, what the stage engine does)\n");
  fmt::print("  {:>6} {:>6} {:>18} {:>26} {:>26}\n", "N", "peers", "queue pairs",
             "registered (pinned)", "first-frame set-up [ms]");
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Prediction& p = ps[i];
    fmt::print("  {:>6} {:>6} {:>18} {:>26} {:>26}\n", p.ranks, shapes[i].peers_max,
               fmt::format("{} / {}", p.qps_mesh, p.qps_needed),
               mib(p.registered_mesh_bytes) + " / " + mib(p.registered_needed_bytes),
               fmt::format("{:.2f} / {:.2f}", p.connect_mesh_us / 1e3, p.connect_needed_us / 1e3));
  }
}

// The paper's two scenes (1280x1024 and 2048x1536 RGB, every image over
// the whole surface, one display) with this machine's figures, in the
// paper's columns: synchronization up to half the interval, acquisition
// from cut-through to in series, compositing with tilewire's serial part
// (exchange, routing, display barrier) beside it.
void print_paper_scenes(const Machine& m, Scene s, const std::vector<int>& ns, bool json) {
  Json doc{{"program", "tw-model"},
           {"mode", "paper-scenes"},
           {"machine", machine_json(m)},
           {"rows", Json::array()}};
  if (!json)
    fmt::print(
        "tw-model --paper-scenes: the paper's tables with {}\n  (RGB, {} B packets, "
        "{:.0f} fps, acquisition at {:.1f} GB/s, display into the display rank)\n",
        m.name, s.packet_bytes, s.fps, m.acquire_gbs);
  const int sizes[2][2] = {{1280, 1024}, {2048, 1536}};
  for (int t = 0; t < 2; ++t) {
    s.width = sizes[t][0];
    s.height = sizes[t][1];
    s.wire_bpp = s.acquire_bpp = s.display_bpp = 3;
    s.mixed = false;  // RGB through every stage, as the paper has it
    if (!json) {
      fmt::print("\nTable {}, {}x{} RGB images\n", t + 1, s.width, s.height);
      fmt::print("  {:>6} {:>10} {:>17} {:>12} {:>9} {:>26} {:>15}\n", "N", "sync [ms]",
                 "acquisition [ms]", "compositing", "display", "serial: exch+route+barrier",
                 "latency [ms]");
    }
    for (const int n : ns) {
      Scene series = s;
      series.acquire_cut_through = false;
      const LayoutShape sh = full_overlap_shape(n, s);
      const Prediction lo = predict(m, s, sh), hi = predict(m, series, sh);
      const double serial = lo.exchange_us + lo.routing_us + lo.barrier_us;
      if (json) {
        doc["rows"].push_back(
            {{"table", t + 1},
             {"width", s.width},
             {"height", s.height},
             {"ranks", n},
             {"sync_max_ms", lo.sync_max_us / 1e3},
             {"acquisition_ms", {lo.acquisition_us / 1e3, hi.acquisition_us / 1e3}},
             {"compositing_ms", lo.compositing_us / 1e3},
             {"display_ms", lo.display_us / 1e3},
             {"serial_ms", serial / 1e3},
             {"latency_ms", {lo.latency_min_us / 1e3, hi.latency_max_us / 1e3}}});
        continue;
      }
      fmt::print("  {:>6} {:>10} {:>17} {:>12.2f} {:>9.3f} {:>26.3f} {:>15}\n", n,
                 fmt::format("0-{:.2f}", lo.sync_max_us / 1e3),
                 fmt::format("{:.3f}-{:.2f}", lo.acquisition_us / 1e3, hi.acquisition_us / 1e3),
                 lo.compositing_us / 1e3, lo.display_us / 1e3, serial / 1e3,
                 fmt::format("{:.2f}-{:.2f}", lo.latency_min_us / 1e3, hi.latency_max_us / 1e3));
    }
  }
  if (json) fmt::print("{}\n", doc.dump());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tw-model: a frame's latency at any N, term by term (docs/PERFORMANCE.md)"};
  bool paper = false, json = false, no_vsync = false;
  std::string machine_name = "cluster", layout = "full", displays = "1x1", scene_kind = "blend";
  std::string acquire = "cut-through", display = "cut-through", plot_path, validate_path;
  std::vector<int> ns{16, 1024, 4096, 65536};
  Scene s;
  double wire_bpp = 0, acquire_bpp = -1, display_bpp = 0;
  std::string budget = "0.55", format = "rgba8";
  app.add_flag("--paper", paper, "recompute the paper's two tables beside the published ones");
  bool paper_scenes = false;
  app.add_flag("--paper-scenes", paper_scenes,
               "the paper's two scenes with this machine's figures (-N, default 16,1024)");
  FitInputs fit;
  app.add_option("--fit", fit.dir,
                 "print a machine file fitted to the benchmark reports in this directory "
                 "(bench/model_measure.sh)");
  app.add_option("--transport", fit.transport, "--fit: shm, rxe or ib")
      ->check(CLI::IsMember({"shm", "rxe", "ib"}))
      ->capture_default_str();
  app.add_option("--host-cores", fit.cores, "--fit: the cores the measured ranks shared");
  app.add_option("--machine", machine_name, "cluster, or a machine JSON file (model_measure.sh)")
      ->capture_default_str();
  Machine flags;  // the flags that override the machine
  std::string rates_from;
  app.add_option("--rates-from", rates_from,
                 "take the compositing rate and the routing costs from this machine file (a "
                 "cluster's cores measured as this host's)");
  app.add_option("--hop-us", flags.net.hop_us, "one-way small-write latency, us");
  app.add_option("--overhead-us", flags.net.overhead_us, "post cost per write, us");
  app.add_option("--link-gbs", flags.net.bw_gbs, "link bandwidth, GB/s (200 Gb/s = 25)");
  app.add_option("--cores", flags.net.cores, "cores the ranks share (0: one each)");
  app.add_option("--switch-us", flags.net.switch_us, "wake-up cost of an oversubscribed rank");
  app.add_option("--compose-mpx", flags.compose_mpx, "one stage's compositing rate, Mpx/s");
  app.add_option("--dt-us", flags.dt_us, "a measured packet-stage time, us (0: from the parts)");
  app.add_option("--acquire-gbs", flags.acquire_gbs, "image readback rate, GB/s");
  app.add_option("--display-gbs", flags.display_gbs, "rate into a display, GB/s (0: the link)");
  app.add_option("--connect-us", flags.connect_us, "one connection's set-up, us");
  app.add_option("-k,--fanout", flags.fanout, "the tree's fan-out");
  app.add_option("-W,--width", s.width, "VDS width")->capture_default_str();
  app.add_option("-H,--height", s.height, "VDS height")->capture_default_str();
  app.add_option("--tile", s.tile, "tile size (square)")->capture_default_str();
  app.add_option("--fps", s.fps, "frames per second (the interval)")->capture_default_str();
  app.add_option("--packet", s.packet_bytes, "packet payload bytes")->capture_default_str();
  app.add_option("--scene", scene_kind,
                 "what is composited: blend (RGBA8), depth (RGBA8 + float depth), depth24 (RGB8 "
                 "+ 24-bit depth on the wire), mip (one channel)")
      ->check(CLI::IsMember({"blend", "depth", "depth24", "mip"}))
      ->capture_default_str();
  app.add_option("--format", format, "blend: the source format (rgba8, rgba16, rgba32f)")
      ->check(CLI::IsMember({"rgba8", "rgba16", "rgba32f"}))
      ->capture_default_str();
  app.add_option("--budget", budget,
                 "blend: the error budget in 8-bit LSB that picks the intermediates (as "
                 "PipelineConfig::error_budget_lsb), or 'speed' for the source format throughout")
      ->capture_default_str()
      ->check(tw::support::cli::RealRangeOr(0, 1e6, {"speed"}));
  app.add_option("--wire-bpp", wire_bpp, "bytes per pixel on the wire (overrides --scene)");
  app.add_option("--acquire-bpp", acquire_bpp, "bytes per pixel acquired (overrides --scene)");
  app.add_option("--display-bpp", display_bpp, "bytes per pixel displayed (overrides --scene)");
  app.add_option("--acquire", acquire, "cut-through or series")
      ->check(CLI::IsMember({"cut-through", "series"}))
      ->capture_default_str();
  app.add_option("--display", display, "cut-through or series")
      ->check(CLI::IsMember({"cut-through", "series"}))
      ->capture_default_str();
  app.add_flag("--no-vsync", no_vsync, "no synchronization with the display's scan-out");
  app.add_option("--render-ms", s.render_ms,
                 "render time a declared frame hides (default: half "
                 "the interval)");
  app.add_option("--layout", layout,
                 "full, wall, random, or a layout JSON file (tw-demo "
                 "--layout-out)")
      ->capture_default_str();
  app.add_option("--displays", displays, "display grid CxR for a generated layout")
      ->capture_default_str();
  app.add_option("-N,--ranks", ns, "rank counts")
      ->delimiter(',')
      ->check(tw::support::cli::Range(1, 1 << 24));
  app.add_option("--validate", validate_path,
                 "tw-pipeline --json frame reports (one a line) to set beside the model");
  app.add_option("--plot", plot_path, "write a PNG of the terms against N");
  app.add_flag("--json", json, "print JSON");
  tw::support::cli::harden(app, "tw-model");
  CLI11_PARSE(app, argc, argv);
  try {
    if (paper) {
      print_paper(json);
      return 0;
    }
    if (!fit.dir.empty()) {
      Json j = machine_json(fit_machine(fit));
      j["measured_by"] = "bench/model_measure.sh; tw-model --fit " + fit.dir + " --transport " +
                         fit.transport + " --host-cores " + std::to_string(fit.cores);
      fmt::print("{}\n", j.dump(2));
      return 0;
    }
    Machine m = machine_name == "cluster" ? machine_preset("cluster")
                                          : read_machine(machine_name, Machine{});
    if (!rates_from.empty()) {
      const Machine r = read_machine(rates_from, Machine{});
      m.compose_mpx = r.compose_mpx;
      m.route_ns_per_source = r.route_ns_per_source;
      m.route_ns_per_overlap = r.route_ns_per_overlap;
      m.name += ", compositing and routing as measured in " + rates_from;
    }
    const auto given = [&](const char* name) { return app.count(name) > 0; };
    if (given("--hop-us")) m.net.hop_us = flags.net.hop_us;
    if (given("--overhead-us")) m.net.overhead_us = flags.net.overhead_us;
    if (given("--link-gbs")) m.net.bw_gbs = flags.net.bw_gbs;
    if (given("--cores")) m.net.cores = flags.net.cores;
    if (given("--switch-us")) m.net.switch_us = flags.net.switch_us;
    if (given("--compose-mpx")) m.compose_mpx = flags.compose_mpx;
    if (given("--dt-us")) m.dt_us = flags.dt_us;
    if (given("--acquire-gbs")) m.acquire_gbs = flags.acquire_gbs;
    if (given("--display-gbs")) m.display_gbs = flags.display_gbs;
    if (given("--connect-us")) m.connect_us = flags.connect_us;
    if (given("--fanout")) m.fanout = flags.fanout;
    check(m);
    // The buffers the scene needs: acquired, on the wire, displayed.
    const struct {
      double wire, acquire, display;
    } kind = scene_kind == "depth"     ? decltype(kind){8, 8, 4}
             : scene_kind == "depth24" ? decltype(kind){6, 8, 4}
             : scene_kind == "mip"     ? decltype(kind){1, 1, 1}
                                       : decltype(kind){4, 4, 4};
    s.wire_bpp = wire_bpp > 0 ? wire_bpp : kind.wire;
    // A blend's partial composites travel in the pipeline's mixed-precision
    // intermediates; depth is exact in its source format; a MIP or a given
    // size is what it says.
    s.format = format == "rgba16"    ? tw::compositor::PixelFormat::rgba16
               : format == "rgba32f" ? tw::compositor::PixelFormat::rgba32f
                                     : tw::compositor::PixelFormat::rgba8;
    if (scene_kind == "blend" && wire_bpp <= 0) {
      s.mixed = true;
      s.wire_bpp = double(tw::compositor::bytes_per_pixel(s.format));
      if (budget == "speed") {
        s.budget_lsb = 1e300;
      } else {
        try {
          s.budget_lsb = std::stod(budget);
        } catch (const std::exception&) {
          throw tw::Error("tw-model: --budget '" + budget + "' is not a number or 'speed'");
        }
        if (!(s.budget_lsb > 0)) throw tw::Error("tw-model: --budget must be positive");
      }
    }
    s.op = scene_kind == "blend" ? tw::compositor::Operator::under
           : scene_kind == "mip" ? tw::compositor::Operator::max
                                 : tw::compositor::Operator::depth;
    s.acquire_bpp = acquire_bpp >= 0 ? acquire_bpp : kind.acquire;
    s.display_bpp = display_bpp > 0 ? display_bpp : kind.display;
    s.acquire_cut_through = acquire == "cut-through";
    s.display_cut_through = display == "cut-through";
    s.vsync = !no_vsync;
    check(s);
    if (paper_scenes) {
      if (app.count("-N") == 0) ns = {16, 1024};
      print_paper_scenes(m, s, ns, json);
      return 0;
    }
    LayoutChoice lc;
    lc.name = layout;
    {
      const tw::support::cli::Pair grid =
          tw::support::cli::parse_pair("tw-model", "--displays", displays, 256);
      lc.display_cols = grid.a;
      lc.display_rows = grid.b;
    }
    if (layout != "full" && layout != "wall" && layout != "random") {
      lc.from_file = true;
      lc.file = read_layout(layout);
      // The model's N is the ranks the file names, 0..N-1: a rank that no
      // source or display names would be an idle rank modelled into the job
      // (a display on rank 1000000 modelled N = 1000001).
      std::vector<int> named;
      for (const auto& src : lc.file.sources)
        named.push_back(src.rank);
      for (const auto& d : lc.file.displays)
        named.push_back(d.rank);
      std::sort(named.begin(), named.end());
      named.erase(std::unique(named.begin(), named.end()), named.end());
      for (std::size_t r = 0; r < named.size(); ++r)
        if (named[r] != static_cast<int>(r))
          throw tw::Error("tw-model: layout " + layout + ": rank " + std::to_string(r) +
                          " is in no source or display, but rank " + std::to_string(named[r]) +
                          " is: the model takes N from the ranks the layout names, 0 to N - 1");
      s.width = lc.file.vds_width;
      s.height = lc.file.vds_height;
      if (app.count("--tile") == 0) s.tile = lc.file.tile_width;
      ns.clear();
      ns.push_back(0);  // the file's own N
    }
    std::vector<LayoutShape> shapes;
    std::vector<Prediction> ps;
    for (const int n : ns) {
      if (!lc.from_file && n <= 0)
        throw tw::Error("tw-model: N = " + std::to_string(n) + " ranks; need at least 1");
      shapes.push_back(shape_for(lc, n, s));
      ps.push_back(predict(m, s, shapes.back()));
    }
    std::vector<Validation> measured;
    if (!validate_path.empty()) measured = validate(validate_path, m);
    if (json) {
      Json doc{{"program", "tw-model"}, {"machine", machine_json(m)}, {"layout", layout}};
      doc["scene"] = Json{{"width", s.width},
                          {"height", s.height},
                          {"tile", s.tile},
                          {"fps", s.fps},
                          {"packet_bytes", s.packet_bytes},
                          {"wire_bpp", s.wire_bpp},
                          {"acquire_bpp", s.acquire_bpp},
                          {"display_bpp", s.display_bpp}};
      doc["predictions"] = Json::array();
      for (std::size_t i = 0; i < ps.size(); ++i) {
        Json row = prediction_json(ps[i]);
        row["chain_max"] = shapes[i].chain_max;
        row["packets_max"] = shapes[i].packets_max;
        row["peers_max"] = shapes[i].peers_max;
        doc["predictions"].push_back(row);
      }
      if (!measured.empty()) {
        doc["validation"] = Json::array();
        print_validation(measured, true, &doc["validation"]);
      }
      fmt::print("{}\n", doc.dump());
    } else {
      print_text(m, s, layout, shapes, ps);
      if (!measured.empty()) print_validation(measured, false, nullptr);
    }
    if (!plot_path.empty()) {
      // The measured frames of the layout plotted (a file's: all of them).
      std::vector<Validation> shown;
      for (const Validation& v : measured)
        if (lc.from_file || v.layout == lc.name) shown.push_back(v);
      plot(plot_path, ps, shown, m.name);
      if (!json) fmt::print("\nplot: {}\n", plot_path);
    }
  } catch (const std::exception& e) {
    // The model's own errors name the program already.
    const std::string_view m = e.what();
    fmt::print(stderr, "{}{}\n", m.starts_with("tw-model: ") ? "" : "tw-model: ", m);
    return 1;
  }
  return 0;
}
