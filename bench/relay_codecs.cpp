// relay_codecs: speed against error on the relay's wire. Renders the demo's
// volume (tw-demo's ray caster, one brick, both modes) at the given sizes,
// then for every codec and quality the relay offers: bytes per frame, what
// that is at 5 and 30 frames per second, encode time (min / median / p99
// over the iterations, on one core) and PSNR against the uncompressed RGB8
// frame the viewer would otherwise get. The relay's choice: tw-demo --codec
// and --quality (or --relay-budget, which adapts the quality to a byte rate).
//   build/default/bench/relay_codecs [--sizes 512x512,1920x1080] [--iterations 50] [--json]
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "cli.hpp"
#include "common/report.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/relay/codec.hpp"
#include "volume_scene.hpp"

namespace {

using tw::relay::Codec;

tw::pipeline::Framebuffer render_frame(int w, int h, tw::support::Mode mode) {
  const tw::support::Brick brick = tw::support::make_brick(0, 1, 128);
  const tw::support::Camera cam = tw::support::Camera::orbit(30, 20, w, h);
  const tw::support::Footprint fp = tw::support::footprint(brick, cam);
  std::vector<float> rgba, depth;
  tw::support::render(brick, cam, fp, mode, 128, rgba, depth);
  tw::pipeline::Framebuffer fb;
  fb.reset(tw::compositor::PixelFormat::rgba8, {0, 0, w, h}, 0, false);
  for (int y = 0; y < fp.h; ++y)
    for (int x = 0; x < fp.w; ++x)
      for (int k = 0; k < 4; ++k) {
        const float v = rgba[4 * (static_cast<std::size_t>(y) * fp.w + x) + k];
        fb.color[4 * (static_cast<std::size_t>(fp.y + y) * w + fp.x + x) + k] =
            static_cast<std::byte>(std::lround(std::clamp(v, 0.0F, 1.0F) * 255));
      }
  return fb;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"relay_codecs: bytes, encode time and PSNR per relay codec and quality"};
  std::vector<std::string> sizes{"512x512", "1920x1080"};
  int iterations = 50;
  bool json = false;
  app.add_option("--sizes", sizes, "frame sizes WxH")->delimiter(',')->capture_default_str();
  app.add_option("--iterations", iterations, "encodes per codec and quality")
      ->capture_default_str()
      ->check(tw::support::cli::Range(3, 100000));
  app.add_flag("--json", json, "JSON instead of a table");
  tw::support::cli::harden(app, "relay_codecs");
  CLI11_PARSE(app, argc, argv);

  struct Setting {
    Codec codec;
    int quality;
  };
  const std::vector<Setting> settings = {{Codec::png, 0},   {Codec::jpeg, 95}, {Codec::jpeg, 90},
                                         {Codec::jpeg, 80}, {Codec::jpeg, 60}, {Codec::jpeg, 40},
                                         {Codec::jpeg, 20}};
  tw::bench::Json doc;
  doc["program"] = "relay_codecs";
  doc["host"] = tw::bench::host_line();
  doc["iterations"] = iterations;
  doc["results"] = tw::bench::Json::array();
  if (!json) {
    fmt::print("relay_codecs: {}\n", tw::bench::host_line());
    fmt::print(
        "relay_codecs: the demo's volume (128^3, azimuth 30, elevation 20), {} encodes each, "
        "one thread, unbound\n",
        iterations);
    fmt::print("{:>10} {:>7} {:>9} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n", "size", "mode",
               "codec", "KiB/frame", "MB/s@5", "MB/s@30", "enc min", "enc med", "enc p99",
               "PSNR dB");
  }
  try {
    tw::relay::Encoder enc;
    for (const std::string& size : sizes) {
      int w = 0, h = 0;
      if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w <= 0 || h <= 0) {
        std::fprintf(stderr, "relay_codecs: --sizes %s: expected WxH\n", size.c_str());
        return 2;
      }
      for (const tw::support::Mode mode : {tw::support::Mode::volume, tw::support::Mode::iso}) {
        const tw::pipeline::Framebuffer fb = render_frame(w, h, mode);
        std::vector<std::uint8_t> rgb, out, back;
        tw::relay::to_rgb8(fb, rgb);
        for (const Setting& s : settings) {
          std::vector<double> ms;
          for (int i = 0; i < iterations; ++i) {
            const std::int64_t t0 = tw::now_ns();
            enc.encode(rgb.data(), w, h, {s.codec, s.quality}, out);
            ms.push_back(static_cast<double>(tw::now_ns() - t0) / 1e6);
          }
          const tw::bench::Stats st = tw::bench::summarize(ms, 1);
          enc.decode(out, s.codec, w, h, back);
          const double db = tw::relay::psnr(rgb, back);
          const std::string name =
              s.codec == Codec::png ? "png" : fmt::format("jpeg q{}", s.quality);
          const char* mode_name = mode == tw::support::Mode::volume ? "volume" : "iso";
          const double kib = static_cast<double>(out.size()) / 1024;
          if (json) {
            tw::bench::Json r;
            r["width"] = w, r["height"] = h, r["mode"] = mode_name, r["codec"] = name;
            r["bytes_per_frame"] = out.size();
            r["encode_ms_min"] = st.min, r["encode_ms_median"] = st.median,
            r["encode_ms_p99"] = st.p99;
            r["psnr_db"] = std::isinf(db) ? -1.0 : db;  // -1: exact
            r["exact"] = std::isinf(db);
            doc["results"].push_back(r);
          } else {
            fmt::print(
                "{:>10} {:>7} {:>9} {:>10.1f} {:>9.2f} {:>9.2f} {:>9.3f} {:>9.3f} {:>9.3f} {:>9}\n",
                size, mode_name, name, kib, static_cast<double>(out.size()) * 5 / 1e6,
                static_cast<double>(out.size()) * 30 / 1e6, st.min, st.median, st.p99,
                std::isinf(db) ? std::string("exact") : fmt::format("{:.2f}", db));
          }
        }
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "relay_codecs: %s\n", e.what());
    return 1;
  }
  if (json) fmt::print("{}\n", doc.dump(2));
  return 0;
}
