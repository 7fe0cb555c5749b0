// Frame to RGB8, JPEG through TurboJPEG, PNG through libpng (codec.hpp).
#include "tilewire/relay/codec.hpp"

#include <png.h>
#include <turbojpeg.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "tilewire/core/error.hpp"

namespace tw::relay {

using compositor::PixelFormat;

std::string_view codec_name(Codec c) noexcept {
  return c == Codec::jpeg ? "jpeg" : "png";
}
std::string_view codec_mime(Codec c) noexcept {
  return c == Codec::jpeg ? "image/jpeg" : "image/png";
}
Codec parse_codec(std::string_view name) {
  if (name == "jpeg") return Codec::jpeg;
  if (name == "png") return Codec::png;
  throw Error("relay: codec '" + std::string(name) + "': expected jpeg or png");
}

void to_rgb8(const pipeline::Framebuffer& fb, std::vector<std::uint8_t>& rgb) {
  const std::size_t n = static_cast<std::size_t>(fb.rect.w) * static_cast<std::size_t>(fb.rect.h);
  rgb.resize(3 * n);
  const std::byte* src = fb.color.data();
  switch (fb.format) {
    case PixelFormat::rgba8:
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t k = 0; k < 3; ++k)
          rgb[3 * i + k] = static_cast<std::uint8_t>(src[4 * i + k]);
      break;
    case PixelFormat::rgba16:
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t k = 0; k < 3; ++k) {
          std::uint16_t v;
          std::memcpy(&v, src + 2 * (4 * i + k), 2);
          rgb[3 * i + k] = static_cast<std::uint8_t>((v * 255U + 32767U) / 65535U);
        }
      break;
    case PixelFormat::rgba32f:
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t k = 0; k < 3; ++k) {
          float v;
          std::memcpy(&v, src + 4 * (4 * i + k), 4);
          rgb[3 * i + k] = static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0F, 1.0F) * 255));
        }
      break;
    case PixelFormat::rgb8_z24:
      throw Error("relay: a framebuffer in rgb8_z24 (a wire format only)");
  }
}

Encoder::Encoder() : jpeg_(tjInitCompress()), unjpeg_(tjInitDecompress()) {
  if (jpeg_ == nullptr || unjpeg_ == nullptr)
    throw Error(std::string("relay: TurboJPEG could not start: ") + tjGetErrorStr());
}

Encoder::~Encoder() {
  tjDestroy(jpeg_);
  tjDestroy(unjpeg_);
}

namespace {

void png_append(png_structp png, png_bytep data, png_size_t len) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(png));
  out->insert(out->end(), data, data + len);
}

struct PngRead {
  const std::vector<std::uint8_t>* in;
  std::size_t at = 0;
};
void png_take(png_structp png, png_bytep data, png_size_t len) {
  auto* r = static_cast<PngRead*>(png_get_io_ptr(png));
  if (r->at + len > r->in->size()) png_error(png, "truncated");
  std::memcpy(data, r->in->data() + r->at, len);
  r->at += len;
}

}  // namespace

void Encoder::encode(const std::uint8_t* rgb, int width, int height, const EncodeOptions& o,
                     std::vector<std::uint8_t>& out) {
  out.clear();
  if (o.codec == Codec::jpeg) {
    if (o.quality < 1 || o.quality > 100)
      throw Error("relay: JPEG quality " + std::to_string(o.quality) + " (expected 1..100)");
    // Into a buffer of the worst-case size, so TurboJPEG never reallocates.
    out.resize(tjBufSize(width, height, TJSAMP_420));
    unsigned char* dst = out.data();
    unsigned long size = out.size();
    if (tjCompress2(jpeg_, rgb, width, 0, height, TJPF_RGB, &dst, &size, TJSAMP_420, o.quality,
                    TJFLAG_NOREALLOC | TJFLAG_FASTDCT) != 0)
      throw Error(std::string("relay: JPEG compression failed: ") + tjGetErrorStr2(jpeg_));
    out.resize(size);
    return;
  }
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    throw Error("relay: libpng could not start");
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw Error("relay: PNG compression failed");
  }
  png_set_write_fn(png, &out, png_append, nullptr);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 1);  // speed: a frame every few ms
  png_write_info(png, info);
  for (int y = 0; y < height; ++y)
    png_write_row(png, rgb + static_cast<std::size_t>(y) * static_cast<std::size_t>(width) * 3);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
}

void Encoder::decode(const std::vector<std::uint8_t>& in, Codec c, int width, int height,
                     std::vector<std::uint8_t>& rgb) {
  rgb.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3);
  if (c == Codec::jpeg) {
    if (tjDecompress2(unjpeg_, in.data(), in.size(), rgb.data(), width, 0, height, TJPF_RGB, 0) !=
        0)
      throw Error(std::string("relay: JPEG decoding failed: ") + tjGetErrorStr2(unjpeg_));
    return;
  }
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (info == nullptr) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    throw Error("relay: libpng could not start");
  }
  PngRead r{&in};
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw Error("relay: PNG decoding failed");
  }
  png_set_read_fn(png, &r, png_take);
  png_read_info(png, info);
  if (png_get_image_width(png, info) != static_cast<png_uint_32>(width) ||
      png_get_image_height(png, info) != static_cast<png_uint_32>(height) ||
      png_get_color_type(png, info) != PNG_COLOR_TYPE_RGB || png_get_bit_depth(png, info) != 8)
    png_error(png, "not the expected RGB8 image");
  for (int y = 0; y < height; ++y)
    png_read_row(png,
                 rgb.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(width) * 3,
                 nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
}

double psnr(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  if (a.size() != b.size() || a.empty()) throw Error("relay: psnr of images of different sizes");
  double se = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    se += d * d;
  }
  if (se == 0) return std::numeric_limits<double>::infinity();
  return 10 * std::log10(255.0 * 255.0 / (se / static_cast<double>(a.size())));
}

}  // namespace tw::relay
