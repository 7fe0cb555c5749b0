// Compositing kernels: one call composites `n` pixels of `src` into `dst`,
// the operator and format given as data (composite, composite_to). Each
// operator's kernel for each format, and the mixed-precision ones the
// pipeline's stages call, are in tilewire/compositor/detail/kernels.hpp.
//
// Integer formats use exactly rounded products (x * y / max rounded to
// nearest, as pixman's MUL_UN8), and the SIMD kernels are bit-exact with the
// scalar reference. Premultiplied pixels with a channel above alpha are not
// valid input; the kernels still define the result: every channel sum
// saturates at the format's maximum (so alpha 0 with colour adds the colour,
// as a "glow" would). The RGBA32F over, under and add kernels count denormal
// inputs as zero and flush denormal results to zero (FTZ and DAZ for the
// call; the caller's MXCSR is restored), so denormals cost no extra time.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

// Which implementation runs: `best` picks by CPU at first use.
enum class KernelLevel : std::uint8_t { scalar, avx2, avx512bw, best };
// The level for this CPU and TW_KERNEL_LEVEL; throws tw::Error naming the
// variable when it is not a level. Setup paths call it, so a typo fails there.
KernelLevel configured_kernel_level();
// The same, cached, for the kernels (which cannot throw): a bad
// TW_KERNEL_LEVEL is reported once on stderr and the CPU's level is used.
KernelLevel best_kernel_level() noexcept;
std::string_view kernel_level_name(KernelLevel l) noexcept;

// Run-time choice of operator and format, for callers such as the pipeline
// that carry both as data: `dst`/`src` are colour planes of format `f`; the
// depth planes are read and written by Operator::depth only (else ignored,
// may be null).
void composite(Operator op, PixelFormat f, void* dst, float* dst_depth, const void* src,
               const float* src_depth, std::size_t n) noexcept;
// Out of place: out = op(dst, src) with the same bits as copying dst to out
// and compositing in place (one pass for rgba8 colour operators; a copy and
// the in-place kernel otherwise).
void composite_to(Operator op, PixelFormat f, void* out, float* out_depth, const void* dst,
                  const float* dst_depth, const void* src, const float* src_depth,
                  std::size_t n) noexcept;

// Exactly rounded x * y / 255 and x * y / 65535 (the scalar reference).
constexpr std::uint32_t mul_un8(std::uint32_t x, std::uint32_t y) noexcept {
  const std::uint32_t t = x * y + 128;
  return (t + (t >> 8)) >> 8;
}
// 32-bit arithmetic suffices (x * y + 32768 <= 4294868993, and adding t >> 16
// stays below 2^32), so the compiler vectorises it in 32-bit lanes.
constexpr std::uint32_t mul_un16(std::uint32_t x, std::uint32_t y) noexcept {
  const std::uint32_t t = x * y + 32768U;
  return (t + (t >> 16)) >> 16;
}

}  // namespace tw::compositor
