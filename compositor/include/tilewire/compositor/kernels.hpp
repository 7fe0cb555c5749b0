// Compositing kernels: one call composites `n` pixels of `src` into `dst`.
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

// RGBA8, interleaved R,G,B,A bytes.
void over_rgba8(std::uint8_t* dst, const std::uint8_t* src, std::size_t n,
                KernelLevel l = KernelLevel::best) noexcept;
void under_rgba8(std::uint8_t* dst, const std::uint8_t* src, std::size_t n,
                 KernelLevel l = KernelLevel::best) noexcept;
void max_rgba8(std::uint8_t* dst, const std::uint8_t* src, std::size_t n,
               KernelLevel l = KernelLevel::best) noexcept;
void add_rgba8(std::uint8_t* dst, const std::uint8_t* src, std::size_t n,
               KernelLevel l = KernelLevel::best) noexcept;

// Out of place: out = op(dst, src), one pass over three buffers where a copy
// and an in-place pass would make two (out may equal dst; no other overlap).
void over_rgba8_to(std::uint8_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                   std::size_t n, KernelLevel l = KernelLevel::best) noexcept;
void under_rgba8_to(std::uint8_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                    std::size_t n, KernelLevel l = KernelLevel::best) noexcept;
void max_rgba8_to(std::uint8_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                  std::size_t n, KernelLevel l = KernelLevel::best) noexcept;
void add_rgba8_to(std::uint8_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                  std::size_t n, KernelLevel l = KernelLevel::best) noexcept;

// RGBA16 and RGBA32F (the compiler vectorises these for the running CPU).
void over_rgba16(std::uint16_t* dst, const std::uint16_t* src, std::size_t n) noexcept;
void under_rgba16(std::uint16_t* dst, const std::uint16_t* src, std::size_t n) noexcept;
void max_rgba16(std::uint16_t* dst, const std::uint16_t* src, std::size_t n) noexcept;
// Mixed precision in one pass: an RGBA8 source (widened exactly, v * 257)
// composited into an RGBA16 partial result, out = op(dst, widen(src)); out
// may equal dst. The same bits as widening, then over/under_rgba16.
void over_rgba16_from8_to(std::uint16_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                          std::size_t n) noexcept;
void under_rgba16_from8_to(std::uint16_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                           std::size_t n) noexcept;
// The same with the partial result still RGBA8 (a tile's head sends its
// pixels as they are): both widened, composited in RGBA16.
void over_rgba16_from8x8_to(std::uint16_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                            std::size_t n) noexcept;
void under_rgba16_from8x8_to(std::uint16_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                             std::size_t n) noexcept;
// A tile's last stage: composited in RGBA16 as above, then rounded once to
// RGBA8 (the same bits as convert_pixels of the RGBA16 result).
void over_rgba8_from16_to(std::uint8_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                          std::size_t n) noexcept;
void under_rgba8_from16_to(std::uint8_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                           std::size_t n) noexcept;
void add_rgba16(std::uint16_t* dst, const std::uint16_t* src, std::size_t n) noexcept;
void over_rgba32f(float* dst, const float* src, std::size_t n) noexcept;
void under_rgba32f(float* dst, const float* src, std::size_t n) noexcept;
void max_rgba32f(float* dst, const float* src, std::size_t n) noexcept;
void add_rgba32f(float* dst, const float* src, std::size_t n) noexcept;

// Depth: colour and depth of the nearer surface win. NaN depth is "no
// surface" (never wins), +inf is background. On equal depth dst is kept:
// pipelines run in priority order (height, then rank), so the earlier layer
// holds the tie, the same on every rank.
void depth_rgba8(std::uint8_t* dst, float* dst_depth, const std::uint8_t* src,
                 const float* src_depth, std::size_t n) noexcept;
// Out of place in one pass: out = the nearer of dst and src by the same
// rule; dst (and dst_depth) null is background (colour 0, depth +inf).
void depth_rgba8_to(std::uint8_t* out, float* out_depth, const std::uint8_t* dst,
                    const float* dst_depth, const std::uint8_t* src, const float* src_depth,
                    std::size_t n) noexcept;
void depth_rgba16(std::uint16_t* dst, float* dst_depth, const std::uint16_t* src,
                  const float* src_depth, std::size_t n) noexcept;
void depth_rgba32f(float* dst, float* dst_depth, const float* src, const float* src_depth,
                   std::size_t n) noexcept;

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

// A user-defined operator: a functor `T op(T dst, T src, T dst_alpha,
// T src_alpha)` per channel, applied by a scalar loop over any format.
template <typename T, typename Op>
void composite_custom(T* dst, const T* src, std::size_t n, Op op) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const T da = dst[4 * i + 3];
    const T sa = src[4 * i + 3];
    for (int c = 0; c < 4; ++c)
      dst[4 * i + c] = op(dst[4 * i + c], src[4 * i + c], da, sa);
  }
}

}  // namespace tw::compositor
