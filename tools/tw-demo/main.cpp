// tw-demo: the end-to-end compositing demo (the README's main job). N ranks
// (under tw-run) each ray-cast one brick of a synthetic volume, declare
// (x, y, height) from the view order, composite through the pipeline, and
// the display rank(s) write each frame as PNG.
//
//   tw-run -n 4 tw-demo --frames 8 --displays 2x2 --mode iso
//   tw-run -n 4 tw-demo --size 512x512 --serve 127.0.0.1:8080 --frames 0
//
// With --serve, rank 0 runs the image relay (tilewire::relay): the printed
// address shows the frames live in a browser, and dragging there steers the
// camera: rank 0 reads the view before each frame and every rank renders it.
#include <fmt/core.h>
#include <sys/stat.h>
#include <CLI/CLI.hpp>
#include <csignal>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <numeric>
#include <string>
#include <vector>

#include "cli.hpp"
#include "live_view.hpp"
#include "tilewire/compositor/precision.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/model/layout_file.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"
#include "volume_scene.hpp"

namespace {

using tw::compositor::Operator;
using tw::compositor::PixelFormat;

void quantize(const std::vector<float>& rgba, PixelFormat f, std::vector<std::byte>& out) {
  const std::size_t n = rgba.size();
  out.resize(n * tw::compositor::bytes_per_pixel(f) / 4);
  switch (f) {
    case PixelFormat::rgba8:
      for (std::size_t i = 0; i < n; ++i)
        out[i] = static_cast<std::byte>(std::lround(std::clamp(rgba[i], 0.0F, 1.0F) * 255.0F));
      break;
    case PixelFormat::rgba16:
      for (std::size_t i = 0; i < n; ++i) {
        const auto v =
            static_cast<std::uint16_t>(std::lround(std::clamp(rgba[i], 0.0F, 1.0F) * 65535.0F));
        std::memcpy(out.data() + 2 * i, &v, 2);
      }
      break;
    case PixelFormat::rgba32f:
      std::memcpy(out.data(), rgba.data(), n * sizeof(float));
      break;
    case PixelFormat::rgb8_z24:  // a wire format, never an image's (--format does not offer it)
      break;
  }
}

void make_dirs(const std::string& path) {
  for (std::size_t at = path.find('/', 1);; at = path.find('/', at + 1)) {
    const std::string part = path.substr(0, at);
    if (::mkdir(part.c_str(), 0755) != 0 && errno != EEXIST)
      throw tw::Error("tw-demo: cannot create " + part + ": " + std::strerror(errno));
    if (at == std::string::npos) break;
  }
}

double ms(std::int64_t ns) {
  return static_cast<double>(ns) / 1e6;
}

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) {
  g_stop = 1;
}

// What rank 0 decides for every rank before each frame.
struct FrameView {
  double azimuth = 0, elevation = 0;
  std::int32_t stop = 0;
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

// Only building the option table can throw outside main's try (std::bad_alloc),
// and terminating is then the right end.
// NOLINTNEXTLINE(bugprone-exception-escape)
int main(int argc, char** argv) {
  CLI::App app{"tw-demo: ray-cast a synthetic volume on N ranks and composite it through tilewire"};
  std::string layout_out;
  std::string size = "1024x768", mode_name = "volume", walls = "1x1", out = "tw-demo-out",
              format_name = "auto";
  int frames = 1, tile = 256, voxels = 128, timeout_s = 60;
  bool predict = false;
  std::string serve, codec_name = "jpeg";
  std::vector<std::string> relay_to;
  int quality = 80;
  int keep = 100;
  double budget_mbps = 0;
  double budget = 2.0, azimuth = 30, elevation = 20;
  app.add_option("--size", size, "VDS size WxH")->capture_default_str();
  app.add_option("--frames", frames,
                 "frames; the camera orbits once over them (0 with --serve: until interrupted)")
      ->capture_default_str()
      ->check(tw::support::cli::Range(0, 1'000'000'000));
  app.add_option("--mode", mode_name, "volume (translucent, under) or iso (opaque surface, depth)")
      ->check(CLI::IsMember({"volume", "iso"}))
      ->capture_default_str();
  app.add_option("--displays", walls, "tile wall CxR: display d on rank d")->capture_default_str();
  app.add_option("--out", out, "directory for the PNG frames")->capture_default_str();
  app.add_option("--tile", tile, "tile size in pixels (square)")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 65536));
  app.add_option("--voxels", voxels, "volume resolution per side")
      ->capture_default_str()
      ->check(tw::support::cli::Range(8, 1024));
  app.add_option("--budget", budget, "error budget in 8-bit LSB for the automatic pixel format")
      ->capture_default_str()
      ->check(tw::support::cli::RealRange(0, 1e6));
  app.add_option("--format", format_name, "auto, rgba8, rgba16 or rgba32f")
      ->check(CLI::IsMember({"auto", "rgba8", "rgba16", "rgba32f"}))
      ->capture_default_str();
  app.add_option("--azimuth", azimuth, "camera azimuth of the first frame, degrees")
      ->capture_default_str();
  app.add_option("--elevation", elevation, "camera elevation, degrees")->capture_default_str();
  app.add_option("--layout-out", layout_out,
                 "write the first frame's layout (the exchanged placements) as JSON, for "
                 "tw-model --layout");
  app.add_option("--timeout", timeout_s, "deadline of each frame, seconds")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 86400));
  app.add_flag("--predict", predict,
               "every rank predicts every brick's footprint and layer from the camera: frames "
               "without an exchange");
  app.add_option("--serve", serve,
                 "run the image relay on rank 0 at ADDRESS:PORT (port 0: any) and steer from the "
                 "browser; --frames 0 then runs until interrupted")
      ->expected(0, 1)
      ->default_str("127.0.0.1:8080");
  app.add_option("--relay-to", relay_to,
                 "with --serve, every display also pushes its frames to this relay "
                 "(ws://host:port/feed?token=T, e.g. a tw-relay at another site)");
  app.add_option("--codec", codec_name, "relay codec: jpeg or png")
      ->check(CLI::IsMember({"jpeg", "png"}))
      ->capture_default_str();
  app.add_option("--relay-budget", budget_mbps,
                 "relay byte rate per display in MB/s: the JPEG quality follows it (0: fixed)")
      ->capture_default_str()
      ->check(tw::support::cli::RealRange(0, 1e6));
  app.add_option("--quality", quality, "relay JPEG quality")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 100));
  tw::support::cli::harden(app, "tw-demo");
  app.add_option("--keep", keep,
                 "a live session (--serve --frames 0 --out DIR): PNGs of only the last this many "
                 "frames are kept")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 1'000'000));
  CLI11_PARSE(app, argc, argv);
  const bool serving = app.count("--serve") > 0;
  if (serving && serve.empty()) serve = "127.0.0.1:8080";
  if (frames == 0 && !serving) {
    std::fprintf(stderr, "tw-demo: --frames 0 (until interrupted) needs --serve\n");
    return 2;
  }
  const bool write_pngs = !serving || app.count("--out") > 0;

  try {
    // Plain ints, not structured bindings: the predictor below captures
    // them, which clang 14 (the sanitizer build) does not allow.
    const tw::support::cli::Pair vds =
        tw::support::cli::parse_pair("tw-demo", "--size", size, 65536);
    const tw::support::cli::Pair wall =
        tw::support::cli::parse_pair("tw-demo", "--displays", walls, 256);
    const int vw = vds.a, vh = vds.b, wc = wall.a, wr = wall.b;
    // Each rank holds its brick's image (float RGBA and depth, then the
    // wire format's copy) and the pipeline's buffers, up to the whole VDS;
    // ranks share the host's memory.
    const double per_rank = static_cast<double>(vw) * vh * (16 + 4 + 16 + 16);
    const tw::verbs::BootstrapConfig bc = tw::verbs::BootstrapConfig::from_environment();
    const int n = bc.size, me = bc.rank;
    const auto local = tw::core::knob_count_or("TW_LOCAL_SIZE", 1);
    tw::support::cli::require_memory(
        "tw-demo", "--size " + size + " on " + std::to_string(local) + " rank(s) of this host",
        per_rank * static_cast<double>(local));
    if (wc * wr > n)
      throw tw::Error("tw-demo: a " + walls + " wall needs " + std::to_string(wc * wr) +
                      " ranks (display d runs on rank d); run with tw-run -n " +
                      std::to_string(wc * wr));
    tw::verbs::Bootstrap boot(bc);
    auto device = tw::verbs::Device::open("", tw::verbs::DeviceOptions{me, bc.job_key});

    const tw::support::Mode mode =
        mode_name == "iso" ? tw::support::Mode::iso : tw::support::Mode::volume;
    tw::pipeline::PipelineConfig cfg;
    cfg.op = mode == tw::support::Mode::iso ? Operator::depth : Operator::under;
    const tw::compositor::FormatChoice choice = tw::compositor::cheapest_format(cfg.op, n, budget);
    cfg.format = format_name == "rgba8"     ? PixelFormat::rgba8
                 : format_name == "rgba16"  ? PixelFormat::rgba16
                 : format_name == "rgba32f" ? PixelFormat::rgba32f
                                            : choice.format;
    cfg.vds_width = vw;
    cfg.vds_height = vh;
    cfg.tile_width = std::min(tile, vw);
    cfg.tile_height = std::min(tile, vh);
    for (int r = 0; r < wr; ++r)
      for (int c = 0; c < wc; ++c) {
        const int x0 = vw * c / wc, x1 = vw * (c + 1) / wc, y0 = vh * r / wr,
                  y1 = vh * (r + 1) / wr;
        cfg.displays.push_back({r * wc + c, {x0, y0, x1 - x0, y1 - y0}});
      }
    // The frame's view, the same on every rank (rank 0 decides it below).
    FrameView view{azimuth, elevation, 0};
    if (predict) {
      // Set before each composite(): the predictor sees this frame's view.
      cfg.predictor = [n, &view, vw, vh](std::uint32_t,
                                         std::span<tw::pipeline::Declaration> every) {
        const tw::support::Camera cam =
            tw::support::Camera::orbit(view.azimuth, view.elevation, vw, vh);
        const std::vector<int> layers = tw::support::view_layers(n, cam);
        for (int r = 0; r < n; ++r) {
          const tw::support::Footprint fp = tw::support::footprint(r, n, cam);
          every[static_cast<std::size_t>(r)] = {{fp.x, fp.y, fp.w, fp.h},
                                                layers[static_cast<std::size_t>(r)]};
        }
      };
    }
    tw::pipeline::Pipeline pipeline(*device, boot, cfg);
    tw::pipeline::PngSink sink(
        out + (wc * wr > 1 ? "/frame-{frame}-d{display}.png" : "/frame-{frame}.png"));
    const bool shows = me < wc * wr;
    if (shows && write_pngs) {
      make_dirs(out);
      pipeline.add_sink(sink);
    }
    // The live view: a relay on rank 0, a sink on every display rank (rank
    // 0's publishes in process, the others feed rank 0's relay).
    std::unique_ptr<tw::demo::LiveView> live;
    if (serving) {
      live = std::make_unique<tw::demo::LiveView>(
          tw::demo::LiveViewOptions{serve, relay_to, codec_name, quality, budget_mbps}, boot,
          pipeline, cfg, shows);
      std::signal(SIGINT, on_signal);
      std::signal(SIGTERM, on_signal);
    }
    if (me == 0) {
      fmt::print(
          "tw-demo: {} ranks on {}, VDS {}x{}, tiles {}x{}, packets of {} B, {} display(s) {}\n", n,
          device->describe(), vw, vh, cfg.tile_width, cfg.tile_height, pipeline.packet_bytes(),
          wc * wr, walls);
      fmt::print(
          "tw-demo: mode {} ({}), pixel format {} ({} B/px; worst-case error {:.3g} LSB for {} "
          "layers, budget {} LSB{})\n",
          mode_name, tw::compositor::operator_name(cfg.op), tw::compositor::format_name(cfg.format),
          tw::compositor::bytes_per_pixel(cfg.format),
          tw::compositor::error_bound_lsb(cfg.op, cfg.format, n), n, budget,
          format_name == "auto" ? ", chosen automatically" : ", forced by --format");
    }

    const tw::support::Brick brick = tw::support::make_brick(me, n, voxels);
    std::vector<float> rgba, depth;
    std::vector<std::byte> pixels;
    std::vector<double> totals, composites, renders;
    std::uint64_t steered = 0;
    std::deque<std::string> written;  // --frames 0: the PNGs kept
    for (int f = 0; frames == 0 || f < frames; ++f) {
      // Rank 0's view for this frame: the orbit, or where a viewer dragged it.
      FrameView ours{azimuth + (frames > 0 ? 360.0 * f / frames : 3.0 * f), elevation,
                     g_stop != 0 ? 1 : 0};
      if (live) {
        const tw::demo::Steering v = live->steering();
        if (v.seq > 0) {
          steered = v.seq;
          ours.azimuth = v.azimuth, ours.elevation = v.elevation;
        }
      }
      if (serving) {
        const auto views = boot.allgather(std::as_bytes(std::span(&ours, 1)));
        std::memcpy(&view, views[0].data(), sizeof(view));
        for (const auto& b : views) {
          FrameView o;
          std::memcpy(&o, b.data(), sizeof(o));
          view.stop |= o.stop;
        }
        if (view.stop != 0) break;
      } else {
        view = ours;
      }
      const double az = view.azimuth;
      const tw::support::Camera cam = tw::support::Camera::orbit(az, view.elevation, vw, vh);
      const std::int64_t r0 = tw::now_ns();
      const tw::support::Footprint fp = tw::support::footprint(brick, cam);
      tw::support::render(brick, cam, fp, mode, voxels, rgba, depth);
      quantize(rgba, cfg.format, pixels);
      const int layer = tw::support::view_layers(n, cam)[static_cast<std::size_t>(me)];
      const std::int64_t r1 = tw::now_ns();

      tw::pipeline::SourceImage img;
      img.format = cfg.format;
      img.width = fp.w;
      img.height = fp.h;
      img.color = pixels.data();
      img.depth = mode == tw::support::Mode::iso ? depth.data() : nullptr;
      img.x = fp.x;
      img.y = fp.y;
      img.layer = layer;
      if (live) live->annotate(ms(r1 - r0), view.azimuth, view.elevation);
      pipeline.composite(img, tw::Deadline::after(std::chrono::seconds(timeout_s)));
      if (f == 0 && me == 0 && !layout_out.empty()) {
        tw::model::write_layout(layout_out, pipeline.layout());
        fmt::print("tw-demo: wrote the first frame's layout to {}\n", layout_out);
      }

      // Whole-job view of the frame for the progress line.
      const tw::pipeline::FrameStats& st = pipeline.stats();
      struct Row {
        double render, composite, total;
        std::uint64_t bytes;
      } mine{ms(r1 - r0), ms(st.composite_ns), ms(st.total_ns), st.bytes_sent};
      const auto rows = boot.allgather(std::as_bytes(std::span(&mine, 1)));
      if (me == 0) {
        // The last rank to finish rendering waits least in the exchange: its
        // frame time is the compositing latency (render imbalance excluded).
        double rmax = 0, cmax = 0, tmax = 1e300;
        std::uint64_t bytes = 0;
        for (const auto& b : rows) {
          Row r;
          std::memcpy(&r, b.data(), sizeof(r));
          rmax = std::max(rmax, r.render), cmax = std::max(cmax, r.composite),
          tmax = std::min(tmax, r.total);
          bytes += r.bytes;
        }
        totals.push_back(tmax), composites.push_back(cmax), renders.push_back(rmax);
        fmt::print(
            "frame {}/{} azimuth {:.0f}: render {:.1f} ms | bounds {:.3f} exchange {:.3f} route "
            "{:.3f} "
            "composite {:.3f} display {:.3f} ms (rank 0) | slowest composite {:.3f}, latency "
            "{:.3f} ms | {:.2f} MB moved, {}\n",
            f + 1, frames > 0 ? std::to_string(frames) : std::string("-"), az, rmax,
            ms(st.bounds_ns), ms(st.exchange_ns), ms(st.route_ns), ms(st.composite_ns),
            ms(st.display_ns), cmax, tmax, static_cast<double>(bytes) / 1e6,
            tw::compositor::format_name(cfg.format));
      }
      if (shows && write_pngs) {
        fmt::print("tw-demo: rank {} wrote {}\n", me, sink.last_path());
        // A session until interrupted keeps a ring of the last frames, not
        // a disk's worth.
        if (frames == 0) {
          written.push_back(sink.last_path());
          if (written.size() > static_cast<std::size_t>(keep)) {
            std::remove(written.front().c_str());
            written.pop_front();
          }
        }
      }
      std::fflush(stdout);
    }
    const bool relays_reached = !live || live->finish(steered);
    if (me == 0)
      fmt::print(
          "tw-demo: {} frames, medians: render {:.1f} ms, slowest composite {:.3f} ms, compositing "
          "latency {:.3f} ms\n",
          totals.size(), median(renders), median(composites), median(totals));
    boot.barrier();
    if (!relays_reached) return 1;
  } catch (const std::exception& e) {
    // Errors of the argument checks name the program already.
    const std::string_view m = e.what();
    std::fprintf(stderr, "%s%s\n", m.starts_with("tw-demo: ") ? "" : "tw-demo: ", e.what());
    return 1;
  }
  return 0;
}
