// tw-pipeline: the pipeline's frame time through the frame API, and its
// per-stage latency, under tw-run -n N.
//   frame:   N images on a VDS (--layout full: every image covers it; wall:
//            a grid of partly overlapping images; random), composited with
//            --op under|over|depth onto --displays CxR; frame time
//            min/median/p99, the median breakdown, bytes moved, and the
//            floor of this host (its copy and kernel rates) beside it, then
//            an empty frame's fixed cost. --render-us U spends U us of CPU
//            (a stand-in render) before each composite; --declare declares
//            each frame before it, so the exchange and routes run ahead, and
//            the report gives the serial part either way.
//   latency: one tile, N stages in a chain, p packets; the display rank's
//            frame latency for each p, fitted to l = (p + N - 1) * dt.
//   tw-run -n 4 bench/tw-pipeline --layout wall --op depth --displays 2x2 [--json]
//            [--depth-wire opaque24]
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <vector>

#include "cli.hpp"
#include "pipeline_floor.hpp"
#include "report.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/model/scene_layouts.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "topology.hpp"

namespace {

using namespace tw;
using compositor::Operator;
using compositor::PixelFormat;

// serial_us: what composite() spent before compositing (bounds, exchange,
// routes), or, declared ahead, what it still waited for them.
struct Sample {
  double total_us, bounds_us, exchange_us, route_us, composite_us, display_us, serial_us;
};

// How a frame is driven: a render of `render_us` of CPU before each
// composite, the frame declared before it or not.
struct Drive {
  double render_us = 0;
  bool declare = false;
};

// The stand-in for a renderer: `us` of CPU on this thread.
void render(double us) {
  const std::int64_t end = now_ns() + static_cast<std::int64_t>(us * 1e3);
  while (now_ns() < end) {
  }
}

// Runs `frames` frames (after `warmup`) and returns this rank's samples.
std::vector<Sample> run_frames(pipeline::Pipeline& p, const pipeline::SourceImage& img, int frames,
                               int warmup, const Drive& drive = {}) {
  std::vector<Sample> out;
  for (int f = 0; f < frames + warmup; ++f) {
    const auto deadline = Deadline::after(std::chrono::seconds(60));
    if (drive.declare) p.declare({{img.x, img.y, img.width, img.height}, img.layer}, deadline);
    if (drive.render_us > 0) render(drive.render_us);
    p.composite(img, deadline);
    const pipeline::FrameStats& s = p.stats();
    const double serial =
        s.declared ? s.declared_wait_ns / 1e3 : (s.bounds_ns + s.exchange_ns + s.route_ns) / 1e3;
    if (f >= warmup)
      out.push_back({s.total_ns / 1e3, s.bounds_ns / 1e3, s.exchange_ns / 1e3, s.route_ns / 1e3,
                     s.composite_ns / 1e3, s.display_ns / 1e3, serial});
  }
  return out;
}

struct FrameArgs {
  model::LayoutKind layout = model::LayoutKind::full;
  std::string layout_name, displays;
  int frames = 50, warmup = 5;
  bool json = false, floor = true, predict = false;
  Drive drive;
};

bench::Stats stats_of(const std::vector<Sample>& v, double Sample::*field) {
  std::vector<double> x;
  for (const Sample& s : v)
    x.push_back(s.*field);
  return bench::summarize(x);
}

// The frame mode: see the file comment.
void frame_mode(verbs::Device& dev, verbs::Bootstrap& boot, const pipeline::PipelineConfig& cfg,
                const FrameArgs& a, const bench::Json& run) {
  const int n = boot.size(), me = boot.rank();
  const bool depth = cfg.op == Operator::depth;
  // The host's rates first, on rank 0 alone (the others wait in the barrier).
  bench::HostRates rates;
  const bool packed = cfg.depth_wire == pipeline::DepthWire::opaque24;
  if (me == 0 && a.floor) rates = bench::measure_rates(cfg.op, cfg.format, packed);
  boot.barrier();
  // --predict: every rank knows every rank's placement (the layout kind is
  // a pure function of rank and size), so no frame needs an exchange.
  bool nobody_has_pixels = false;  // the empty-frame phase below
  pipeline::PipelineConfig config = cfg;
  if (a.predict)
    config.predictor = [&](std::uint32_t, std::span<pipeline::Declaration> every) {
      for (int r = 0; r < n; ++r)
        every[static_cast<std::size_t>(r)] =
            nobody_has_pixels
                ? pipeline::Declaration{}
                : pipeline::Declaration{
                      model::placement(a.layout, r, n, cfg.vds_width, cfg.vds_height), r};
    };
  // Set-up: the pipeline, its barrier and the rendezvous address book
  // (peers connect in the first frame that needs them).
  const std::int64_t setup_start = now_ns();
  pipeline::Pipeline p(dev, boot, config);
  const double setup_us = static_cast<double>(now_ns() - setup_start) / 1e3;
  const pipeline::Rect at = model::placement(a.layout, me, n, cfg.vds_width, cfg.vds_height);
  const model::ScenePixels px = model::scene_pixels(me, at.w, at.h, depth);
  pipeline::SourceImage img;
  img.width = at.w;
  img.height = at.h;
  img.x = at.x;
  img.y = at.y;
  img.color = px.color.data();
  img.depth = depth ? px.depth.data() : nullptr;
  img.layer = me;
  // The first frame connects the peers its routes need (connections on
  // demand): timed apart from the steady frames, driven as they are (a
  // declared frame connects during its render), from composite()'s call.
  const Deadline first_deadline = Deadline::after(std::chrono::seconds(120));
  if (a.drive.declare)
    p.declare({{img.x, img.y, img.width, img.height}, img.layer}, first_deadline);
  if (a.drive.render_us > 0) render(a.drive.render_us);
  const std::int64_t first_start = now_ns();
  (void)p.composite(img, first_deadline);
  const double first_frame_us = static_cast<double>(now_ns() - first_start) / 1e3;
  const double first_connect_us = static_cast<double>(p.stats().connect_ns) / 1e3;
  const auto samples = run_frames(p, img, a.frames, a.warmup, a.drive);
  const pipeline::FrameStats last = p.stats();
  const bench::RankWork mine{last.bytes_received,   last.bytes_sent,      last.pixels_composited,
                             last.depth24_inexact,  last.connected_peers, last.queue_pairs,
                             last.registered_bytes, last.receive_bytes,   last.granted_bytes};
  std::vector<bench::RankWork> work;
  for (const auto& b : boot.allgather(std::as_bytes(std::span(&mine, 1)))) {
    bench::RankWork w;
    std::memcpy(&w, b.data(), sizeof(w));
    work.push_back(w);
  }
  // An empty frame: nobody has pixels; what is left is the fixed cost.
  pipeline::SourceImage none;
  nobody_has_pixels = true;
  const auto empty = run_frames(p, none, std::max(10, a.frames / 4), 2);
  if (me != 0) return;
  const bench::Stats t = stats_of(samples, &Sample::total_us);
  const bench::Stats e = stats_of(empty, &Sample::total_us);
  std::uint64_t sent = 0, received = 0, composited = 0, inexact = 0;
  bench::RankWork most;  // the largest transport footprint of any rank
  double peers_mean = 0;
  for (const bench::RankWork& w : work) {
    peers_mean += static_cast<double>(w.connected_peers) / static_cast<double>(work.size());
    sent += w.bytes_sent;
    received += w.bytes_received;
    composited += w.pixels_composited;
    inexact += w.depth24_inexact;
    most.connected_peers = std::max(most.connected_peers, w.connected_peers);
    most.queue_pairs = std::max(most.queue_pairs, w.queue_pairs);
    most.registered_bytes = std::max(most.registered_bytes, w.registered_bytes);
    most.receive_bytes = std::max(most.receive_bytes, w.receive_bytes);
    most.granted_bytes = std::max(most.granted_bytes, w.granted_bytes);
  }
  const char* depth_wire = !depth ? "" : packed ? "opaque24" : "float32";
  const int cpus = std::max(1, support::topology_summary().pus);
  const bench::Floor fl = bench::floor_of(work, rates, cpus);
  const double of_floor = a.floor ? t.median / 1e3 / fl.floor_ms() : 0;
  const auto median = [&](const std::vector<Sample>& v, double Sample::*f) {
    return stats_of(v, f).median;
  };
  if (a.json) {
    bench::Json j = run;
    j.update(bench::Json{{"ranks", n},
                         {"op", compositor::operator_name(cfg.op)},
                         {"depth_wire", depth_wire},
                         {"exchange", barrier::exchange_name(p.exchange_kind())},
                         {"depth24_inexact", inexact},
                         {"setup_us", setup_us},
                         {"first_frame_us", first_frame_us},
                         {"first_connect_us_rank0", first_connect_us},
                         {"connected_peers_max", most.connected_peers},
                         {"connected_peers_mean", peers_mean},
                         {"queue_pairs_max", most.queue_pairs},
                         {"registered_bytes_max", most.registered_bytes},
                         {"receive_bytes_max", most.receive_bytes},
                         {"granted_bytes_max", most.granted_bytes},
                         {"layout", a.layout_name},
                         {"displays", a.displays},
                         {"width", cfg.vds_width},
                         {"height", cfg.vds_height},
                         {"tile", cfg.tile_width},
                         {"packet_bytes", cfg.packet_bytes},
                         {"slots", cfg.channel_slots},
                         {"frames", a.frames},
                         {"frame_us_min", t.min},
                         {"frame_us_median", t.median},
                         {"frame_us_p99", t.p99},
                         {"bounds_us_median", median(samples, &Sample::bounds_us)},
                         {"exchange_us_median", median(samples, &Sample::exchange_us)},
                         {"route_us_median", median(samples, &Sample::route_us)},
                         {"composite_us_median", median(samples, &Sample::composite_us)},
                         {"display_us_median", median(samples, &Sample::display_us)},
                         {"render_us", a.drive.render_us},
                         {"declared", a.drive.declare},
                         {"predicted", a.predict},
                         {"serial_us_median", median(samples, &Sample::serial_us)},
                         {"serial_us_p99", stats_of(samples, &Sample::serial_us).p99},
                         {"bytes_sent", sent},
                         {"bytes_received", received},
                         {"pixels_composited", composited},
                         {"intermediate", compositor::format_name(last.intermediate)},
                         {"error_bound_lsb", last.error_bound_lsb},
                         {"budget_lsb", cfg.error_budget_lsb},
                         {"empty_frame_us_median", e.median},
                         {"empty_exchange_us_median", median(empty, &Sample::exchange_us)},
                         {"empty_display_us_median", median(empty, &Sample::display_us)}});
    if (a.floor)
      j.update(bench::Json{{"copy_gbs", rates.copy_gbs},
                           {"kernel_mpx_per_s", rates.kernel_mpx},
                           {"kernel", rates.kernel},
                           {"floor_ms", fl.floor_ms()},
                           {"floor_busiest_rank", fl.busiest_rank},
                           {"floor_busiest_ms", fl.busiest_ms},
                           {"floor_shared_ms", fl.shared_ms},
                           {"x_of_floor", of_floor}});
    fmt::print("{}\n", j.dump());
    return;
  }
  fmt::print("tw-pipeline frame: {} ranks | {} | binding {} | {}\n", n,
             run["device"].get<std::string>(), run["binding"].get<std::string>(),
             run["host"].get<std::string>());
  fmt::print(
      "  layout {}, {}x{} VDS, {} {} images{} ({}{}), displays {}, tiles {}, packets of {} B, {} "
      "slots, {} exchange, {} frames\n",
      a.layout_name, cfg.vds_width, cfg.vds_height, n, compositor::format_name(cfg.format),
      depth ? " + float depth" : "", compositor::operator_name(cfg.op),
      packed ? ", packed on the wire as rgb8+z24" : "", a.displays, cfg.tile_width,
      cfg.packet_bytes, cfg.channel_slots, barrier::exchange_name(p.exchange_kind()), a.frames);
  fmt::print("  frame time (rank 0): min {:.1f} us, median {:.1f} us, p99 {:.1f} us\n", t.min,
             t.median, t.p99);
  if (a.drive.render_us > 0 || a.drive.declare)
    fmt::print(
        "  driven: {:.0f} us of render before each composite, {}; serial part (composite waiting "
        "for bounds, exchange, routes): median {:.1f} us, p99 {:.1f} us\n",
        a.drive.render_us, a.drive.declare ? "declared before the render" : "one call",
        median(samples, &Sample::serial_us), stats_of(samples, &Sample::serial_us).p99);
  fmt::print(
      "  median breakdown: bounds {:.1f}, exchange {:.1f}, route {:.1f}, composite {:.1f}, "
      "display barrier {:.1f} us\n",
      median(samples, &Sample::bounds_us), median(samples, &Sample::exchange_us),
      median(samples, &Sample::route_us), median(samples, &Sample::composite_us),
      median(samples, &Sample::display_us));
  fmt::print(
      "  moved per frame (all ranks): sent {:.2f} MB, received {:.2f} MB, composited {:.2f} Mpx; "
      "intermediate {} (error bound {:.4f} LSB)\n",
      sent / 1e6, received / 1e6, composited / 1e6, compositor::format_name(last.intermediate),
      last.error_bound_lsb);
  fmt::print(
      "  transport per rank (largest): {} connected peers (mean {:.1f}), {} queue pairs, {:.1f} "
      "MiB "
      "registered ({:.1f} MiB receive pool and words, {:.1f} MiB of it granted in the last "
      "frame); set-up {:.0f} us, first frame {:.0f} us in "
      "composite() (rank 0 connecting {:.0f} us{})\n",
      most.connected_peers, peers_mean, most.queue_pairs, most.registered_bytes / 1048576.0,
      most.receive_bytes / 1048576.0, most.granted_bytes / 1048576.0, setup_us, first_frame_us,
      first_connect_us, a.drive.declare ? ", during the render" : "");
  if (packed)
    fmt::print("  24-bit packing: {} pixels not carried exactly (all ranks, last frame)\n",
               inexact);
  if (a.floor)
    fmt::print(
        "  floor: copy {:.1f} GB/s, kernel {:.0f} Mpx/s ({}); busiest rank {} {:.2f} ms alone, "
        "all ranks on {} cores {:.2f} ms: floor {:.2f} ms, frame = {:.2f} x floor\n",
        rates.copy_gbs, rates.kernel_mpx, rates.kernel, fl.busiest_rank, fl.busiest_ms, cpus,
        fl.shared_ms, fl.floor_ms(), of_floor);
  fmt::print(
      "  empty frame (no pixels anywhere): median {:.1f} us (exchange {:.1f}, display barrier "
      "{:.1f} us)\n",
      e.median, median(empty, &Sample::exchange_us), median(empty, &Sample::display_us));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "tw-pipeline: frame time through the frame API, and per-stage latency (run under tw-run -n "
      "N)"};
  std::string mode = "frame", op_name = "under", layout = "full", displays = "1x1";
  int width = 1280, height = 1024, frames = 50, warmup = 5, tile = 256;
  std::size_t packet = 0;
  std::uint32_t slots = pipeline::PipelineConfig{}.channel_slots;
  std::vector<int> packets{1, 2, 4, 8, 16, 32, 64};
  bool json = false, no_floor = false, declare = false, predict = false;
  double render_us = 0;
  std::string budget = "default", depth_wire = "float32";
  app.add_option("--depth-wire", depth_wire,
                 "depth frames: float32 (RGBA8 + float depth on the wire) or opaque24 (RGB8 + "
                 "24-bit depth, 6 B a pixel)")
      ->check(CLI::IsMember({"float32", "opaque24"}))
      ->capture_default_str();
  app.add_option("--budget", budget,
                 "error budget in 8-bit LSB (mixed-precision intermediates), 'speed' for one "
                 "format throughout, or 'default' (PipelineConfig's)")
      ->capture_default_str()
      ->check(tw::support::cli::RealRangeOr(0, 1e6, {"speed", "default"}));
  app.add_option("--mode", mode, "frame (blend: the same) or latency")
      ->check(CLI::IsMember({"frame", "blend", "latency"}))
      ->capture_default_str();
  app.add_option("-W,--width", width, "VDS width (frame)")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 65536));
  app.add_option("-H,--height", height, "VDS height (frame)")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 65536));
  app.add_option("--op", op_name, "under, over or depth")
      ->check(CLI::IsMember({"under", "over", "depth"}))
      ->capture_default_str();
  app.add_option("--layout", layout, "full, wall or random (frame)")
      ->check(CLI::IsMember({"full", "wall", "random"}))
      ->capture_default_str();
  app.add_option("--displays", displays, "display grid CxR, display d on rank d % N (frame)")
      ->capture_default_str();
  app.add_flag("--no-floor", no_floor, "skip measuring this host's copy and kernel rates");
  app.add_option("--render-us", render_us,
                 "frame: CPU time of a stand-in render before each composite (us)")
      ->capture_default_str()
      ->check(tw::support::cli::RealRange(0, 1e7));
  app.add_flag("--predict", predict,
               "frame: every rank predicts every rank's placement; no exchange");
  app.add_flag("--declare", declare,
               "frame: declare each frame before its render (the exchange and routes run ahead)");
  app.add_option("--tile", tile, "tile size (square)")->capture_default_str();
  app.add_option("--packet", packet, "packet payload bytes (default TW_PACKET_BYTES or 65536)");
  app.add_option("--slots", slots, "channel slots per rank pair (a power of two)")
      ->capture_default_str();
  app.add_option("-p,--packets", packets, "latency: packets per tile to measure")->delimiter(',');
  app.add_option("-n,--frames", frames, "measured frames per configuration")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 10'000'000));
  app.add_option("--warmup", warmup, "frames run first and dropped")
      ->capture_default_str()
      ->check(tw::support::cli::Range(0, 10'000'000));
  app.add_flag("--json", json, "print the report as JSON");
  tw::support::cli::harden(app, "tw-pipeline");
  CLI11_PARSE(app, argc, argv);
  try {
    const verbs::BootstrapConfig bc = verbs::BootstrapConfig::from_environment();
    verbs::Bootstrap boot(bc);
    auto dev = verbs::Device::open("", verbs::DeviceOptions{bc.rank, bc.job_key});
    const int n = bc.size, me = bc.rank;
    const auto b = tw::core::knob_text("TW_BINDING");
    const std::string binding = b ? *b : support::current_binding();
    const Operator op = op_name == "over"    ? Operator::over
                        : op_name == "depth" ? Operator::depth
                                             : Operator::under;
    if (packet == 0) packet = pipeline::packet_bytes_from_env();
    // What every JSON report of this program starts with.
    const auto run_fields = [&](const char* which) {
      return bench::Json{{"program", "tw-pipeline"},
                         {"mode", which},
                         {"transport", verbs::transport_name(dev->transport())},
                         {"device", dev->describe()},
                         {"binding", binding},
                         {"host", bench::host_line()}};
    };
    if (mode != "latency") {
      int cols = 0, rows = 0;
      if (std::sscanf(displays.c_str(), "%dx%d", &cols, &rows) != 2 || cols < 1 || rows < 1)
        throw Error("tw-pipeline: --displays '" + displays + "' is not CxR (e.g. 2x2)");
      pipeline::PipelineConfig cfg;
      cfg.op = op;
      cfg.format = PixelFormat::rgba8;
      cfg.vds_width = width;
      cfg.vds_height = height;
      cfg.tile_width = std::min(tile, width);
      cfg.tile_height = std::min(tile, height);
      cfg.packet_bytes = packet;
      cfg.channel_slots = slots;
      cfg.displays = model::display_grid(cols, rows, width, height, n);
      if (depth_wire == "opaque24") cfg.depth_wire = pipeline::DepthWire::opaque24;
      if (budget == "speed")
        cfg.error_budget_lsb = pipeline::PipelineConfig::kSpeedFirst;
      else if (budget != "default")
        cfg.error_budget_lsb = std::stod(budget);
      FrameArgs a;
      a.layout = model::layout_kind(layout);
      a.layout_name = layout;
      a.displays = displays;
      a.frames = frames;
      a.warmup = warmup;
      a.json = json;
      a.floor = !no_floor;
      a.drive.render_us = render_us;
      a.drive.declare = declare;
      a.predict = predict;
      frame_mode(*dev, boot, cfg, a, run_fields("frame"));
    } else {
      if (n < 2) throw Error("tw-pipeline --mode latency needs at least 2 ranks");
      if (op == Operator::depth) throw Error("tw-pipeline --mode latency runs under or over");
      std::vector<double> ps, ls;
      const int tw_px = std::min(tile, 1024);
      const std::size_t row = static_cast<std::size_t>(tw_px) * 4;
      const int rows_per_packet = static_cast<int>(std::max<std::size_t>(1, packet / row));
      if (me == 0 && !json) {
        fmt::print("tw-pipeline latency: {} stages | {} | binding {} | {}\n", n, dev->describe(),
                   binding, bench::host_line());
        fmt::print(
            "  one tile {} px wide, rgba8, {} rows ({} B) per packet, chain rank 0 -> ... -> rank "
            "{} (display)\n",
            tw_px, rows_per_packet, row * static_cast<std::size_t>(rows_per_packet), n - 1);
        fmt::print("  {:>8} {:>12} {:>12} {:>12} {:>12}\n", "packets", "min[us]", "median[us]",
                   "p99[us]", "model[us]");
      }
      std::vector<bench::Stats> rows;
      for (int p : packets) {
        pipeline::PipelineConfig cfg;
        cfg.op = op;
        cfg.vds_width = tw_px;
        cfg.vds_height = rows_per_packet * p;
        cfg.tile_width = tw_px;
        cfg.tile_height = cfg.vds_height;
        cfg.packet_bytes = packet;
        cfg.channel_slots = slots;
        cfg.displays = {{n - 1, {0, 0, cfg.vds_width, cfg.vds_height}}};
        pipeline::Pipeline pl(*dev, boot, cfg);
        const auto pixels = model::scene_pixels(me, cfg.vds_width, cfg.vds_height, false).color;
        pipeline::SourceImage img;
        img.width = cfg.vds_width;
        img.height = cfg.vds_height;
        img.color = pixels.data();
        // under: larger layer first, so rank 0 heads the chain; over: the reverse.
        img.layer = op == Operator::under ? n - 1 - me : me;
        const auto samples = run_frames(pl, img, frames, warmup);
        // The display rank's engine time: from its route to the last packet.
        const bench::Stats s = stats_of(samples, &Sample::composite_us);
        const auto all = boot.allgather(std::as_bytes(std::span(&s, 1)));
        bench::Stats at_display;
        std::memcpy(&at_display, all[static_cast<std::size_t>(n - 1)].data(), sizeof(at_display));
        ps.push_back(p);
        ls.push_back(at_display.median);
        rows.push_back(at_display);
        boot.barrier();
      }
      // Least squares through the origin: l = dt * (p + N - 1).
      double sxy = 0, sxx = 0;
      for (std::size_t i = 0; i < ps.size(); ++i) {
        const double x = ps[i] + n - 1;
        sxy += x * ls[i];
        sxx += x * x;
      }
      const double dt = sxy / sxx;
      double worst = 0;
      for (std::size_t i = 0; i < ps.size(); ++i)
        worst = std::max(worst, std::abs(dt * (ps[i] + n - 1) - ls[i]) / ls[i]);
      if (me == 0) {
        if (json) {
          bench::Json j = run_fields("latency");
          j.update(bench::Json{{"stages", n},
                               {"packet_bytes", row * static_cast<std::size_t>(rows_per_packet)},
                               {"dt_us", dt},
                               {"model_worst_error", worst},
                               {"results", bench::Json::array()}});
          for (std::size_t i = 0; i < ps.size(); ++i)
            j["results"].push_back({{"packets", ps[i]},
                                    {"latency_us_min", rows[i].min},
                                    {"latency_us_median", rows[i].median},
                                    {"latency_us_p99", rows[i].p99},
                                    {"model_us", dt * (ps[i] + n - 1)}});
          fmt::print("{}\n", j.dump());
        } else {
          for (std::size_t i = 0; i < ps.size(); ++i)
            fmt::print("  {:>8} {:>12.1f} {:>12.1f} {:>12.1f} {:>12.1f}\n", ps[i], rows[i].min,
                       rows[i].median, rows[i].p99, dt * (ps[i] + n - 1));
          fmt::print(
              "  fit l = (p + N - 1) * dt: dt = {:.2f} us per packet-stage, worst model error "
              "{:.1f}%\n",
              dt, 100 * worst);
        }
      }
    }
    boot.barrier();
  } catch (const std::exception& e) {
    fmt::print(stderr, "tw-pipeline: {}\n", e.what());
    return 1;
  }
  return 0;
}
