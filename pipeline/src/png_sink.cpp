// PNG output of a framebuffer (libpng's classic write API, straight alpha).
#include <png.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "tilewire/core/atomic_file.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/pipeline/display_sink.hpp"

namespace tw::pipeline {

namespace {
// Premultiplied -> straight, rounded; alpha 0 gives black.
std::uint16_t unpremultiply(double c, double a, double max) {
  if (a <= 0) return 0;
  const double v = std::round(c / a * max);
  return static_cast<std::uint16_t>(v < 0 ? 0 : (v > max ? max : v));
}

std::string expand(const std::string& pattern, std::uint32_t frame, std::int32_t display) {
  std::string out = pattern;
  const auto put = [&](const std::string& key, const std::string& value) {
    for (std::size_t at = out.find(key); at != std::string::npos;
         at = out.find(key, at + value.size()))
      out.replace(at, key.size(), value);
  };
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%04u", frame);
  put("{frame}", buf);
  put("{display}", std::to_string(display));
  return out;
}
}  // namespace

void write_png(const Framebuffer& fb, const std::string& path) {
  const bool eight = fb.format == compositor::PixelFormat::rgba8;
  const auto w = static_cast<std::size_t>(fb.rect.w), h = static_cast<std::size_t>(fb.rect.h);
  std::vector<std::uint8_t> rows(h * w * 4 * (eight ? 1 : 2));
  for (std::size_t i = 0; i < w * h; ++i) {
    double c[4] = {0, 0, 0, 0};
    double max = 1.0;
    switch (fb.format) {
      case compositor::PixelFormat::rgba8:
        for (int k = 0; k < 4; ++k)
          c[k] = static_cast<double>(static_cast<std::uint8_t>(fb.color[4 * i + k]));
        max = 255;
        break;
      case compositor::PixelFormat::rgba16: {
        std::uint16_t v[4];
        std::memcpy(v, fb.color.data() + 8 * i, 8);
        for (int k = 0; k < 4; ++k)
          c[k] = v[k];
        max = 65535;
        break;
      }
      case compositor::PixelFormat::rgba32f: {
        float v[4];
        std::memcpy(v, fb.color.data() + 16 * i, 16);
        for (int k = 0; k < 4; ++k)
          c[k] = std::isfinite(v[k]) ? std::clamp(static_cast<double>(v[k]), 0.0, 1.0) : 0.0;
        max = 1;
        break;
      }
      case compositor::PixelFormat::rgb8_z24:  // never a framebuffer's (Pipeline refuses it)
        break;
    }
    const double out_max = eight ? 255 : 65535;
    const double a = c[3] / max;
    std::uint16_t px[4];
    for (int k = 0; k < 3; ++k)
      px[k] = unpremultiply(c[k] / max, a, out_max);
    px[3] = static_cast<std::uint16_t>(std::round(a * out_max));
    for (int k = 0; k < 4; ++k) {
      if (eight) {
        rows[4 * i + k] = static_cast<std::uint8_t>(px[k]);
      } else {  // PNG stores 16-bit samples big-endian
        rows[8 * i + 2 * static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(px[k] >> 8);
        rows[8 * i + 2 * static_cast<std::size_t>(k) + 1] = static_cast<std::uint8_t>(px[k] & 0xFF);
      }
    }
  }

  // Whole or not at all: a full disk leaves no truncated PNG behind.
  AtomicFile f(path);
  std::vector<png_bytep> row_ptrs(h);
  const std::size_t stride = w * 4 * (eight ? 1 : 2);
  for (std::size_t y = 0; y < h; ++y)
    row_ptrs[y] = rows.data() + y * stride;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (png == nullptr || info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    f.fail("libpng could not start", 0);
  }
  // libpng reports errors by longjmp; nothing with a destructor is made
  // between here and the end of the writes. Its write errors are fwrite's
  // (a full disk: ENOSPC), whose errno is still set.
  if (setjmp(png_jmpbuf(png))) {  // NOLINT(cert-err52-cpp)
    const int err = errno;
    png_destroy_write_struct(&png, &info);
    f.fail("libpng failed", err);
  }
  png_init_io(png, f.get());
  png_set_IHDR(png, info, static_cast<png_uint_32>(w), static_cast<png_uint_32>(h), eight ? 8 : 16,
               PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 3);  // fast: a frame a second is not the demo's bottleneck
  png_write_info(png, info);
  png_write_image(png, row_ptrs.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  f.commit();
}

void PngSink::present(const Framebuffer& fb, const FrameStats& stats) {
  last_ = expand(pattern_, stats.frame, fb.display);
  write_png(fb, last_);
}

}  // namespace tw::pipeline
