// tw-accuracy: speed against error for every pixel format and operator.
// Per (format, operator): throughput of the kernel on an out-of-cache
// 1280x1024 frame (Mpixel/s and GB/s of the bytes it must move), bytes per
// pixel on the wire, and max / mean error in 8-bit LSB against the float64
// reference on random layers and on each hard case; --json for the same
// fields, --plot FILE.png for speed against error. --frame: the same for
// whole frames through the frame API (frame_accuracy.hpp).
//   build/default/bench/tw-accuracy [--json] [--plot accuracy.png]
//   build/default/bench/tw-accuracy --frame [--markdown] [--plot frame.png]
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include "canvas.hpp"
#include "cli.hpp"
#include "frame_accuracy.hpp"
#include "tilewire/compositor/kernels.hpp"
#include "tilewire/compositor/reference.hpp"

namespace {

using namespace tw::compositor;

// A layer stack generator: premultiplied colours from doubles, quantized to
// the format (so the reference sees exactly the values the kernel sees).
struct Case {
  std::string name;
  int layers;
  // Fills layer k's pixel i as premultiplied doubles (c[3] is alpha).
  void (*pixel)(std::mt19937& rng, int k, std::size_t i, double c[4]);
  bool opaque_background = false;  // start from an opaque coloured background
};

void random_pixel(std::mt19937& rng, int, std::size_t, double c[4]) {
  const double a = (rng() % 1001) / 1000.0;
  for (int j = 0; j < 3; ++j)
    c[j] = a * (rng() % 1001) / 1000.0;
  c[3] = a;
}
void faint_pixel(std::mt19937& rng, int, std::size_t, double c[4]) {  // alpha 1..3 / 255
  const double a = (1 + rng() % 3) / 255.0;
  for (int j = 0; j < 3; ++j)
    c[j] = a * (rng() % 1001) / 1000.0;
  c[3] = a;
}
void edge_alpha_pixel(std::mt19937& rng, int, std::size_t i,
                      double c[4]) {  // 0 with colour, 254, 255
  const double alphas[] = {0.0, 254.0 / 255.0, 1.0};
  const double a = alphas[i % 3];
  for (int j = 0; j < 3; ++j)
    c[j] = (a == 0 ? 0.2 : a) * (rng() % 1001) / 1000.0;
  c[3] = a;
}
void denormal_pixel(std::mt19937& rng, int, std::size_t, double c[4]) {  // float32 denormals
  const double tiny = std::numeric_limits<float>::denorm_min() * (1 + rng() % 1000);
  for (int j = 0; j < 3; ++j)
    c[j] = tiny;
  c[3] = tiny * 2;
}

double quantize(double v, PixelFormat f) {
  if (f == PixelFormat::rgba8) return std::round(v * 255.0) / 255.0;
  if (f == PixelFormat::rgba16) return std::round(v * 65535.0) / 65535.0;
  return static_cast<double>(static_cast<float>(v));
}
void store(PixelFormat f, std::byte* out, const double c[4]) {
  for (int j = 0; j < 4; ++j) {
    const double v = std::clamp(c[j], 0.0, 1.0);
    if (f == PixelFormat::rgba8) {
      out[j] = static_cast<std::byte>(std::lround(v * 255.0));
    } else if (f == PixelFormat::rgba16) {
      const auto q = static_cast<std::uint16_t>(std::lround(v * 65535.0));
      std::memcpy(out + 2 * j, &q, 2);
    } else {
      const auto q = static_cast<float>(c[j]);
      std::memcpy(out + 4 * j, &q, 4);
    }
  }
}

// Sequential composite of the case's layers in the format and in float64.
ErrorStats run_case(const Case& cs, Operator op, PixelFormat f, std::size_t pixels) {
  std::mt19937 rng(2024);
  const std::size_t bpp = bytes_per_pixel(f);
  std::vector<std::byte> acc(pixels * bpp), layer(pixels * bpp);
  std::vector<float> acc_z(pixels, INFINITY), layer_z(pixels);
  std::vector<double> ref(4 * pixels, 0.0), ref_z(pixels, INFINITY);
  if (cs.opaque_background) {
    for (std::size_t i = 0; i < pixels; ++i) {
      const double c[4] = {quantize(0.2, f), quantize(0.4, f), quantize(0.7, f), 1.0};
      store(f, acc.data() + i * bpp, c);
      std::copy(c, c + 4, ref.begin() + static_cast<std::ptrdiff_t>(4 * i));
    }
  }
  for (int k = 0; k < cs.layers; ++k) {
    for (std::size_t i = 0; i < pixels; ++i) {
      double c[4];
      cs.pixel(rng, k, i, c);
      store(f, layer.data() + i * bpp, c);
      layer_z[i] = static_cast<float>(rng() % 8);  // ties on purpose
    }
    const std::vector<double> ld = to_double(f, layer.data(), pixels);
    if (op == Operator::depth) {
      // The reference of depth: nearest wins, ties keep the destination.
      for (std::size_t i = 0; i < pixels; ++i)
        if (layer_z[i] < ref_z[i]) {
          ref_z[i] = layer_z[i];
          std::copy(ld.begin() + static_cast<std::ptrdiff_t>(4 * i),
                    ld.begin() + static_cast<std::ptrdiff_t>(4 * i + 4),
                    ref.begin() + static_cast<std::ptrdiff_t>(4 * i));
        }
    } else {
      reference_composite(op, ref.data(), ld.data(), pixels);
    }
    composite(op, f, acc.data(), acc_z.data(), layer.data(), layer_z.data(), pixels);
  }
  return compare(f, acc.data(), ref.data(), pixels);
}

double throughput_mpx(Operator op, PixelFormat f, std::size_t pixels, int reps) {
  const std::size_t bpp = bytes_per_pixel(f);
  std::vector<std::byte> a(pixels * bpp), b(pixels * bpp);
  std::vector<float> az(pixels), bz(pixels);
  std::mt19937 rng(1);
  for (std::size_t i = 0; i < pixels; ++i)  // the source wins about half the pixels
    az[i] = static_cast<float>(rng() % 1000), bz[i] = static_cast<float>(rng() % 1000);
  for (std::size_t i = 0; i < pixels; ++i) {
    double c[4];
    random_pixel(rng, 0, i, c);
    store(f, a.data() + i * bpp, c);
    random_pixel(rng, 0, i, c);
    store(f, b.data() + i * bpp, c);
  }
  // Every run starts from the same destination: in place, under drifts to
  // opaque (then skipped) and depth keeps the nearer surface.
  const auto pristine = a;
  const auto pristine_z = az;
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    a = pristine;
    az = pristine_z;
    const auto t0 = std::chrono::steady_clock::now();
    composite(op, f, a.data(), az.data(), b.data(), bz.data(), pixels);
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return static_cast<double>(pixels) / t[t.size() / 2] / 1e6;
}

// ---- the plot ---------------------------------------------------------------

struct Row {
  PixelFormat format;
  Operator op;
  double mpx, gbs;
  std::size_t wire_bytes;
  std::vector<std::pair<std::string, ErrorStats>> errors;
  double worst_lsb() const {
    double m = 0;
    for (const auto& e : errors)
      m = std::max(m, e.second.max_lsb);
    return m;
  }
};

void plot(const std::vector<Row>& rows, const std::string& path) {
  const int W = 900, H = 600, L = 90, R = 220, T = 40, B = 70;
  tw::support::Canvas cv(W, H);
  const std::uint8_t black[3] = {0, 0, 0}, grey[3] = {210, 210, 210};
  const std::uint8_t colors[3][3] = {{215, 48, 39}, {26, 152, 80}, {49, 54, 149}};
  double xmax = 0;
  for (const Row& r : rows)
    xmax = std::max(xmax, r.mpx / 1000.0);
  xmax = std::ceil(xmax);
  const double ylo = -8, yhi = 2;  // log10 of max error in LSB; exact results sit on the floor
  const auto X = [&](double gpx) { return L + static_cast<int>(gpx / xmax * (W - L - R)); };
  const auto Y = [&](double lsb) {
    const double l = lsb <= 0 ? ylo : std::clamp(std::log10(lsb), ylo, yhi);
    return T + static_cast<int>((yhi - l) / (yhi - ylo) * (H - T - B));
  };
  for (int d = static_cast<int>(ylo); d <= static_cast<int>(yhi); ++d) {
    const int y = Y(std::pow(10.0, d));
    cv.rect(L, y, W - R, y, grey);
    cv.text(8, y - 5, d == static_cast<int>(ylo) ? "exact" : "1E" + std::to_string(d), black);
  }
  for (int g = 0; g <= static_cast<int>(xmax); ++g) {
    const int x = X(g);
    cv.rect(x, T, x, H - B, grey);
    cv.text(x - 4, H - B + 10, std::to_string(g), black);
  }
  cv.rect(L, H - B, W - R, H - B, black);
  cv.rect(L, T, L, H - B, black);
  cv.text(L + 120, H - 30, "kernel speed gpx/s (1280x1024 out of cache)", black);
  cv.text(8, 12, "max error lsb (8-bit) over all cases, log scale", black);
  for (const Row& r : rows)
    cv.marker(X(r.mpx / 1000.0), Y(r.worst_lsb()), static_cast<int>(r.op),
              colors[static_cast<int>(r.format)]);
  // Legend.
  int ly = T + 10;
  for (int f = 0; f < 3; ++f, ly += 22) {
    cv.rect(W - R + 20, ly, W - R + 30, ly + 10, colors[f]);
    cv.text(W - R + 40, ly, std::string(format_name(static_cast<PixelFormat>(f))), black);
  }
  ly += 10;
  for (int o = 0; o < 5; ++o, ly += 22) {
    cv.marker(W - R + 25, ly + 5, o, black);
    cv.text(W - R + 40, ly, std::string(operator_name(static_cast<Operator>(o))), black);
  }
  cv.save_png(path);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "tw-accuracy: throughput and error against the float64 reference, per format and operator"};
  bool json = false, frame = false;
  std::string plot_path;
  int reps = 15;
  tw::bench::FrameAccuracyOptions fo;
  app.add_flag("--json", json, "print the table as JSON");
  app.add_option("--plot", plot_path, "write a PNG of speed against error");
  app.add_option("--reps", reps, "timed repetitions per kernel (median)")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 1'000'000));
  app.add_flag(
      "--frame", frame,
      "whole frames through Pipeline::composite (forked ranks over shm) instead of kernels");
  app.add_option("--ranks", fo.ranks, "--frame: layer counts of the sweep")
      ->delimiter(',')
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 4096));
  app.add_option("--hard-ranks", fo.hard_ranks, "--frame: layer count of the hard cases")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 4096));
  app.add_option("--scenes", fo.scenes,
                 "--frame: hard cases to run (alternating, saturated, gaps, thin, depth_ties, "
                 "depth_nan, denormal; default all)")
      ->delimiter(',')
      ->check(CLI::IsMember(
          {"alternating", "saturated", "gaps", "thin", "depth_ties", "depth_nan", "denormal"}));
  app.add_option("-W,--width", fo.width, "--frame: VDS width")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 16384));
  app.add_option("-H,--height", fo.height, "--frame: VDS height")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 16384));
  app.add_option("--frames", fo.frames, "--frame: timed frames per job")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 1'000'000));
  app.add_option("--min-seconds", fo.min_seconds, "--frame: timed seconds per job, at least")
      ->capture_default_str()
      ->check(tw::support::cli::RealRange(0, 3600));
  app.add_option("--rounds", fo.rounds, "--frame: rounds of the sweep, interleaved (median)")
      ->capture_default_str()
      ->check(tw::support::cli::Range(1, 1000));
  app.add_flag("--markdown", fo.markdown, "--frame: the table in Markdown (the README's)");
  tw::support::cli::harden(app, "tw-accuracy");
  CLI11_PARSE(app, argc, argv);
  if (frame) {
    fo.json = json;
    fo.plot = plot_path;
    try {
      return tw::bench::frame_accuracy(fo);
    } catch (const std::exception& e) {
      fmt::print(stderr, "tw-accuracy --frame: {}\n", e.what());
      return 1;
    }
  }
  try {
    const std::vector<Case> cases = {
        {"random16", 16, random_pixel},        {"chain256", 256, faint_pixel},
        {"edge_alpha", 8, edge_alpha_pixel},   {"denormal", 8, denormal_pixel},
        {"background", 8, random_pixel, true},
    };
    constexpr std::size_t kFrame = 1280 * 1024, kAccuracyPixels = 16384;
    std::vector<Row> rows;
    for (int fi = 0; fi < 3; ++fi)
      for (int oi = 0; oi < 5; ++oi) {
        Row r;
        r.format = static_cast<PixelFormat>(fi);
        r.op = static_cast<Operator>(oi);
        r.wire_bytes = bytes_per_pixel(r.format) + (r.op == Operator::depth ? 4 : 0);
        r.mpx = throughput_mpx(r.op, r.format, kFrame, reps);
        r.gbs = r.mpx * 1e6 * 3.0 * static_cast<double>(r.wire_bytes) /
                1e9;  // read dst, read src, write dst
        for (const Case& c : cases)
          r.errors.emplace_back(c.name, run_case(c, r.op, r.format, kAccuracyPixels));
        rows.push_back(r);
      }
    if (json) {
      using Json = nlohmann::ordered_json;
      Json j{{"program", "tw-accuracy"},
             {"kernel_level", kernel_level_name(KernelLevel::best)},
             {"frame_pixels", kFrame},
             {"accuracy_pixels", kAccuracyPixels},
             {"results", Json::array()}};
      for (const Row& r : rows) {
        Json row{{"format", format_name(r.format)},
                 {"operator", operator_name(r.op)},
                 {"mpx_per_s", r.mpx},
                 {"gb_per_s", r.gbs},
                 {"wire_bytes_per_pixel", r.wire_bytes},
                 {"errors", Json::array()}};
        for (const auto& [name, e] : r.errors)
          row["errors"].push_back({{"case", name},
                                   {"max_lsb", e.max_lsb},
                                   {"mean_lsb", e.mean_lsb},
                                   {"psnr_db", e.psnr_db}});
        j["results"].push_back(std::move(row));
      }
      fmt::print("{}\n", j.dump());
    } else {
      fmt::print(
          "tw-accuracy: kernel level {}, throughput on a {}-pixel frame (median of {}), error on "
          "{} pixels\n",
          kernel_level_name(KernelLevel::best), kFrame, reps, kAccuracyPixels);
      fmt::print("{:<8} {:<6} {:>9} {:>7} {:>5}", "format", "op", "Mpx/s", "GB/s", "B/px");
      for (const Case& c : cases)
        fmt::print(" {:>19}", c.name + " max/mean");
      fmt::print("\n");
      for (const Row& r : rows) {
        fmt::print("{:<8} {:<6} {:>9.0f} {:>7.1f} {:>5}", format_name(r.format),
                   operator_name(r.op), r.mpx, r.gbs, r.wire_bytes);
        for (const auto& e : r.errors)
          fmt::print(" {:>9.3g}/{:<9.3g}", e.second.max_lsb, e.second.mean_lsb);
        fmt::print("\n");
      }
      fmt::print(
          "errors in 8-bit LSB against the float64 reference; B/px: bytes per pixel on the wire\n");
    }
    if (!plot_path.empty()) {
      plot(rows, plot_path);
      if (!json) fmt::print("tw-accuracy: wrote {}\n", plot_path);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "tw-accuracy: {}\n", e.what());
    return 1;
  }
  return 0;
}
