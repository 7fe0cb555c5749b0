// tw-pipeline: the pipeline's frame time and per-stage latency, under
// tw-run -n N.
//   blend:   N full-overlap WxH translucent images, ordered blend into one
//            display on rank 0; frame time (exchange to display barrier)
//            min/median/p99, and the median breakdown.
//   latency: one tile, N stages in a chain, p packets; the display rank's
//            frame latency for each p, fitted to l = (p + N - 1) * dt.
//   tw-run -n 2 bench/tw-pipeline --mode blend -W 1280 -H 1024 [--json]
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdlib>
#include <random>
#include <vector>

#include "report.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "topology.hpp"

namespace {

using namespace tw;
using compositor::Operator;
using compositor::PixelFormat;

std::vector<std::uint8_t> translucent_rgba8(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<std::uint8_t> v(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
  for (std::size_t i = 0; i < v.size(); i += 4) {
    const unsigned a = 1 + rng() % 254;  // never opaque: no pixel is skipped
    for (int c = 0; c < 3; ++c)
      v[i + static_cast<std::size_t>(c)] = static_cast<std::uint8_t>(rng() % (a + 1));
    v[i + 3] = static_cast<std::uint8_t>(a);
  }
  return v;
}

struct Sample {
  double total_us, exchange_us, route_us, composite_us, display_us;
};

// Runs `frames` frames (after `warmup`) and returns this rank's samples.
std::vector<Sample> run_frames(pipeline::Pipeline& p, const pipeline::SourceImage& img, int frames,
                               int warmup) {
  std::vector<Sample> out;
  for (int f = 0; f < frames + warmup; ++f) {
    p.composite(img, Deadline::after(std::chrono::seconds(60)));
    const pipeline::FrameStats& s = p.stats();
    if (f >= warmup)
      out.push_back({s.total_ns / 1e3, s.exchange_ns / 1e3, s.route_ns / 1e3, s.composite_ns / 1e3,
                     s.display_ns / 1e3});
  }
  return out;
}

bench::Stats stats_of(const std::vector<Sample>& v, double Sample::*field) {
  std::vector<double> x;
  for (const Sample& s : v)
    x.push_back(s.*field);
  return bench::summarize(x);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tw-pipeline: pipeline frame time and per-stage latency (run under tw-run -n N)"};
  std::string mode = "blend", op_name = "under";
  int width = 1280, height = 1024, frames = 50, warmup = 5, tile = 256;
  std::size_t packet = 0;
  std::uint32_t slots = pipeline::PipelineConfig{}.channel_slots;
  std::vector<int> packets{1, 2, 4, 8, 16, 32, 64};
  bool json = false;
  std::string budget = "default";
  app.add_option("--budget", budget,
                 "error budget in 8-bit LSB (mixed-precision intermediates), 'speed' for one "
                 "format throughout, or 'default' (PipelineConfig's)")
      ->capture_default_str();
  app.add_option("--mode", mode, "blend or latency")
      ->check(CLI::IsMember({"blend", "latency"}))
      ->capture_default_str();
  app.add_option("-W,--width", width, "image width (blend)")->capture_default_str();
  app.add_option("-H,--height", height, "image height (blend)")->capture_default_str();
  app.add_option("--op", op_name, "under or over")
      ->check(CLI::IsMember({"under", "over"}))
      ->capture_default_str();
  app.add_option("--tile", tile, "tile size (square)")->capture_default_str();
  app.add_option("--packet", packet, "packet payload bytes (default TW_PACKET_BYTES or 65536)");
  app.add_option("--slots", slots, "channel slots per rank pair (a power of two)")
      ->capture_default_str();
  app.add_option("-p,--packets", packets, "latency: packets per tile to measure")->delimiter(',');
  app.add_option("-n,--frames", frames, "measured frames per configuration")->capture_default_str();
  app.add_option("--warmup", warmup, "frames run first and dropped")->capture_default_str();
  app.add_flag("--json", json, "print the report as JSON");
  CLI11_PARSE(app, argc, argv);
  try {
    const verbs::BootstrapConfig bc = verbs::BootstrapConfig::from_environment();
    verbs::Bootstrap boot(bc);
    auto dev = verbs::Device::open("", verbs::DeviceOptions{bc.rank, bc.job_key});
    const int n = bc.size, me = bc.rank;
    const auto b = tw::core::knob_text("TW_BINDING");
    const std::string binding = b ? *b : tools::current_binding();
    const Operator op = op_name == "over" ? Operator::over : Operator::under;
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
    if (mode == "blend") {
      pipeline::PipelineConfig cfg;
      cfg.op = op;
      cfg.format = PixelFormat::rgba8;
      cfg.vds_width = width;
      cfg.vds_height = height;
      cfg.tile_width = std::min(tile, width);
      cfg.tile_height = std::min(tile, height);
      cfg.packet_bytes = packet;
      cfg.channel_slots = slots;
      if (budget == "speed")
        cfg.error_budget_lsb = pipeline::PipelineConfig::kSpeedFirst;
      else if (budget != "default")
        cfg.error_budget_lsb = std::stod(budget);
      pipeline::Pipeline p(*dev, boot, cfg);
      const auto pixels = translucent_rgba8(width, height, static_cast<unsigned>(me) + 1);
      pipeline::SourceImage img;
      img.width = width;
      img.height = height;
      img.color = pixels.data();
      img.layer = me;
      const auto samples = run_frames(p, img, frames, warmup);
      if (me == 0) {
        const bench::Stats t = stats_of(samples, &Sample::total_us);
        const double mb = static_cast<double>(width) * height * 4 / 1e6;
        if (json) {
          bench::Json j = run_fields("blend");
          j.update(
              bench::Json{{"ranks", n},
                          {"op", op_name},
                          {"width", width},
                          {"height", height},
                          {"tile", cfg.tile_width},
                          {"packet_bytes", packet},
                          {"slots", slots},
                          {"frames", frames},
                          {"frame_us_min", t.min},
                          {"frame_us_median", t.median},
                          {"frame_us_p99", t.p99},
                          {"exchange_us_median", stats_of(samples, &Sample::exchange_us).median},
                          {"route_us_median", stats_of(samples, &Sample::route_us).median},
                          {"composite_us_median", stats_of(samples, &Sample::composite_us).median},
                          {"display_us_median", stats_of(samples, &Sample::display_us).median},
                          {"intermediate", compositor::format_name(p.stats().intermediate)},
                          {"error_bound_lsb", p.stats().error_bound_lsb}});
          fmt::print("{}\n", j.dump());
        } else {
          fmt::print("tw-pipeline blend: {} ranks | {} | binding {} | {}\n", n, dev->describe(),
                     binding, bench::host_line());
          fmt::print(
              "  {} full-overlap {}x{} rgba8 images ({:.2f} MB each), {}, tiles {}, packets of {} "
              "B, {} slots, {} frames\n",
              n, width, height, mb, op_name, cfg.tile_width, packet, slots, frames);
          fmt::print(
              "  frame time (display rank 0): min {:.1f} us, median {:.1f} us, p99 {:.1f} us\n",
              t.min, t.median, t.p99);
          fmt::print(
              "  median breakdown: exchange {:.1f}, route {:.1f}, composite {:.1f}, display "
              "barrier {:.1f} us\n",
              stats_of(samples, &Sample::exchange_us).median,
              stats_of(samples, &Sample::route_us).median,
              stats_of(samples, &Sample::composite_us).median,
              stats_of(samples, &Sample::display_us).median);
          const pipeline::FrameStats& last = p.stats();
          fmt::print(
              "  intermediate {} (error bound {:.4f} LSB), rank 0 sent {} pixel bytes a frame\n",
              compositor::format_name(last.intermediate), last.error_bound_lsb,
              last.bytes_sent_by_format[0] + last.bytes_sent_by_format[1] +
                  last.bytes_sent_by_format[2]);
        }
      }
    } else {
      if (n < 2) throw Error("tw-pipeline --mode latency needs at least 2 ranks");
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
        const auto pixels =
            translucent_rgba8(cfg.vds_width, cfg.vds_height, static_cast<unsigned>(me) + 1);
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
