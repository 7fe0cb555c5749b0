// The compositing kernels one by one: each operator in each format, in
// place and out of place, and the mixed-precision kernels a tile's stages
// chain (RGBA8 sources into an RGBA16 partial, rounded once at the end).
// composite() and composite_to() (tilewire/compositor/kernels.hpp) choose
// among them; the pipeline, the benchmarks and the tests call them
// directly. Not a stable interface: names and variants follow the kernels.
#pragma once

#include <cstddef>
#include <cstdint>

#include "tilewire/compositor/kernels.hpp"

namespace tw::compositor {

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

}  // namespace tw::compositor
