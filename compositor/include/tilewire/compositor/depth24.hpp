// Opaque colour with a 24-bit depth code: how a depth frame of an opaque
// scene travels between stages (PixelFormat::rgb8_z24, 6 bytes a pixel
// instead of RGBA8's 4 plus a float's 4). See docs/ACCURACY.md, "24-bit
// depth on the wire".
//
// A row is two planes: `zr` (uint32: depth code << 8 | red; need not be
// 4-byte aligned) and `gb` (uint16: green | blue << 8). The code of depth d in [0, 1) is
// round(d * (2^24 - 1)), the product rounded to float; kDepth24None (d >= 1, +inf, NaN) is "no
// surface", whose colour is 0. Every surface is opaque (alpha 255 when unpacked).
//
// The packing is exact for a pixel that is a surface (alpha 255, depth a
// 24-bit value: k / (2^24 - 1) rounded to float, which is what a GPU's
// 24-bit depth buffer reads back as) or background (colour 0; depth 1, +inf
// or NaN): then the nearest surface wins as it does with float depth. For
// any other pixel the kernels still order by the code (surfaces closer than
// 2^-24 of the depth range may tie, and a tie keeps upstream) and count it,
// so a caller can say when the scene did not fit.
#pragma once

#include <cstddef>
#include <cstdint>

#include "tilewire/compositor/kernels.hpp"

namespace tw::compositor {

inline constexpr std::uint32_t kDepth24None = 0xFFFFFF;

// One pixel's code and back (the kernels give the same results).
std::uint32_t depth24_code(float depth) noexcept;
float depth24_depth(std::uint32_t code) noexcept;  // +inf for kDepth24None
// Whether packing this pixel (RGBA8 premultiplied, depth) loses nothing.
bool depth24_exact(const std::uint8_t* rgba, float depth) noexcept;

// out = the nearer of upstream (`up_zr`/`up_gb`; null: background) and this
// rank's `n` pixels (`src`, RGBA8, and `src_depth`), packed. Returns how
// many of the `src` pixels were not packed exactly.
std::size_t depth24_pack_to(std::uint32_t* out_zr, std::uint16_t* out_gb,
                            const std::uint32_t* up_zr, const std::uint16_t* up_gb,
                            const std::uint8_t* src, const float* src_depth, std::size_t n,
                            KernelLevel level = KernelLevel::best) noexcept;
// The same result unpacked to RGBA8 and float depth (a last stage writing
// its display's framebuffer): unpack(pack_to(...)).
std::size_t depth24_unpack_to(std::uint8_t* out, float* out_depth, const std::uint32_t* up_zr,
                              const std::uint16_t* up_gb, const std::uint8_t* src,
                              const float* src_depth, std::size_t n,
                              KernelLevel level = KernelLevel::best) noexcept;
void depth24_unpack(std::uint8_t* out, float* out_depth, const std::uint32_t* zr,
                    const std::uint16_t* gb, std::size_t n,
                    KernelLevel level = KernelLevel::best) noexcept;
void depth24_fill_background(std::uint32_t* zr, std::uint16_t* gb, std::size_t n) noexcept;

}  // namespace tw::compositor
