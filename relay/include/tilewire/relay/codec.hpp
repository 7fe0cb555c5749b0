// How a finished frame travels to a viewer: turned into 8-bit RGB (the
// premultiplied colour over black, what a viewer paints) and compressed,
// lossy (JPEG, TurboJPEG) or exact (PNG, which every browser decodes).
// Also the measure of what the lossy codec costs: PSNR against the
// uncompressed frame.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "tilewire/pipeline/image.hpp"

namespace tw::relay {

enum class Codec : std::uint8_t { jpeg, png };
std::string_view codec_name(Codec c) noexcept;
std::string_view codec_mime(Codec c) noexcept;
// "jpeg" or "png" (throws tw::Error naming the value otherwise).
Codec parse_codec(std::string_view name);

struct EncodeOptions {
  Codec codec = Codec::jpeg;
  int quality = 80;  // JPEG 1..100; PNG: ignored
};

// The framebuffer as packed RGB8, row after row (rgba8, rgba16, rgba32f).
void to_rgb8(const pipeline::Framebuffer& fb, std::vector<std::uint8_t>& rgb);

// Reusable compressor: one per encoding thread (TurboJPEG keeps state).
class Encoder {
 public:
  Encoder();
  ~Encoder();
  Encoder(const Encoder&) = delete;
  Encoder& operator=(const Encoder&) = delete;
  // Compresses `rgb` (width x height, packed RGB8) into `out` (replaced).
  void encode(const std::uint8_t* rgb, int width, int height, const EncodeOptions& o,
              std::vector<std::uint8_t>& out);
  // Decodes a JPEG or PNG back to packed RGB8 (for measuring, and tests).
  void decode(const std::vector<std::uint8_t>& in, Codec c, int width, int height,
              std::vector<std::uint8_t>& rgb);

 private:
  void* jpeg_ = nullptr;    // tjhandle compressor
  void* unjpeg_ = nullptr;  // tjhandle decompressor
};

// Peak signal-to-noise ratio of `b` against `a` over 8-bit channels, in dB
// (infinity when equal).
double psnr(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b);

}  // namespace tw::relay
